"""A MicroPython board on a pseudo-terminal, for tests: the unix port runs `micropython -i
main.py` in a folder that stands for the board's flash, so the firmware runs at "boot" and the
REPL follows when it leaves (as on a board). Its terminal is one pty; the port a host opens is a
second pty, and a thread copies bytes between them (a board's USB serial has no line discipline
either). When the process ends (a reset), it is started again, as a board reboots."""

from __future__ import annotations

import os
import pty
import select
import subprocess
import threading
import tty
from pathlib import Path


class PtyBoard:
    def __init__(self, micropython: str, flash: Path, args: tuple[str, ...] = ()):
        self.cmd = [micropython, "-i", "main.py", *args]
        self.flash = flash
        self.ma, self.sa = pty.openpty()  # the board's own terminal
        self.mb, self.sb = pty.openpty()  # the host's end
        for fd in (self.sa, self.mb, self.sb):
            tty.setraw(fd)
        self.port = os.ttyname(self.sb)
        self.boots = 0
        self.proc: subprocess.Popen[bytes] | None = None
        self.stop = threading.Event()
        self._boot()
        self.thread = threading.Thread(target=self._pump, daemon=True)
        self.thread.start()

    def _boot(self) -> None:
        self.boots += 1
        self.proc = subprocess.Popen(self.cmd, stdin=self.sa, stdout=self.sa, stderr=self.sa, cwd=self.flash,
                                     start_new_session=True)

    def _pump(self) -> None:
        while not self.stop.is_set():
            if self.proc is not None and self.proc.poll() is not None:
                self._boot()  # a reset: the board starts again
            r, _, _ = select.select([self.ma, self.mb], [], [], 0.1)
            for fd in r:
                try:
                    data = os.read(fd, 4096)
                except OSError:
                    continue
                os.write(self.mb if fd == self.ma else self.ma, data)

    def close(self) -> None:
        self.stop.set()
        self.thread.join(timeout=2)
        if self.proc is not None:
            self.proc.kill()
            self.proc.wait()
        for fd in (self.ma, self.sa, self.mb, self.sb):
            os.close(fd)

    def __enter__(self) -> PtyBoard:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
