"""One board's part of a trial, on its own thread and its own port.

HELLO, the verified upload, TELEMETRY and WATCHDOG; a burst of clock pings; RUN when the trial
says go; telemetry lines (each written with its arrival time) and a PING every `ping_s` (feeding
the watchdog and the clock estimate) until the trial says stop; then STOP, another burst of
pings, telemetry off and the watchdog cleared. The pings give the board clock on the host's
(`calibration.clock`), which the recording keeps so that readers place telemetry by board time,
not by arrival time, which a busy host delays.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from calibration.clock import BoardClock, fit_clock
from calibration.recording_writer import RecordingWriter, telemetry_row

TELEMETRY_MS = 25  # lines every 25 ms: loops from 51 ms up are resolved (calibration.fit_loop)
PING_BURST = 12  # pings before RUN and after STOP: the shortest round trip bounds the clock
MAX_PING_S = 0.25  # while running, at least this often (the watchdog's quarter if shorter)


@dataclass
class TrialRobot:
    name: str
    port: str
    genome: Any | None = None
    genome_path: Path | None = None
    program: Callable[[Any], str] | None = None  # board info (HELLO) -> CPL text to upload


@dataclass
class TrialControl:
    """What the trial's threads share: stop, the first errors, readiness and the go signal."""

    boards: int
    stop: threading.Event = field(default_factory=threading.Event)
    go: threading.Event = field(default_factory=threading.Event)
    errors: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def __post_init__(self) -> None:
        self.ready = threading.Barrier(self.boards + 1)

    def fail(self, msg: str) -> None:
        with self.lock:
            self.errors.append(msg)
        self.stop.set()

    def note(self, msg: str) -> None:
        with self.lock:
            self.notes.append(msg)


class BoardSession:
    """Runs `robot`'s board for a trial (`run` is the thread's target)."""

    def __init__(
        self,
        robot: TrialRobot,
        writer: RecordingWriter,
        ctl: TrialControl,
        *,
        watchdog_s: float,
        say: Callable[[str], None],
        ready_timeout_s: float,
    ):
        self.robot, self.writer, self.ctl = robot, writer, ctl
        self.watchdog_s, self.say, self.ready_timeout_s = watchdog_s, say, ready_timeout_s
        self.pings: list[tuple[float, int, float]] = []  # (host sent, board ms, host received)
        self.arrivals: list[tuple[float, int]] = []  # telemetry (host arrival, board ms)
        self.seqs: list[int] = []
        self.ping_s = min(MAX_PING_S, watchdog_s / 4) if watchdog_s > 0 else MAX_PING_S

    # --- lines ---------------------------------------------------------------------------------
    def on_line(self, line: object) -> None:
        from firmware_cpl import protocol as p

        t = time.monotonic()
        name = self.robot.name
        if isinstance(line, p.TelemetryLine):
            self.arrivals.append((t, line.board_ms))
            self.seqs.append(line.seq)
            self.writer.telemetry(
                telemetry_row(t, name, line.board_ms, line.seq, line.ir, line.brush, line.hall,
                              line.motor_left, line.motor_right),
                name,
            )
        elif isinstance(line, p.ProgramError):
            self.ctl.fail(f"robot {name}: the program stopped with an error at board {line.board_ms} ms: "
                          f"{line.message}")

    def ping(self, link: Any) -> None:
        from firmware_cpl import protocol as p

        sent = time.monotonic()
        ans = link.request(p.Ping(), "PONG")
        got = time.monotonic()
        if isinstance(ans, p.Ok) and ans.fields and ans.fields[0].isdigit():
            self.pings.append((sent, int(ans.fields[0]), got))

    def clock(self) -> BoardClock | None:
        if not self.pings:
            return None
        pings = np.array(self.pings, float)
        arr = np.array(self.arrivals, float).reshape(-1, 2)
        return fit_clock(pings[:, 0], pings[:, 1], pings[:, 2], arr[:, 0], arr[:, 1])

    def telemetry_figures(self) -> dict[str, Any]:
        """recording.json's `trial.timing.telemetry.<robot>`: lines, lost (seq gaps), loss."""
        n = len(self.seqs)
        if n < 2:
            return {"lines": n, "lost": 0, "loss": 0.0}
        s = sorted(self.seqs)
        lost = sum(max(0, b - a - 1) for a, b in zip(s, s[1:]))
        return {"lines": n, "lost": lost, "loss": round(lost / (n + lost), 6)}

    # --- the session -----------------------------------------------------------------------------
    def _prepare(self) -> Any:
        from firmware_cpl import protocol as p
        from firmware_cpl.host import BoardLink

        r = self.robot
        link = BoardLink(r.port, timeout=1.0, on_line=self.on_line)
        try:
            info = link.hello()
            if r.program is not None:
                res = link.upload(r.program(info).encode())
                self.say(f"{r.name}: uploaded {res.nbytes} bytes to {r.port}, CRC-32 {res.crc32:08X} confirmed "
                         f"({info.board_id})")
            link.ok(p.Telemetry(TELEMETRY_MS), "TELEMETRY")
            # always sent: 0 also clears a watchdog that an earlier host left set
            link.ok(p.Watchdog(self.watchdog_s), "WATCHDOG")
            for _ in range(PING_BURST):
                self.ping(link)
        except Exception:
            link.close()
            raise
        return link

    def _run(self, link: Any) -> None:
        from firmware_cpl import protocol as p

        self.ctl.go.wait()
        if self.ctl.stop.is_set():
            return
        from firmware_cpl.host import LinkDropped

        link.ok(p.Run(), "RUN")
        next_ping = time.monotonic() + self.ping_s
        while not self.ctl.stop.is_set():
            try:
                line = link.read_line(min(time.monotonic() + 0.2, next_ping))
            except LinkDropped as exc:  # reopened: is the program still running?
                self._after_drop(link, exc)
                continue
            if line is not None:
                self.on_line(line)
            if time.monotonic() >= next_ping:  # feeds the board's watchdog and the clock estimate
                self.ping(link)
                next_ping = time.monotonic() + self.ping_s

    def _after_drop(self, link: Any, exc: Exception) -> None:
        """The port dropped mid-trial and was reopened: a board that kept running gets its
        telemetry and watchdog again and the trial goes on (the gap is noted); a board that reset
        (no longer running) ends the trial as failed."""
        from firmware_cpl import protocol as p

        r = self.robot
        state, _, _ = link.info()
        if state != "running":
            raise RuntimeError(f"the port dropped and the board is {state} now (it reset?): {exc}")
        link.ok(p.Telemetry(TELEMETRY_MS), "TELEMETRY")
        link.ok(p.Watchdog(self.watchdog_s), "WATCHDOG")
        self.ctl.note(f"robot {r.name}: the port dropped and was reopened; the program kept running "
                      "(telemetry has a gap)")

    def _finish(self, link: Any) -> None:
        from firmware_cpl import protocol as p

        r = self.robot
        try:
            link.request(p.Stop(), "STOP", retries=3)
        except Exception as exc:  # noqa: BLE001
            self.ctl.note(f"robot {r.name}: STOP not confirmed: {exc}")
        try:
            for _ in range(PING_BURST):
                self.ping(link)
        except Exception as exc:  # noqa: BLE001 - the clock then rests on the pings before
            self.ctl.note(f"robot {r.name}: clock pings after STOP failed: {exc}")
        tail: list[tuple[Any, str]] = [(p.Telemetry(None), "TELEMETRY")]
        if self.watchdog_s > 0:
            tail.append((p.Watchdog(0.0), "WATCHDOG"))
        for req, what in tail:
            try:
                link.request(req, what, retries=3)
            except Exception as exc:  # noqa: BLE001
                self.ctl.note(f"robot {r.name}: {what} not confirmed: {exc}")
        link.close()

    def run(self) -> None:
        r = self.robot
        link = None
        try:
            link = self._prepare()
        except Exception as exc:  # noqa: BLE001 - reported in the recording and the CLI
            self.ctl.fail(f"robot {r.name} on {r.port}: {exc}")
        try:
            self.ctl.ready.wait(timeout=self.ready_timeout_s)
        except threading.BrokenBarrierError:
            self.ctl.stop.set()
        if link is None:
            return
        try:
            if not self.ctl.stop.is_set():
                self._run(link)
        except Exception as exc:  # noqa: BLE001
            self.ctl.fail(f"robot {r.name} on {r.port}: {exc}")
        finally:
            self._finish(link)


def clock_json(clock: BoardClock | None) -> dict[str, Any]:
    return clock.to_json() if clock is not None else {"pings": 0}
