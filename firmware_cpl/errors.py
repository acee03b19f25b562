"""Exception tree of the robot side (under the project's root, sim.errors.GapbenchError)."""

from __future__ import annotations

from sim.errors import GapbenchError


class FirmwareCplError(GapbenchError):
    """Failures of the robot side: CPL programs and the board link."""


class CplError(FirmwareCplError, ValueError):
    """Any CPL problem; `line` and `col` (1-based) locate it when known."""

    def __init__(self, message: str, line: int | None = None, col: int | None = None,
                 source: str | None = None):
        self.message = message
        self.line = line
        self.col = col
        self.source = source
        super().__init__(self._text())

    def _text(self) -> str:
        where = ""
        if self.line is not None:
            where = f"{self.line}:{self.col}: "
        if self.source:
            where = f"{self.source}:{where}" if where else f"{self.source}: "
        return f"{where}{self.message}"

    def with_source(self, source: str) -> CplError:
        """The same error naming the file it came from."""
        err = type(self)(self.message, self.line, self.col, source)
        return err


class CplSyntaxError(CplError):
    """The text is not a well-formed program of the dialect."""


class CplCompileError(CplError):
    """Unknown names, devices or words; a program that could overflow the target width."""


class CplRuntimeError(CplError):
    """Overflow, division by zero, type errors while running."""


class BoardError(FirmwareCplError):
    """Board link failures (protocol, upload, port)."""
