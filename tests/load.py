"""A busy host for tests and benchmarks: CPU-bound processes that stop by themselves."""

from __future__ import annotations

import contextlib
import subprocess
import sys
from collections.abc import Iterator

SPIN = "import time\nend = time.monotonic() + {s}\nwhile time.monotonic() < end:\n    pass\n"


@contextlib.contextmanager
def busy_cores(n: int = 2, seconds: float = 600.0) -> Iterator[list[subprocess.Popen[bytes]]]:
    """`n` processes spinning on a core each for at most `seconds` (killed on exit)."""
    procs = [subprocess.Popen([sys.executable, "-c", SPIN.format(s=seconds)]) for _ in range(n)]
    try:
        yield procs
    finally:
        for p in procs:
            p.kill()
        for p in procs:
            p.wait()
