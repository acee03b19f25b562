"""The `gapbench` command line: one sub-command per job, one-line errors, no tracebacks."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import NoReturn

from sim.errors import GapbenchError


class Parser(argparse.ArgumentParser):
    """argparse with a one-line error (no usage dump) and exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def os_error_line(exc: OSError) -> str:
    """`path: strerror` for a failed file operation; the message itself otherwise."""
    name = getattr(exc, "filename", None)
    if name is not None and exc.strerror:
        other = getattr(exc, "filename2", None)
        return f"{name}{' -> ' + str(other) if other else ''}: {exc.strerror}"
    return str(exc) or type(exc).__name__


def build_parser() -> Parser:
    """The parser with every sub-command registered."""
    from bench.commands import register_all

    parser = Parser(prog="gapbench", description="Reality-gap test bench for evolutionary robotics.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True
    register_all(sub)
    return parser


def _label(args: argparse.Namespace) -> str:
    return str(getattr(args, "cmd_label", args.command))


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    from sim.lifeline import die_with_parent_if_asked

    die_with_parent_if_asked()  # a child the project started for itself does not outlive its parent
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        result = args.func(args)
    except KeyboardInterrupt:
        print("gapbench: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 1
    except GapbenchError as exc:  # the project's error tree: the message is the whole story
        code = getattr(exc, "code", 1)
        print(f"gapbench {_label(args)}: error: {exc}", file=sys.stderr)
        return code if isinstance(code, int) and code > 0 else 1
    except OSError as exc:  # a file, port or socket the system refused
        print(f"gapbench {_label(args)}: error: {os_error_line(exc)}", file=sys.stderr)
        return 1
    return int(result or 0)


if __name__ == "__main__":
    sys.exit(main())
