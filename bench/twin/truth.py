"""How truthfully a recording made on the twin placed the world in time.

The twin knows what a lab cannot: when each camera frame was published (the `X-Timestamp` of
its part in the MJPEG stream, kept in the recording's `frames_source.csv`), how many frames it
served (`X-Frame`), and each board's clock origin (`/state` `board_t0`). This compares a
recording's frame times and its telemetry placed by board clock with them.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np

from calibration.recording import read_recording


def _source_stamps(path: Path) -> dict[int, tuple[int, float]]:
    out = {}
    with path.open(newline="") as fh:
        for row in csv.DictReader(fh):
            if row["source_seq"] and row["source_t"]:
                out[int(row["frame"])] = (int(row["source_seq"]), float(row["source_t"]))
    return out


def _pct(a: np.ndarray, q: float) -> float | None:
    return round(float(np.percentile(a, q)), 6) if len(a) else None


def recording_truth(rec_dir: str | Path, board_t0: dict[str, float]) -> dict[str, Any]:
    """Figures over the run (trial `run_t` to `stop_t`): frames served and recorded, the largest
    gap, grab time minus publish time, and telemetry placed on the host clock minus its true time
    (the middle of the board millisecond the line reports), with the arrival times' lateness."""
    rec = read_recording(rec_dir)
    trial = rec.meta.get("trial", {})
    t0, t1 = float(trial["run_t"]), float(trial["stop_t"])
    stamps = _source_stamps(Path(rec_dir) / str(rec.meta["camera"].get("source_stamps", "frames_source.csv")))
    grab = rec.frame_t + rec.camera_latency_s  # frames.csv's t
    frames = [(int(i), float(t)) for i, t in zip(rec.frame_index, grab, strict=True) if t0 <= t <= t1]
    seq = np.array([stamps[i][0] for i, _ in frames if i in stamps])
    late = np.array([t - stamps[i][1] for i, t in frames if i in stamps])
    t = np.array([t for _, t in frames])
    served = int(seq.max() - seq.min() + 1) if len(seq) else 0
    out: dict[str, Any] = {
        "frames_served": served,
        "frames_recorded": len(frames),
        "recorded_fraction": round(len(frames) / served, 4) if served else None,
        "max_gap_s": round(float(np.diff(t).max()), 6) if len(t) > 1 else None,
        "grab_minus_publish_s": {"median": _pct(late, 50), "p95": _pct(late, 95),
                                 "max": round(float(late.max()), 6) if len(late) else None},
        "telemetry": {},
    }
    for name, tel in rec.telemetry.items():
        if name not in board_t0:
            continue
        inside = (tel.t >= t0) & (tel.t <= t1)
        true = board_t0[name] + (tel.board_ms[inside] + 0.5) / 1000.0
        placed = rec.board_clock(name).to_host(tel.board_ms[inside])
        err = np.abs(placed - true)
        arrival = tel.t[inside] - true
        out["telemetry"][name] = {
            "lines": int(inside.sum()),
            "placed_error_s": {"p95": _pct(err, 95), "max": round(float(err.max()), 6) if len(err) else None},
            "arrival_late_s": {"median": _pct(arrival, 50), "p95": _pct(arrival, 95)},
        }
    return out
