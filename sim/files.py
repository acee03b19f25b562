"""Writing files so that a reader never sees a half-written one."""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

OWNER_FILE = ".owner"  # in an owned temporary directory: "pid start-ticks" of the process it belongs to


def write_atomic(path: str | Path, data: bytes) -> None:
    """Write `data` to a temporary file beside `path`, then rename it into place."""
    p = Path(path)
    tmp = p.with_name(p.name + ".tmp")
    tmp.write_bytes(data)
    tmp.replace(p)


MAX_JSON_DEPTH = 64  # nesting of objects and arrays: far beyond any document the project reads
MAX_NUMBER_CHARS = 40  # a number literal longer than this is no measurement


class BoundedJsonError(ValueError):
    """A JSON document that is not UTF-8, not JSON, too deeply nested or holds absurd numbers;
    the message says which; `where` is (line, col) when known."""

    def __init__(self, message: str, where: tuple[int, int] | None = None):
        super().__init__(message)
        self.message, self.where = message, where

    def located(self, source: str) -> str:
        """`source:line:col: message` (or `source: message`)."""
        if self.where is None:
            return f"{source}: {self.message}"
        return f"{source}:{self.where[0]}:{self.where[1]}: {self.message}"


def _depth_ok(text: str, limit: int) -> tuple[int, int] | None:
    """The (line, col) where nesting first exceeds `limit` (strings skipped), or None."""
    depth, in_str, esc, line, col = 0, False, False, 1, 0
    for ch in text:
        col += 1
        if ch == "\n":
            line, col = line + 1, 0
        if in_str:
            if esc:
                esc = False
            elif ch == "\\":
                esc = True
            elif ch == '"':
                in_str = False
        elif ch == '"':
            in_str = True
        elif ch in "[{":
            depth += 1
            if depth > limit:
                return line, col
        elif ch in "]}":
            depth -= 1
    return None


def _number(kind: type) -> Callable[[str], Any]:
    def parse(s: str) -> object:
        if len(s) > MAX_NUMBER_CHARS:
            raise BoundedJsonError(f"a number of {len(s)} characters (at most {MAX_NUMBER_CHARS})")
        v = kind(s)
        if kind is float and not math.isfinite(v):
            raise BoundedJsonError(f"number {s[:20]} is out of range")
        return v
    return parse


def _constant(name: str) -> Any:
    raise BoundedJsonError(f"{name} is not a JSON number")


def loads_bounded(data: str | bytes) -> Any:
    """`json.loads` that refuses non-UTF-8 bytes, nesting beyond MAX_JSON_DEPTH, number literals
    longer than MAX_NUMBER_CHARS and NaN/Infinity: a bad file is a one-line error, never a
    RecursionError, an OverflowError or a 4300-digit integer conversion."""
    if isinstance(data, bytes):
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise BoundedJsonError(f"byte {exc.start}: not UTF-8 text") from None
    else:
        text = data
    where = _depth_ok(text, MAX_JSON_DEPTH)
    if where is not None:
        raise BoundedJsonError(f"nested deeper than {MAX_JSON_DEPTH} levels", where)
    try:
        return json.loads(text, parse_int=_number(int), parse_float=_number(float), parse_constant=_constant)
    except json.JSONDecodeError as exc:
        raise BoundedJsonError(f"not valid JSON: {exc.msg}", (exc.lineno, exc.colno)) from None
    except RecursionError:
        raise BoundedJsonError("nested too deeply") from None


def _process_start(pid: int) -> str | None:
    """The start time of process `pid` in clock ticks since boot (Linux /proc), "" where /proc is not
    there, None when no such process runs. With the pid it names one process: pids are reused."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        if not Path("/proc/self/stat").exists():  # no /proc: the pid alone must do
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                return None
            except PermissionError:
                pass
            return ""
        return None
    except OSError:
        return ""
    return stat.rsplit(")", 1)[1].split()[19]  # field 22, after the command name (which may hold spaces)


def owned_tempdir(prefix: str) -> Path:
    """A new temporary directory named `prefix`..., marked with this process (OWNER_FILE). A process
    killed with SIGKILL (a twin under a killed demo) cannot remove what it made; so the directories
    of this prefix whose owner no longer runs are removed first. One without a mark, or whose
    owner runs, is left alone."""
    base = Path(tempfile.gettempdir())
    for old in base.glob(prefix + "*"):
        try:
            pid_text, _, start = (old / OWNER_FILE).read_text().strip().partition(" ")
            pid = int(pid_text)
        except (OSError, ValueError):
            continue
        now = _process_start(pid)
        if now is None or (now and start and now != start):
            shutil.rmtree(old, ignore_errors=True)
    made = Path(tempfile.mkdtemp(prefix=prefix))
    with contextlib.suppress(OSError):
        (made / OWNER_FILE).write_text(f"{os.getpid()} {_process_start(os.getpid()) or ''}\n")
    return made
