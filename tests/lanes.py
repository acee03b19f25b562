"""`make test` in two lanes: the real-time tests in one pytest process at normal priority, and the
tests that only compute (marked `cpu`) beside them in a second one at the lowest priority Linux
has (SCHED_IDLE, nice 19), so that they take only the time the real-time lane leaves.

    python -m tests.lanes [--serial] [-- PYTEST-ARGS ...]

The real-time lane streams its output; the background lane's output is printed when both have
ended. The exit status is the first failing lane's (pytest's 5, nothing collected, counts as a
pass for one lane, not for both). `--serial` runs the same selection as one plain pytest run.
Tests are real-time unless marked `cpu`: a computation left unmarked only runs in the front lane,
while a timing test marked `cpu` by mistake would be starved (docs/performance.md)."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import tempfile
import time

from sim.lifeline import killed_with_parent  # a killed `make test` leaves no lane running

NO_TESTS = 5  # pytest's exit status when a selection is empty


def lowest_priority() -> None:
    """In the background lane before exec: SCHED_IDLE where the kernel allows it, and nice 19 in
    any case."""
    killed_with_parent()
    with contextlib.suppress(AttributeError, OSError):
        os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
    os.nice(19)


def split_marker(args: list[str]) -> tuple[str, list[str]]:
    """The `-m EXPR` among pytest's arguments (default: the suite's own `not slow`), and the rest."""
    expr, rest, i = "not slow", [], 0
    while i < len(args):
        a = args[i]
        if a == "-m" and i + 1 < len(args):
            expr, i = args[i + 1], i + 2
            continue
        if a.startswith("-m") and len(a) > 2:
            expr = a[2:].lstrip("=")
        else:
            rest.append(a)
        i += 1
    return expr, rest


def combined_status(codes: list[int]) -> int:
    """One exit status for the lanes: the first failure, else 0 (an empty lane is not a failure
    unless every lane was empty)."""
    if all(c == NO_TESTS for c in codes):
        return NO_TESTS
    return next((c for c in codes if c not in (0, NO_TESTS)), 0)


def main(argv: list[str]) -> int:
    serial = False
    if argv[:1] == ["--serial"]:
        serial, argv = True, argv[1:]
    if argv[:1] == ["--"]:
        argv = argv[1:]
    expr, rest = split_marker(argv)
    pytest = [sys.executable, "-m", "pytest"]
    if serial:
        return subprocess.call(pytest + ["-m", expr] + rest)
    front = pytest + ["-m", f"({expr}) and not cpu"] + rest
    back = pytest + ["-m", f"({expr}) and cpu"] + rest
    with tempfile.TemporaryFile("w+") as log:
        t0 = time.monotonic()
        bg = subprocess.Popen(back, stdout=log, stderr=subprocess.STDOUT, preexec_fn=lowest_priority)
        fg = subprocess.Popen(front, preexec_fn=killed_with_parent)
        try:
            ended: dict[str, float] = {}
            while len(ended) < 2:  # each lane's own end, whichever ends first
                for name, p in (("fg", fg), ("bg", bg)):
                    if name not in ended and p.poll() is not None:
                        ended[name] = time.monotonic() - t0
                time.sleep(0.2)
            fg_code, bg_code, fg_s, bg_s = fg.returncode, bg.returncode, ended["fg"], ended["bg"]
        except KeyboardInterrupt:
            for p in (fg, bg):
                if p.poll() is None:
                    p.send_signal(signal.SIGINT)
            for p in (fg, bg):
                p.wait()
            return 130
        finally:
            for p in (fg, bg):
                if p.poll() is None:
                    p.kill()
                    p.wait()
        log.seek(0)
        print(f"\n--- the computation lane (marked cpu, in the background at the lowest priority), {bg_s:.0f} s ---")
        sys.stdout.write(log.read())
    print(f"--- lanes: real-time exit {fg_code} in {fg_s:.0f} s, computation exit {bg_code} in {bg_s:.0f} s; "
          f"the suite took {max(fg_s, bg_s):.0f} s ---")
    return combined_status([fg_code, bg_code])


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
