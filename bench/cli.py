"""The `gapbench` command line: one sub-command per job, one-line errors, no tracebacks."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import NoReturn

from bench.errors import CliError


class Parser(argparse.ArgumentParser):
    """argparse with a one-line error (no usage dump) and exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def known_errors() -> tuple[type[BaseException], ...]:
    """Exception classes whose message is a complete one-line explanation for the user."""
    from sim.genome.errors import GenotypeError

    errors: list[type[BaseException]] = [CliError, GenotypeError]
    for module, name in (("firmware_cpl.errors", "CplError"), ("firmware_cpl.errors", "BoardError"),
                         ("sim.envelope", "EnvelopeError"), ("sim.config", "ConfigError"),
                         ("calibration.errors", "RecordingError"), ("calibration.errors", "CalibrationError"),
                         ("sim.evolve.store", "StoreError"),
                         ("sim.evolve.executors", "ExecutorError")):
        try:
            mod = __import__(module, fromlist=[name])
            errors.append(getattr(mod, name))
        except (ImportError, AttributeError):
            continue
    return tuple(errors)


def build_parser() -> Parser:
    """The parser with every sub-command registered."""
    from bench.commands import register_all

    parser = Parser(prog="gapbench", description="Reality-gap test bench for evolutionary robotics.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True
    register_all(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    errors = known_errors()
    try:
        result = args.func(args)
    except KeyboardInterrupt:
        print("gapbench: interrupted", file=sys.stderr)
        return 130
    except errors as exc:
        code = getattr(exc, "code", 1)
        label = getattr(args, "cmd_label", args.command)
        print(f"gapbench {label}: error: {exc}", file=sys.stderr)
        return code if isinstance(code, int) and code > 0 else 1
    except BrokenPipeError:
        return 1
    return int(result or 0)


if __name__ == "__main__":
    sys.exit(main())
