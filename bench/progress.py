"""A one-line progress bar on stderr for long jobs (frames, uploads, stages)."""

from __future__ import annotations

import sys
import time
from typing import Any


class Bar:
    """Call with (done, total): redraws one line on a terminal, prints every ~5 % otherwise."""

    def __init__(self, label: str, unit: str = "frames", stream: Any = None):
        self.label = label
        self.unit = unit
        self.stream = stream or sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.t0 = time.monotonic()
        self.last = -1

    def __call__(self, done: int, total: int) -> None:
        total = max(total, 1)
        done = min(done, total)
        step = int(20 * done / total)
        if not self.tty and step == self.last and done < total:
            return
        self.last = step
        elapsed = time.monotonic() - self.t0
        rate = done / elapsed if elapsed > 0 else 0.0
        eta = (total - done) / rate if rate > 0 else 0.0
        bar = "#" * step + "." * (20 - step)
        line = f"{self.label} [{bar}] {done}/{total} {self.unit} {rate:6.1f}/s ETA {eta:5.0f} s"
        if self.tty:
            self.stream.write("\r\033[K" + line + ("\n" if done >= total else ""))
        else:
            self.stream.write(line + "\n")
        self.stream.flush()
