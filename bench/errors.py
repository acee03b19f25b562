"""Errors the CLI turns into one-line messages."""

from __future__ import annotations


class CliError(Exception):
    """A user-facing failure: `str(error)` is the one line printed; `code` the exit status."""

    def __init__(self, message: str, code: int = 1):
        super().__init__(message)
        self.code = code
