"""Trials: upload programs, start telemetry and the camera, run the robots, stop them, and write a
recording (`gapbench.recording/1`) that is readable whatever happened.

One thread per board does everything on its port (HELLO, upload, TELEMETRY, RUN, reading
lines, STOP), one thread grabs camera frames; the main thread waits for the duration, a
Ctrl-C or the first error, then stops everything and finishes the files.
"""

from __future__ import annotations

import contextlib
import json
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2

from bench.errors import CliError
from bench.lab import Lab, robot_spec
from calibration.recording import RECORDING_FORMAT, TELEMETRY_COLUMNS, RobotSpec, robot_json
from sim.files import write_atomic

TELEMETRY_MS = 50
# a board stops its program after this long without a host line (a dead host's robots stop by themselves)
DEFAULT_WATCHDOG_S = 2.0


@dataclass
class TrialRobot:
    name: str
    port: str
    genome: Any | None = None
    genome_path: Path | None = None
    program: Callable[[Any], str] | None = None  # board info (HELLO) -> CPL text to upload


@dataclass
class TrialResult:
    out: Path
    frames: int
    telemetry: dict[str, int]
    notes: list[str]
    started: float | None
    stopped: float | None
    ok: bool


@dataclass
class _Shared:
    stop: threading.Event = field(default_factory=threading.Event)
    errors: list[str] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)
    run_at: float | None = None

    def fail(self, msg: str) -> None:
        with self.lock:
            self.errors.append(msg)
        self.stop.set()


def script_program(schedule: list[tuple[float, str, str]], name: str) -> Callable[[Any], str]:
    """A calibration script compiled for the board that answers HELLO."""
    from firmware_cpl.schedule import schedule_program

    def make(info: Any) -> str:
        return schedule_program(schedule, tick_ms=info.tick_ms, name=name)

    return make


def genome_program(genome: Any) -> Callable[[Any], str]:
    """A genome's controller compiled for the board's integer width and tick."""
    from firmware_cpl.compiler import CompileOptions, compile_genome

    def make(info: Any) -> str:
        return compile_genome(genome, CompileOptions(int_bits=info.int_bits, tick_ms=info.tick_ms))

    return make


VIDEO_NAME = "video.mkv"
"""Matroska (MPEG-4 part 2): written as it goes, so it stays readable if the host dies mid-trial
(an MP4's index is only written when the file is closed)."""


def _video_writer(path: Path, size: tuple[int, int]) -> cv2.VideoWriter:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 30.0, size)  # type: ignore[attr-defined]
    if not writer.isOpened():
        raise CliError(f"{path}: OpenCV cannot write Matroska video here")
    return writer


def _camera_source(text: str) -> int | str:
    return int(text) if text.isdigit() else text


def recording_meta(
    *,
    kind: str,
    protocol: str,
    arena_cm: tuple[float, float],
    lab: Lab,
    specs: dict[str, RobotSpec],
    notes: list[str],
    extra: dict[str, Any],
) -> dict[str, Any]:
    robots = {name: robot_json(s) for name, s in specs.items()}
    return {
        "format": RECORDING_FORMAT,
        "kind": kind,
        "protocol": protocol,
        "arena": {"width_cm": arena_cm[0], "height_cm": arena_cm[1], "obstacles": []},
        "camera": {"video": VIDEO_NAME, "frames": "frames.csv", "K": lab.K, "dist": lab.dist},
        "markers": {
            "dictionary": lab.dictionary,
            "arena": [
                {"id": m.id, "center_cm": list(m.center_cm), "size_cm": m.size_cm, "yaw_deg": m.yaw_deg}
                for m in lab.arena_markers
            ],
            "robots": {n: {"id": s.marker_id, "size_cm": s.marker_size_cm} for n, s in specs.items()},
        },
        "robots": robots,
        "telemetry": "telemetry.csv",
        "trial": {**extra, "notes": notes},
    }


def run_trial(
    robots: list[TrialRobot],
    *,
    lab: Lab,
    camera: str,
    arena_cm: tuple[float, float],
    duration_s: float,
    out: Path,
    kind: str = "contest",
    protocol: str = "contest",
    say: Callable[[str], None] = print,
    first_frame_timeout_s: float = 15.0,
    watchdog_s: float = DEFAULT_WATCHDOG_S,
) -> TrialResult:
    """Run one trial and write its recording into `out` (created; must not exist or be empty).

    With `watchdog_s` > 0 every board is told to stop its program after that many seconds
    without a host line (`WATCHDOG`, spec/board-protocol.md), and the host pings it four times
    as often while the trial runs: a host that dies (SIGKILL, a crash, a pulled cable) leaves
    robots that stop by themselves instead of driving on. The watchdog is turned off again
    when the trial ends."""
    from firmware_cpl import protocol as p
    from firmware_cpl.host import BoardLink

    for r in robots:
        if r.name not in lab.robots:
            raise CliError(f"robot {r.name}: not in the lab configuration (robots: {', '.join(sorted(lab.robots))})")
    out.mkdir(parents=True, exist_ok=True)
    specs = {
        r.name: robot_spec(r.name, lab.robots[r.name], r.genome, r.genome_path.name if r.genome_path else None)
        for r in robots
    }
    for r in robots:
        if r.genome_path is not None:
            (out / r.genome_path.name).write_bytes(r.genome_path.read_bytes())
    shared = _Shared()
    notes: list[str] = []

    def write_meta() -> None:
        meta = recording_meta(kind=kind, protocol=protocol, arena_cm=arena_cm, lab=lab, specs=specs, notes=notes,
                              extra=extra)
        write_atomic(out / "recording.json", (json.dumps(meta, indent=2) + "\n").encode())

    extra: dict[str, Any] = {
        "status": "recording",
        "duration_s": duration_s,
        "ports": {r.name: r.port for r in robots},
        "camera_source": camera,
    }
    write_meta()
    tel_fh = (out / "telemetry.csv").open("w", buffering=1)
    tel_fh.write(",".join(TELEMETRY_COLUMNS) + "\n")
    tel_count = {r.name: 0 for r in robots}
    frames_fh = (out / "frames.csv").open("w", buffering=1)
    frames_fh.write("frame,t\n")
    frame_count = [0]
    first_frame = threading.Event()
    ready = threading.Barrier(len(robots) + 1)
    go = threading.Event()

    def on_line(name: str, line: object) -> None:
        t = time.monotonic()
        if isinstance(line, p.TelemetryLine):
            row = [
                f"{t:.6f}",
                name,
                str(line.board_ms),
                str(line.seq),
                *map(str, line.ir),
                *map(str, line.brush),
                str(line.hall),
                line.motor_left,
                line.motor_right,
            ]
            with shared.lock:
                tel_fh.write(",".join(row) + "\n")
                tel_count[name] += 1
        elif isinstance(line, p.ProgramError):
            shared.fail(f"robot {name}: the program stopped with an error at board {line.board_ms} ms: {line.message}")

    def board_worker(r: TrialRobot) -> None:
        link = None
        try:
            link = BoardLink(r.port, timeout=1.0, on_line=lambda ln: on_line(r.name, ln))
            info = link.hello()
            if r.program is not None:
                res = link.upload(r.program(info).encode())
                say(
                    f"{r.name}: uploaded {res.nbytes} bytes to {r.port}, CRC-32 {res.crc32:08X} confirmed "
                    f"({info.board_id})"
                )
            link.ok(p.Telemetry(TELEMETRY_MS), "TELEMETRY")
            # always sent: 0 also clears a watchdog that an earlier host left set
            link.ok(p.Watchdog(watchdog_s), "WATCHDOG")
        except Exception as exc:  # noqa: BLE001 - reported in the recording and the CLI
            shared.fail(f"robot {r.name} on {r.port}: {exc}")
        try:
            ready.wait(timeout=first_frame_timeout_s + 30)
        except threading.BrokenBarrierError:
            shared.stop.set()
        try:
            if link is not None and not shared.stop.is_set():
                go.wait()
                if not shared.stop.is_set():
                    link.ok(p.Run(), "RUN")
                ping_every = watchdog_s / 4 if watchdog_s > 0 else math.inf
                next_ping = time.monotonic() + ping_every
                while not shared.stop.is_set():
                    line = link.read_line(min(time.monotonic() + 0.2, next_ping))
                    if line is not None:
                        on_line(r.name, line)
                    if time.monotonic() >= next_ping:  # keeps the board's watchdog fed (telemetry goes on_line)
                        link.request(p.Ping(), "PONG")
                        next_ping = time.monotonic() + ping_every
        except Exception as exc:  # noqa: BLE001
            shared.fail(f"robot {r.name} on {r.port}: {exc}")
        finally:
            if link is not None:
                ends: list[tuple[Any, str]] = [(p.Stop(), "STOP"), (p.Telemetry(None), "TELEMETRY")]
                if watchdog_s > 0:
                    ends.append((p.Watchdog(0.0), "WATCHDOG"))
                for req, what in ends:
                    try:
                        link.request(req, what, retries=3)
                    except Exception as exc:  # noqa: BLE001
                        with shared.lock:
                            notes.append(f"robot {r.name}: {what} not confirmed: {exc}")
                link.close()

    writer: list[cv2.VideoWriter] = []
    video = out / VIDEO_NAME

    def camera_worker() -> None:
        cap = cv2.VideoCapture(_camera_source(camera))
        if not cap.isOpened():
            shared.fail(f"camera {camera}: OpenCV cannot open it")
            first_frame.set()
            return
        try:
            while not shared.stop.is_set():
                ok, img = cap.read()
                t = time.monotonic()
                if not ok:
                    shared.fail(f"camera {camera}: no more frames after {frame_count[0]}")
                    break
                if not writer:
                    h, w = img.shape[:2]
                    writer.append(_video_writer(video, (w, h)))
                writer[0].write(img)
                frames_fh.write(f"{frame_count[0]},{t:.6f}\n")
                frame_count[0] += 1
                first_frame.set()
        except Exception as exc:  # noqa: BLE001 - reported in the recording and the CLI
            shared.fail(f"camera {camera}: {exc}")
            first_frame.set()
        finally:
            cap.release()

    threads = [threading.Thread(target=board_worker, args=(r,), daemon=True, name=f"trial-{r.name}") for r in robots]
    cam_thread = threading.Thread(target=camera_worker, daemon=True, name="trial-camera")
    cam_thread.start()
    for th in threads:
        th.start()
    started = stopped = None
    interrupted = False
    try:
        if not first_frame.wait(first_frame_timeout_s):
            shared.fail(f"camera {camera}: no frame within {first_frame_timeout_s:g} s")
        try:
            ready.wait(timeout=60)
        except threading.BrokenBarrierError:
            shared.fail("a board did not get ready")
        if not shared.stop.is_set():
            started = time.monotonic()
            shared.run_at = started
            extra.update(status="running", run_t=started)
            write_meta()  # a host that dies from here on still leaves the programs' start time
            go.set()
            say(f"running for {duration_s:g} s")
            end = started + duration_s
            while not shared.stop.is_set() and time.monotonic() < end:
                time.sleep(0.05)
    except KeyboardInterrupt:
        interrupted = True
        notes.append("interrupted (Ctrl-C): stopped early")
    finally:
        shared.stop.set()
        go.set()
        with contextlib.suppress(threading.BrokenBarrierError):
            ready.abort()
        stopped = time.monotonic()
        for th in threads:
            th.join(timeout=10)
        cam_thread.join(timeout=5)
        if writer:
            writer[0].release()
        elif not video.exists():
            # no frame at all: an empty but valid video keeps the recording readable
            try:
                _video_writer(video, (64, 48)).release()
            except CliError as exc:
                notes.append(str(exc))
            notes.append("no camera frame was captured")
        tel_fh.close()
        frames_fh.close()
        notes.extend(shared.errors)
        extra.update(
            status="interrupted" if interrupted else ("failed" if shared.errors else "complete"),
            run_t=started,
            stop_t=stopped,
            frames=frame_count[0],
            telemetry_lines=dict(tel_count),
        )
        write_meta()
    if interrupted:
        raise KeyboardInterrupt
    return TrialResult(out, frame_count[0], tel_count, notes, started, stopped, not shared.errors)
