"""Child processes that do not outlive their parent.

A process the project starts for its own use (an evolution worker, the twin under a demo) calls
`die_with_parent()` early. On Linux the kernel then sends it SIGKILL when its parent dies
(prctl PR_SET_PDEATHSIG), and everywhere a daemon thread checks once a second whether the
parent is gone (its parent id changed) and exits at once. A parent killed with SIGKILL, which
runs no cleanup of its own, leaves nothing running.

Spawners that start a `gapbench` command as a child pass `PARENT_ENV` (the parent's pid) in
its environment; the command calls `die_with_parent_if_asked()` so that a user's own
`gapbench board serve &` is not tied to the shell that started it.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys
import threading
import time

PARENT_ENV = "GAPBENCH_PARENT_PID"
_PR_SET_PDEATHSIG = 1


def _watch(parent: int, period_s: float) -> None:
    while True:
        time.sleep(period_s)
        if os.getppid() != parent:
            os._exit(1)  # the parent is gone: no cleanup can be wanted from an orphan


def killed_with_parent() -> None:
    """Ask the kernel to SIGKILL this process when its parent dies (Linux; the request outlives
    exec, and starts no thread, so it may run in a child between fork and exec)."""
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)


def die_with_parent(parent: int | None = None, period_s: float = 1.0) -> None:
    """Exit when the parent process dies (see the module's docstring)."""
    parent = os.getppid() if parent is None else parent
    killed_with_parent()
    if os.getppid() != parent:  # it died before the request took hold
        os._exit(1)
    threading.Thread(target=_watch, args=(parent, period_s), daemon=True, name="lifeline").start()


def die_with_parent_if_asked() -> None:
    """`die_with_parent` when the environment names this process's parent as its owner."""
    want = os.environ.get(PARENT_ENV)
    if want and want.isdigit() and int(want) == os.getppid():
        die_with_parent(int(want))


def child_env() -> dict[str, str]:
    """The environment for a child that must not outlive this process."""
    return {**os.environ, PARENT_ENV: str(os.getpid())}
