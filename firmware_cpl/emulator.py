"""The board emulator's wire: a `Board` served on a pseudo-terminal or a TCP port, with faults.

Runs as its own process (`gapbench board serve`); hosts talk to it through pyserial exactly
as to a real board (`/dev/pts/N` or `socket://host:port`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import random
import selectors
import socket
import sys
import time
import tty
from dataclasses import dataclass

from firmware_cpl.board import Board
from firmware_cpl.errors import BoardError


@dataclass(frozen=True)
class Faults:
    """Faults injected on the wire (both directions) and in the board.

    Attributes:
        corrupt: probability that any byte is replaced by a random other byte.
        drop: probability that a whole line is lost.
        latency_s: delay added to every line the board sends.
        disconnect_after: close the connection after this many bytes received (TCP; a pty
            stops answering until the host reopens it); None: never.
        reset: probability per DATA line that the board resets (power loss mid-upload).
        disconnects: how many connections `disconnect_after` cuts (TCP; later ones run
            clean: a cable pulled once and plugged back); None: every one.
    """

    corrupt: float = 0.0
    drop: float = 0.0
    latency_s: float = 0.0
    disconnect_after: int | None = None
    reset: float = 0.0
    disconnects: int | None = None


def parse_faults(spec: str | None) -> Faults:
    """`corrupt=0.01,drop=0.05,latency=0.02,disconnect=4000,reset=0.01` (any subset)."""
    if not spec:
        return Faults()
    names = {"corrupt": "corrupt", "drop": "drop", "latency": "latency_s", "disconnect": "disconnect_after",
             "reset": "reset", "disconnects": "disconnects"}
    kwargs: dict[str, float | int] = {}
    for item in spec.split(","):
        key, _, value = item.partition("=")
        if key not in names:
            raise BoardError(f"faults: unknown fault {key!r} (known: {', '.join(names)})")
        try:
            v = float(value)
        except ValueError:
            raise BoardError(f"faults: {key} = {value!r} is not a number") from None
        if key in ("corrupt", "drop", "reset") and not 0 <= v <= 1:
            raise BoardError(f"faults: {key} = {value} must be a probability in [0, 1]")
        if v < 0:
            raise BoardError(f"faults: {key} = {value} must be >= 0")
        kwargs[names[key]] = int(v) if key in ("disconnect", "disconnects") else v
    return Faults(**kwargs)  # type: ignore[arg-type]


class Wire:
    """Applies faults to lines in and out of the board."""

    def __init__(self, faults: Faults, seed: int):
        self.f = faults
        self.rng = random.Random(seed)
        self.received = 0

    def mangle(self, line: bytes) -> bytes | None:
        if self.f.drop and self.rng.random() < self.f.drop:
            return None
        if self.f.corrupt:
            b = bytearray(line)
            for i in range(len(b)):
                if self.rng.random() < self.f.corrupt:
                    b[i] = (b[i] + self.rng.randrange(1, 256)) % 256
            line = bytes(b)
        return line


class Server:
    """The serving loop for one transport: lines in -> board -> lines out, plus the board's clock."""

    def __init__(self, board: Board, faults: Faults, seed: int = 0, baud: int | None = None):
        self.board = board
        self.wire = Wire(faults, seed)
        self.pending: list[tuple[float, bytes]] = []  # (due time, bytes) to send
        self.inbuf = b""
        # a serial line carries about baud / 10 bytes per second (8N1) each way; pace both
        self.byte_s = 10.0 / baud if baud else 0.0
        self.in_free = self.out_free = 0.0  # when each direction of the line is free again
        self.arrivals: list[tuple[float, bytes]] = []  # host lines and when they have fully arrived

    def feed(self, data: bytes) -> None:
        """Bytes from the host."""
        self.wire.received += len(data)
        self.inbuf += data
        now = time.monotonic()
        while b"\n" in self.inbuf:
            line, self.inbuf = self.inbuf.split(b"\n", 1)
            self.in_free = max(self.in_free, now) + (len(line) + 1) * self.byte_s
            self.arrivals.append((self.in_free, line))
        self._process(now)

    def _process(self, now: float) -> None:
        while self.arrivals and self.arrivals[0][0] <= now:
            _, line = self.arrivals.pop(0)
            if len(line) > 4096:
                continue
            got = self.wire.mangle(line + b"\n")
            if got is None:
                continue
            if self.wire.f.reset and got.startswith(b"DATA") and self.wire.rng.random() < self.wire.f.reset:
                self.board.reset()  # power loss: the upload is gone, the stored program stays
                continue
            for out in self.board.receive(got):
                self._send(out)

    def _send(self, line: bytes) -> None:
        mangled = self.wire.mangle(line)
        if mangled is not None:
            start = max(self.out_free, time.monotonic() + self.wire.f.latency_s)
            self.out_free = start + len(mangled) * self.byte_s
            self.pending.append((self.out_free, mangled))

    def due(self) -> bytes:
        """Bytes to write now (after polling the board)."""
        self._process(time.monotonic())
        for line in self.board.poll():
            self._send(line)
        now = time.monotonic()
        ready = [b for t, b in self.pending if t <= now]
        self.pending = [(t, b) for t, b in self.pending if t > now]
        return b"".join(ready)

    def timeout(self) -> float:
        """How long the loop may sleep."""
        t = 0.05
        wake = self.board.next_wakeup_ms()
        if wake is not None:
            t = min(t, max(0.0, (wake - self.board.now_ms()) / 1000))
        if self.pending:
            t = min(t, max(0.0, min(p[0] for p in self.pending) - time.monotonic()))
        if self.arrivals:
            t = min(t, max(0.0, self.arrivals[0][0] - time.monotonic()))
        return t

    def disconnected(self) -> bool:
        return self.wire.f.disconnect_after is not None and self.wire.received >= self.wire.f.disconnect_after


def serve_pty(board: Board, faults: Faults, seed: int = 0, announce=print, baud: int | None = None) -> None:  # noqa: ANN001
    """Serve on a new pseudo-terminal until killed; announces the slave's path. `baud` paces the
    line like a real serial link (a pty itself has no speed)."""
    master, slave = os.openpty()
    tty.setraw(slave)
    announce(os.ttyname(slave))
    sys.stdout.flush()
    server = Server(board, faults, seed, baud)
    # a host that stops reading must not stall the board: what does not fit the pty's buffer is
    # lost, as a UART's transmit FIFO would drop it
    os.set_blocking(master, False)
    sel = selectors.DefaultSelector()
    sel.register(master, selectors.EVENT_READ)
    if hasattr(board, "fileno"):  # a firmware process: its answers wake the loop
        sel.register(board.fileno(), selectors.EVENT_READ, "board")
    cut = False
    while True:
        for key, _ in sel.select(server.timeout()):
            if key.data == "board":
                continue  # read by server.due() below
            try:
                data = os.read(master, 4096)
            except BlockingIOError:
                continue
            except OSError:  # no host has the slave open
                data = b""
                time.sleep(0.01)
            if data and not cut:
                server.feed(data)
                if server.disconnected():
                    cut = True  # stop answering, as if the cable were pulled
        out = server.due()
        if out and not cut:
            with contextlib.suppress(OSError):  # BlockingIOError included: a full buffer drops it
                os.write(master, out)


def serve_tcp(board: Board, host: str, port: int, faults: Faults, seed: int = 0, announce=print,  # noqa: ANN001
              baud: int | None = None) -> None:
    """Serve on a TCP port (one host at a time) until killed; announces `socket://host:port`."""
    srv = socket.create_server((host, port))
    announce(f"socket://{host}:{srv.getsockname()[1]}")
    sys.stdout.flush()
    cuts = 0
    while True:
        conn, _ = srv.accept()
        conn.setblocking(False)
        clean = faults.disconnects is not None and cuts >= faults.disconnects
        server = Server(board, dataclasses.replace(faults, disconnect_after=None) if clean else faults, seed, baud)
        sel = selectors.DefaultSelector()
        sel.register(conn, selectors.EVENT_READ)
        if hasattr(board, "fileno"):  # a firmware process: its answers wake the loop
            sel.register(board.fileno(), selectors.EVENT_READ, "board")
        alive = True
        while alive:
            for key, _ in sel.select(server.timeout()):
                if key.data == "board":
                    continue
                try:
                    data = conn.recv(4096)
                except BlockingIOError:
                    continue
                except OSError:
                    data = b""
                if not data:
                    alive = False
                    break
                server.feed(data)
                if server.disconnected():
                    alive = False
                    cuts += 1
                    break
            out = server.due()
            if out and alive:
                try:
                    conn.sendall(out)
                except OSError:
                    alive = False
        sel.close()
        conn.close()
