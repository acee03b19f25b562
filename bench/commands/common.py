"""Helpers shared by sub-commands: argument types and output-path checks."""

from __future__ import annotations

import argparse
import contextlib
import os
from collections.abc import Callable, Iterator
from pathlib import Path

from bench.errors import CliError


def int_in(lo: int, hi: int | None = None) -> Callable[[str], int]:
    """An argparse type accepting integers in lo..hi (no upper bound when hi is None)."""
    what = f">= {lo}" if hi is None else f"in {lo}..{hi}"

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
        if value < lo or (hi is not None and value > hi):
            raise argparse.ArgumentTypeError(f"must be {what}: {text!r}")
        return value

    return parse


positive_int = int_in(1)
nonneg_int = int_in(0)


def _number(text: str, ok: Callable[[float], bool], what: str) -> float:
    """A finite number for which `ok` holds, else an argparse error saying it must be `what`."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not ok(value) or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be {what}: {text!r}")
    return value


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    return _number(text, lambda v: v > 0, "a positive number")


def nonneg_float(text: str) -> float:
    """argparse type: a finite number >= 0."""
    return _number(text, lambda v: v >= 0, "a number >= 0")


def _nearest_existing(p: Path) -> Path:
    q = p
    while not q.exists() and q != q.parent:
        q = q.parent
    return q


def output_file(path: str) -> Path:
    """A file path whose directory exists and is writable (checked before any work is done)."""
    p = Path(path)
    if p.exists() and p.is_dir():
        raise CliError(f"{p}: is a directory, expected a file path")
    if not p.parent.exists():
        q = _nearest_existing(p.parent)
        if q.exists() and not q.is_dir():
            raise CliError(f"{p}: {q} is not a directory")
        raise CliError(f"{p}: directory {p.parent} does not exist")
    if not p.parent.is_dir():
        raise CliError(f"{p}: {p.parent} is not a directory")
    if not os.access(p.parent, os.W_OK):
        raise CliError(f"{p}: directory {p.parent} is not writable")
    return p


def output_dir(path: str, what: str = "output directory") -> Path:
    """A directory to write into (created later, parents too): refuses an existing file, a path
    below a file, and a location that cannot be written (checked before any work is done)."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise CliError(f"{p}: exists and is not a directory ({what})")
    q = _nearest_existing(p)
    if not q.is_dir():
        raise CliError(f"{p}: {q} is not a directory ({what})")
    if not os.access(q, os.W_OK):
        raise CliError(f"{p}: {q} is not writable ({what})")
    return p


def recording_dir(path: str) -> Path:
    """An existing recording directory (its contents are validated when it is read)."""
    p = Path(path)
    if not p.is_dir():
        raise CliError(f"{p}: not a recording directory")
    return p


def report_dir(path: str | None) -> Path | None:
    """A directory to write a report into (created later); refuses an existing file."""
    if path is None:
        return None
    return output_dir(path, "report directory")


def size_pair(text: str, what: str) -> tuple[float, float]:
    """`W,H` in cm."""
    try:
        w, h = (float(v) for v in text.split(","))
    except ValueError:
        raise CliError(f"{what}: expected W,H in cm, got {text!r}") from None
    return w, h


def input_file(path: str) -> Path:
    """An existing, readable file."""
    p = Path(path)
    if not p.exists():
        raise CliError(f"{p}: no such file")
    if p.is_dir():
        raise CliError(f"{p}: is a directory, expected a file")
    return p


ACCEPT_HELP = ("use recordings whose timing fails the quality gates (low fps, frame gaps, lost telemetry, an "
               "uncertain board clock) instead of refusing them")


@contextlib.contextmanager
def poor_timing_hint() -> Iterator[None]:
    """A recording refused for its timing: the message says which flag accepts it."""
    from calibration.errors import PoorTimingError

    try:
        yield
    except PoorTimingError as exc:
        raise CliError(f"{exc} (--accept-poor-timing uses it anyway)") from None


def contest_config(path: str):  # noqa: ANN201 - sim.config.ContestConfig
    """The contest set-up to simulate: an evolution run's directory (the configuration it was
    run with) or an experiment file or preset (its `[contest]` table)."""
    from sim.evolve.config import read_evolve_config

    p = Path(path)
    if p.is_dir():
        from sim.evolve.run import stored_config
        from sim.evolve.store import RunStore

        store = RunStore(p)  # refuses a directory with no run
        try:
            return stored_config(store)[0].contest
        finally:
            store.close()
    return read_evolve_config(path).contest  # a file as `evolve --config` takes it, or a preset
