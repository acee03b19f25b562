"""Errors the CLI turns into one-line messages."""

from __future__ import annotations

from sim.errors import GapbenchError


class BenchError(GapbenchError):
    """Failures of the bench package: trials, cameras, the twin, lab files, the CLI."""


class CliError(BenchError):
    """A user-facing failure: `str(error)` is the one line printed; `code` the exit status."""

    def __init__(self, message: str, code: int = 1):
        super().__init__(message)
        self.code = code
