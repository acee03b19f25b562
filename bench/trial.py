"""Trials: upload programs, start telemetry and the camera, run the robots, stop them, and write a
recording (`gapbench.recording/1`) that is readable whatever happened.

Three parts: a `BoardSession` per board (bench.board_session), a `CameraRecorder` (bench.capture)
and the one `RecordingWriter` (calibration.recording_writer). The main thread waits for the
first frame and every board, says go, waits for the duration, a Ctrl-C or the first error, then
stops everything, writes the timing figures and says whether they pass the quality gates
(calibration.timing).
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from bench.board_session import TELEMETRY_MS, BoardSession, TrialControl, TrialRobot, clock_json
from bench.capture import SOURCE_STAMPS_NAME, VIDEO_NAME, CameraRecorder, CaptureError, open_source
from bench.errors import CliError
from bench.lab import Lab, robot_spec
from calibration.recording_writer import RecordingWriter, recording_meta
from calibration.timing import timing_problems

# a board stops its program after this long without a host line (a dead host's robots stop by themselves)
DEFAULT_WATCHDOG_S = 2.0

__all__ = ["DEFAULT_WATCHDOG_S", "TELEMETRY_MS", "TrialResult", "TrialRobot", "genome_program", "run_trial",
           "script_program"]


@dataclass
class TrialResult:
    out: Path
    frames: int
    telemetry: dict[str, int]
    notes: list[str]
    started: float | None
    stopped: float | None
    ok: bool
    timing: dict[str, Any] | None = None
    warnings: list[str] | None = None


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


class _SourceStamps:
    """frames_source.csv: the camera's own counter and stamp per recorded frame (opened on the first)."""

    def __init__(self, path: Path):
        self.path = path
        self.fh: IO[str] | None = None
        self.lock = threading.Lock()

    def __call__(self, frame: int, seq: int | None, t: float | None) -> None:
        with self.lock:
            if self.fh is None:
                self.fh = self.path.open("w", buffering=1)
                self.fh.write("frame,source_seq,source_t\n")
            self.fh.write(f"{frame},{'' if seq is None else seq},{'' if t is None else f'{t:.6f}'}\n")

    def close(self) -> bool:
        """Close the file; whether there is one."""
        with self.lock:
            if self.fh is not None:
                self.fh.close()
            return self.fh is not None


def timing_line(timing: dict[str, Any]) -> str:
    """One line of a trial's timing figures (what the quality gates look at)."""
    cam = timing.get("camera", {})
    nominal = cam.get("nominal_fps")
    gap = cam.get("max_gap_s")
    parts = [
        f"{cam.get('fps', 0.0):.1f} fps" + (f" of {nominal:.1f}" if nominal else ""),
        f"{cam.get('dropped', 0)} dropped",
        f"max gap {gap * 1000:.0f} ms" if gap is not None else "no gap measured",
    ]
    for name, t in timing.get("telemetry", {}).items():
        clock = timing.get("clocks", {}).get(name, {})
        sd = clock.get("sd_s")
        parts.append(f"{name} telemetry loss {t.get('loss', 0.0):.1%}, clock "
                     + (f"+-{sd * 1000:.1f} ms" if sd is not None else "unknown"))
    return "timing: " + ", ".join(parts)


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
    without a host line (`WATCHDOG`, spec/board-protocol.md), and the host pings it at least
    four times as often while the trial runs: a host that dies (SIGKILL, a crash, a pulled
    cable) leaves robots that stop by themselves instead of driving on. The watchdog is turned
    off again when the trial ends."""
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
    meta = recording_meta(
        kind=kind,
        protocol=protocol,
        arena_cm=arena_cm,
        K=lab.K,
        dist=lab.dist,
        video=VIDEO_NAME,
        dictionary=lab.dictionary,
        arena_markers=lab.arena_markers,
        robots=specs,
        camera_extra={"latency_s": lab.latency_s, "latency_sd_s": lab.latency_sd_s},
        trial={
            "status": "recording",
            "duration_s": duration_s,
            "ports": {r.name: r.port for r in robots},
            "camera_source": camera,
            "notes": [],
        },
    )
    writer = RecordingWriter(out, meta)
    ctl = TrialControl(len(robots))
    stamps = _SourceStamps(out / SOURCE_STAMPS_NAME)
    recorder: CameraRecorder | None = None
    try:
        recorder = CameraRecorder(open_source(camera), out / VIDEO_NAME, writer.frame, ctl.fail,
                                  on_source_stamp=stamps)
    except CaptureError as exc:
        ctl.fail(str(exc))
        (out / VIDEO_NAME).touch()
    sessions = [BoardSession(r, writer, ctl, watchdog_s=watchdog_s, say=say,
                             ready_timeout_s=first_frame_timeout_s + 30) for r in robots]
    threads = [threading.Thread(target=s.run, daemon=True, name=f"trial-{s.robot.name}") for s in sessions]
    if recorder is not None:
        recorder.start()
    for th in threads:
        th.start()
    started = stopped = None
    interrupted = False
    try:
        if recorder is not None and not recorder.first.wait(first_frame_timeout_s):
            ctl.fail(f"camera {camera}: no frame within {first_frame_timeout_s:g} s")
        try:
            ctl.ready.wait(timeout=60)
        except threading.BrokenBarrierError:
            ctl.fail("a board did not get ready")
        if not ctl.stop.is_set():
            started = time.monotonic()
            writer.update_trial(status="running", run_t=started)  # a host that dies from here on keeps it
            ctl.go.set()
            say(f"running for {duration_s:g} s")
            ctl.stop.wait(max(0.0, started + duration_s - time.monotonic()))
    except KeyboardInterrupt:
        interrupted = True
        ctl.note("interrupted (Ctrl-C): stopped early")
    finally:
        ctl.stop.set()
        ctl.go.set()
        with contextlib.suppress(threading.BrokenBarrierError):
            ctl.ready.abort()
        stopped = time.monotonic()
        for th in threads:
            th.join(timeout=10)
        if recorder is not None:
            recorder.stop()
        if stamps.close():
            writer.meta["camera"]["source_stamps"] = SOURCE_STAMPS_NAME
        writer.close()
        frames = writer.frame_rows
        if frames == 0:
            ctl.note("no camera frame was captured")
        clocks = {s.robot.name: s.clock() for s in sessions}  # fitted once, written twice
        timing: dict[str, Any] = {
            "camera": recorder.stats.figures(lab.fps, (started, stopped) if started is not None else None)
            if recorder is not None else {},
            "telemetry": {s.robot.name: s.telemetry_figures() for s in sessions},
            "clocks": {n: clock_json(c) for n, c in clocks.items()},
        }
        problems = timing_problems(timing) if frames else []
        timing["problems"] = problems
        notes = ctl.notes + ctl.errors
        writer.update_trial(
            status="interrupted" if interrupted else ("failed" if ctl.errors else "complete"),
            run_t=started,
            stop_t=stopped,
            frames=frames,
            telemetry_lines=dict(writer.telemetry_lines),
            clocks={n: c.to_json() for n, c in clocks.items() if c is not None},
            timing=timing,
            notes=notes,
        )
        if frames:
            say(timing_line(timing))
        for p in problems:
            say(f"warning: poor timing: {p}")
    if interrupted:
        raise KeyboardInterrupt
    return TrialResult(out, frames, {s.robot.name: writer.telemetry_lines.get(s.robot.name, 0) for s in sessions},
                       notes, started, stopped, not ctl.errors, timing, problems)
