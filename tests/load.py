"""A busy host for tests and benchmarks: CPU-bound processes that stop by themselves."""

from __future__ import annotations

import contextlib
import subprocess
import sys
from collections.abc import Iterator

# spins until its time is up or its parent is gone (a killed `make test-load` leaves nothing)
SPIN = ("import os, time\nparent = os.getppid()\nend = time.monotonic() + {s}\n"
        "while time.monotonic() < end and os.getppid() == parent:\n    for _ in range(100000):\n        pass\n")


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


def main(argv: list[str]) -> int:
    """`python -m tests.load [-n N] -- CMD ...`: run CMD with N (default 2) CPU-bound processes
    beside it, one per core, for as long as it runs; exit with CMD's status."""
    n = 2
    if argv[:1] == ["-n"]:
        n, argv = int(argv[1]), argv[2:]
    if argv[:1] == ["--"]:
        argv = argv[1:]
    if not argv:
        print("usage: python -m tests.load [-n N] -- CMD ...", file=sys.stderr)
        return 2
    with busy_cores(n, seconds=6 * 3600):
        return subprocess.call(argv)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
