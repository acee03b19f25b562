"""The board side of `gapbench.board/1`: the monitor a robot board runs, independent of the wire.

`Board.receive(line)` answers one host line; `Board.poll()` advances the stored program in
real time (one `(send main N)` pauses N ticks) and emits telemetry. Time comes from an
injected clock (seconds), so tests can drive it.
"""

from __future__ import annotations

import csv
import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from firmware_cpl import protocol as p
from firmware_cpl.devices import StaticDevices
from firmware_cpl.errors import BoardError, CplError
from firmware_cpl.interpreter import Machine, check_program
from firmware_cpl.syntax import Program

Sample = tuple[tuple[int, int, int, int], tuple[int, int, int, int], int]


class StaticSensors:
    """The same readings at every moment."""

    def __init__(self, ir: tuple[int, int, int, int] = (0, 0, 0, 0), brush: tuple[int, int, int, int] = (0, 0, 0, 0),
                 hall: int = 0):
        self.value: Sample = (ir, brush, hall)

    def sample(self, board_ms: int) -> Sample:
        return self.value


class ScriptedSensors:
    """Readings from a CSV `t_ms,ir1,ir2,ir3,ir4,b1,b2,b3,b4,hall`: each row holds from its time on."""

    COLUMNS = ("t_ms", "ir1", "ir2", "ir3", "ir4", "b1", "b2", "b3", "b4", "hall")

    def __init__(self, path: str | Path):
        path = Path(path)
        try:
            rows = list(csv.DictReader(path.open(newline="")))
        except OSError as exc:
            raise BoardError(f"{path}: cannot read sensor script: {exc.strerror or exc}") from None
        if not rows or list(rows[0].keys()) != list(self.COLUMNS):
            raise BoardError(f"{path}: sensor script needs the columns {','.join(self.COLUMNS)}")
        self.times: list[int] = []
        self.values: list[Sample] = []
        for n, row in enumerate(rows, 2):
            try:
                v = [int(row[c]) for c in self.COLUMNS]
            except (TypeError, ValueError):
                raise BoardError(f"{path}:{n}: every field must be an integer") from None
            if any(not 0 <= x <= 255 for x in v[1:5]) or any(x not in (0, 1) for x in v[5:]):
                raise BoardError(f"{path}:{n}: IR must be 0..255, brushes and hall 0 or 1")
            if self.times and v[0] < self.times[-1]:
                raise BoardError(f"{path}:{n}: field t_ms = {v[0]}: times must not decrease")
            self.times.append(v[0])
            self.values.append(((v[1], v[2], v[3], v[4]), (v[5], v[6], v[7], v[8]), v[9]))

    def sample(self, board_ms: int) -> Sample:
        import bisect

        i = bisect.bisect_right(self.times, board_ms) - 1
        return self.values[max(i, 0)]


@dataclass
class _Upload:
    nbytes: int
    crc32: int
    data: bytearray = field(default_factory=bytearray)


class Board:
    """One board: a stored program (its flash), an open upload, a running machine, telemetry."""

    def __init__(self, *, board_id: str = "emu-1", fw_version: str = "gapbench-emu-1", int_bits: int = 32,
                 tick_ms: int = 10, max_program_bytes: int = 65536, sensors: object | None = None,
                 clock: Callable[[], float] = time.monotonic, step_cost_ms: float = 0.0):
        self.board_id, self.fw_version = board_id, fw_version
        # compute time of one program step (sense, evaluate, send): its motor words take effect this
        # long after the step began and the next step starts this much later than the pause asks
        self.step_cost_ms = float(step_cost_ms)
        self.int_bits, self.tick_ms, self.max_program_bytes = int_bits, tick_ms, max_program_bytes
        self.sensors = sensors or StaticSensors()
        self.clock = clock
        self.t0 = clock()
        self.stored: tuple[str, int, Program] | None = None  # text, crc32, program: survives resets
        self.lights = "00000000"  # light1..8 as they are now (not cleared by a reset of the monitor)
        self.light_log: deque[tuple[int, str]] = deque([(0, self.lights)], maxlen=4096)  # (board ms, lights)
        self.reset()

    # --- state -----------------------------------------------------------------------------------
    def reset(self) -> None:
        """Power cycle: everything but the stored program is lost."""
        self.upload: _Upload | None = None
        self.machine: Machine | None = None
        self.devices = StaticDevices()
        self.out_motors: tuple[str, str] = ("stop", "stop")  # the words in effect at the motors
        # words still being computed: (due ms, motor words, lights)
        self.pending: list[tuple[float, tuple[str, str], str]] = []
        self.next_run_ms: float = 0
        self.telemetry_ms: int | None = None
        self.next_telemetry_ms = 0
        self.seq = 0
        self.watchdog_s = 0.0
        self.last_host = self.clock()
        self.report_lights = False  # LIGHTS ON (extension): an L line at every change of the lights
        self.events: list[bytes] = []

    def now_ms(self) -> int:
        """Milliseconds since the board started."""
        return int((self.clock() - self.t0) * 1000)

    @property
    def state(self) -> str:
        if self.upload is not None:
            return "upload"
        return "running" if self.machine is not None else "idle"

    def _stop(self) -> None:
        self.machine = None
        self.devices.write("motor1", "stop")
        self.devices.write("motor2", "stop")
        self.pending.clear()
        self.out_motors = ("stop", "stop")

    @property
    def motors(self) -> tuple[str, str]:
        """(left, right) motor words in effect now (after the step cost of the step that sent them)."""
        self._apply_due(self.now_ms())
        return self.out_motors

    def _apply_due(self, now: float) -> None:
        while self.pending and self.pending[0][0] <= now:
            _, self.out_motors, lights = self.pending.pop(0)
            self._set_lights(lights)

    def _lights_sent(self) -> str:
        sent = self.devices.sent
        return "".join("1" if sent.get(f"light{i}") == "on" else "0" for i in range(1, 9))

    def _set_lights(self, lights: str) -> None:
        """The lights change now: logged at this board time (when they are seen) and reported."""
        if lights == self.lights:
            return
        ms = self.now_ms()
        self.lights = lights
        self.light_log.append((ms, lights))
        if self.report_lights:
            self.events.append(p.format_board(p.LightLine(ms, lights)))

    def lights_at(self, board_ms: float) -> str:
        """The lights as they were at a board time (the newest change at or before it)."""
        for ms, lights in reversed(self.light_log):
            if ms <= board_ms:
                return lights
        return self.light_log[0][1]

    # --- host lines ------------------------------------------------------------------------------
    def receive(self, line: bytes) -> list[bytes]:
        """Answer one line from the host (a framed line ending in a newline)."""
        self.last_host = self.clock()
        try:
            text = p.unframe(line)
        except p.CrcError:
            return [p.format_board(p.Err("CRC"))]
        except p.FrameError:
            return [p.format_board(p.Err("CRC", "frame"))]
        try:
            req = p.parse_request(text)
        except p.ProtocolError as exc:
            return [p.format_board(p.Err("REQUEST", str(exc)))]
        except Exception as exc:  # noqa: BLE001 - no line may kill the board
            return [p.format_board(p.Err("REQUEST", f"unreadable ({type(exc).__name__})"))]
        try:
            return [p.format_board(self._answer(req))]
        except Exception as exc:  # noqa: BLE001 - answered, and the board goes on
            self._stop()
            return [p.format_board(p.Err("INTERNAL", type(exc).__name__))]

    def _answer(self, req: p.Request) -> p.Ok | p.Err:  # noqa: C901 - one branch per request
        if isinstance(req, p.Hello):
            return p.hello_answer(self.board_id, self.fw_version, self.int_bits, self.tick_ms, self.max_program_bytes)
        if isinstance(req, p.Ping):
            return p.Ok("PONG", (str(self.now_ms()),))
        if isinstance(req, p.Info):
            stored = f"{self.stored[1]:08X}" if self.stored else "none"
            return p.Ok("INFO", (self.state, stored, str(self.now_ms())))
        if isinstance(req, p.Begin):
            if self.machine is not None:
                return p.Err("STATE", "running")
            if req.nbytes > self.max_program_bytes:
                return p.Err("SIZE", str(self.max_program_bytes))
            self.upload = _Upload(req.nbytes, req.crc32)
            return p.Ok("BEGIN")
        if isinstance(req, p.Data):
            up = self.upload
            if up is None:
                return p.Err("STATE", "no-upload")
            have = len(up.data)
            end = req.offset + len(req.payload)
            if end > up.nbytes:
                return p.Err("SIZE", str(up.nbytes))
            if req.offset > have:
                return p.Err("OFFSET", str(have))
            if req.offset < have:  # a retry of a chunk already received (or overlapping it)
                overlap = bytes(up.data[req.offset:min(end, have)])
                if overlap != req.payload[:len(overlap)]:
                    return p.Err("OFFSET", str(have))
                up.data += req.payload[len(overlap):]
            else:
                up.data += req.payload
            return p.Ok("DATA", (str(len(up.data)),))
        if isinstance(req, p.Commit):
            up = self.upload
            if up is None:
                return p.Err("STATE", "no-upload")
            if len(up.data) != up.nbytes:
                return p.Err("INCOMPLETE", str(len(up.data)))
            crc = p.crc32(bytes(up.data))
            self.upload = None
            if crc != up.crc32:
                return p.Err("CHECKSUM", f"{crc:08X}")
            try:
                text = bytes(up.data).decode("utf-8")
                program = check_program(text, int_bits=self.int_bits)
            except UnicodeDecodeError:
                return p.Err("COMPILE", "1:1 the program is not UTF-8 text")
            except CplError as exc:
                return p.Err("COMPILE", f"{exc.line or 1}:{exc.col or 1} {exc.message}")
            except (RecursionError, MemoryError, ValueError, OverflowError) as exc:  # never kills the board
                return p.Err("COMPILE", f"1:1 the program cannot be compiled ({type(exc).__name__})")
            self.stored = (text, crc, program)
            return p.Ok("COMMIT", (f"{crc:08X}",))
        if isinstance(req, p.Abort):
            self.upload = None
            return p.Ok("ABORT")
        if isinstance(req, p.Run):
            if self.stored is None:
                return p.Err("STATE", "no-program")
            if self.upload is not None:
                return p.Err("STATE", "upload")
            self.devices = StaticDevices()
            self.machine = Machine(self.stored[2], self.devices, int_bits=self.int_bits)
            self.next_run_ms = self.now_ms()
            return p.Ok("RUN")
        if isinstance(req, p.Stop):
            self._stop()
            return p.Ok("STOP")
        if isinstance(req, p.Telemetry):
            self.telemetry_ms = req.period_ms
            self.next_telemetry_ms = self.now_ms()
            return p.Ok("TELEMETRY")
        if isinstance(req, p.Watchdog):
            self.watchdog_s = req.seconds
            return p.Ok("WATCHDOG")
        if isinstance(req, p.Lights):
            self.report_lights = req.on
            if req.on:  # where they stand now, before any change
                self.events.append(p.format_board(p.LightLine(self.now_ms(), self.lights)))
            return p.Ok("LIGHTS")
        return p.Err("REQUEST", "unsupported")

    # --- time ------------------------------------------------------------------------------------
    def poll(self) -> list[bytes]:
        """Run the program up to now and emit due telemetry; unsolicited lines to send."""
        out: list[bytes] = []
        now = self.now_ms()
        if self.machine is not None and self.watchdog_s > 0 and self.clock() - self.last_host > self.watchdog_s:
            self._stop()
        while self.machine is not None and self.next_run_ms <= now:
            ir, brush, hall = self.sensors.sample(int(self.next_run_ms))  # type: ignore[attr-defined]
            self.devices.set(ir, brush, hall)
            try:
                ticks = self.machine.run_until_pause()
            except CplError as exc:
                out.append(p.format_board(p.ProgramError(int(self.next_run_ms), exc.message)))
                self._stop()
                break
            except Exception as exc:  # noqa: BLE001 - a program's fault stops it, never the board
                out.append(p.format_board(p.ProgramError(int(self.next_run_ms), f"internal: {type(exc).__name__}")))
                self._stop()
                break
            if ticks is None:  # the program ended
                self._stop()
                break
            if self.step_cost_ms > 0:
                self.pending.append((self.next_run_ms + self.step_cost_ms, self.devices.motors, self._lights_sent()))
            else:
                self.out_motors = self.devices.motors
                self._set_lights(self._lights_sent())
            self.next_run_ms += max(ticks, 1) * self.tick_ms + self.step_cost_ms
        self._apply_due(now)
        if self.telemetry_ms is not None and self.next_telemetry_ms <= now:
            ir, brush, hall = self.sensors.sample(now)  # type: ignore[attr-defined]
            left, right = self.out_motors
            out.append(p.format_board(p.TelemetryLine(now, self.seq, ir, brush, hall, left, right)))
            self.seq += 1
            self.next_telemetry_ms = max(self.next_telemetry_ms + self.telemetry_ms, now - self.telemetry_ms)
        if self.events:
            out, self.events = self.events + out, []
        return out

    def next_wakeup_ms(self) -> int | None:
        """When poll() has something to do next (board ms), or None."""
        if self.events:
            return self.now_ms()
        times = []
        if self.machine is not None:
            times.append(math.ceil(self.next_run_ms))
        if self.pending:
            times.append(math.ceil(self.pending[0][0]))
        if self.telemetry_ms is not None:
            times.append(self.next_telemetry_ms)
        return min(times) if times else None
