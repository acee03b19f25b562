"""Writing recordings (`gapbench.recording/1`): the one writer, for trials and synthetic recordings.

A recording is written as it is made: `recording.json` is replaced atomically whenever its
description changes (so a reader always sees a whole one), `telemetry.csv` and `frames.csv`
are appended a line at a time and flushed (a host killed mid-trial leaves every row written so
far), and the video is written by whoever makes the frames (`bench.capture` for a camera,
`calibration.synth` for a rendered scene).
"""

from __future__ import annotations

import json
import threading
from pathlib import Path
from typing import IO, Any

import numpy as np

from calibration.recording import (
    FRAMES_COLUMNS,
    RECORDING_FORMAT,
    TELEMETRY_COLUMNS,
    ArenaMarker,
    Obstacle,
    RobotSpec,
)
from sim.files import write_atomic


def robot_json(spec: RobotSpec) -> dict[str, Any]:
    """A robot's entry of recording.json's `robots`."""
    doc: dict[str, Any] = {
        "marker_offset_cm": list(spec.marker_offset_cm),
        "marker_yaw_deg": spec.marker_yaw_deg,
        "marker_height_cm": spec.marker_height_cm,
        "wheel_base_cm": spec.wheel_base_cm,
        "footprint_cm": [list(p) for p in spec.footprint_cm],
        "sensors": [
            {
                "id": m.id,
                "type": m.type,
                "pos_cm": list(m.pos_cm),
                "yaw_deg": m.yaw_deg,
                **({"length_cm": m.length_cm} if m.type == "brush" else {}),
            }
            for m in spec.sensors
        ],
    }
    if spec.genotype:
        doc["genotype"] = spec.genotype
    return doc


def recording_meta(
    *,
    kind: str,
    protocol: str,
    arena_cm: tuple[float, float],
    obstacles: tuple[Obstacle, ...] = (),
    K: list[list[float]] | np.ndarray,
    dist: list[float] | np.ndarray,
    video: str,
    dictionary: str,
    arena_markers: tuple[ArenaMarker, ...],
    robots: dict[str, RobotSpec],
    camera_extra: dict[str, Any] | None = None,
    trial: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """recording.json's document. `camera_extra` adds the compatible camera fields (`latency_s`,
    `latency_sd_s`, `timestamps`); `trial` is the bench's own section (docs/bench.md)."""
    meta: dict[str, Any] = {
        "format": RECORDING_FORMAT,
        "kind": kind,
        "protocol": protocol,
        "arena": {
            "width_cm": arena_cm[0],
            "height_cm": arena_cm[1],
            "obstacles": [
                {"center_cm": list(o.center_cm), "size_cm": list(o.size_cm), "yaw_deg": o.yaw_deg} for o in obstacles
            ],
        },
        "camera": {
            "video": video,
            "frames": "frames.csv",
            "K": np.asarray(K, float).tolist(),
            "dist": np.asarray(dist, float).ravel().tolist(),
            **(camera_extra or {}),
        },
        "markers": {
            "dictionary": dictionary,
            "arena": [
                {"id": m.id, "center_cm": list(m.center_cm), "size_cm": m.size_cm, "yaw_deg": m.yaw_deg}
                for m in arena_markers
            ],
            "robots": {n: {"id": s.marker_id, "size_cm": s.marker_size_cm} for n, s in robots.items()},
        },
        "robots": {n: robot_json(s) for n, s in robots.items()},
        "telemetry": "telemetry.csv",
    }
    if trial is not None:
        meta["trial"] = trial
    return meta


def telemetry_row(
    t: float, robot: str, board_ms: int, seq: int, ir: Any, brush: Any, hall: int, left: str, right: str
) -> str:
    """One telemetry.csv row (no newline)."""
    vals = [f"{t:.6f}", robot, str(board_ms), str(seq)] + [str(int(v)) for v in ir] + [str(int(v)) for v in brush]
    return ",".join(vals + [str(int(hall)), left, right])


class RecordingWriter:
    """A recording directory being written; thread-safe (boards and the camera write at once).

    Args:
        root: the directory (created).
        meta: recording.json's first version.
    """

    def __init__(self, root: Path, meta: dict[str, Any]):
        self.root = root
        root.mkdir(parents=True, exist_ok=True)
        self.meta = meta
        self.lock = threading.Lock()
        self.write_meta()
        self._tel: IO[str] = (root / meta.get("telemetry", "telemetry.csv")).open("w", buffering=1)
        self._tel.write(",".join(TELEMETRY_COLUMNS) + "\n")
        self._frames: IO[str] = (root / meta["camera"].get("frames", "frames.csv")).open("w", buffering=1)
        self._frames.write(",".join(FRAMES_COLUMNS) + "\n")
        self.telemetry_lines: dict[str, int] = {}
        self.frame_rows = 0

    def write_meta(self) -> None:
        """Replace recording.json with the current `meta` (atomically)."""
        with self.lock:
            write_atomic(self.root / "recording.json", (json.dumps(self.meta, indent=2) + "\n").encode())

    def update_trial(self, **fields: Any) -> None:
        """Merge fields into the `trial` section and rewrite recording.json."""
        with self.lock:
            self.meta.setdefault("trial", {}).update(fields)
        self.write_meta()

    def telemetry(self, row: str, robot: str) -> None:
        with self.lock:
            self._tel.write(row + "\n")
            self.telemetry_lines[robot] = self.telemetry_lines.get(robot, 0) + 1

    def frame(self, index: int, t: float) -> None:
        with self.lock:
            self._frames.write(f"{index},{t:.6f}\n")
            self.frame_rows += 1

    def close(self) -> None:
        with self.lock:
            self._tel.close()
            self._frames.close()

    def __enter__(self) -> RecordingWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
