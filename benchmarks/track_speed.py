"""Tracking cost against bare decoding of the same video, on one core.

Writes a synthetic 1280x720 30 fps recording (two robots, motor-steps protocol) unless one is
given, then times (1) decoding every frame alone and (2) the whole `track` (decoding, detection,
camera pose, smoothing, CSV), alternating the two `--repeat` times and keeping the best of each.
The last line is one JSON object: track_s, decode_s, ratio, realtime_factor, frames.

    .venv/bin/python benchmarks/track_speed.py [--recording DIR] [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import cv2  # noqa: E402

cv2.setNumThreads(1)

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def decode_only(video: Path) -> tuple[float, int]:
    t0 = time.perf_counter()
    cap = cv2.VideoCapture(str(video))
    n = 0
    while True:
        ok, _ = cap.read()
        if not ok:
            break
        n += 1
    cap.release()
    return time.perf_counter() - t0, n


def track_once(rec_dir: Path, out: Path) -> float:
    from calibration.recording import read_recording
    from calibration.track import track_recording, write_tracks

    t0 = time.perf_counter()
    rec = read_recording(rec_dir)
    write_tracks(track_recording(rec), out)
    return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--recording", type=Path)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    with tempfile.TemporaryDirectory() as tmp:
        rec_dir = args.recording
        if rec_dir is None:
            from bench.realities import read_reality
            from calibration.synth import protocol_scene, write_synthetic

            rec_dir = Path(tmp) / "rec"
            t0 = time.perf_counter()
            write_synthetic(protocol_scene(read_reality("thesis-like"), "motor-steps", robots=("pred", "prey")), rec_dir)
            print(f"wrote synthetic recording in {time.perf_counter() - t0:.1f} s")
        from calibration.recording import read_recording

        rec = read_recording(rec_dir)
        duration = float(rec.frame_t[-1] - rec.frame_t[0])
        track_once(rec_dir, Path(tmp) / "warm.csv")  # imports, JIT-free warm-up of caches
        dec, trk = [], []
        frames = 0
        for _ in range(args.repeat):
            d, frames = decode_only(rec.video)
            dec.append(d)
            trk.append(track_once(rec_dir, Path(tmp) / "tracks.csv"))
            print(f"decode {d:.2f} s  track {trk[-1]:.2f} s")
        decode_s, track_s = min(dec), min(trk)
        print(f"{frames} frames {rec.video.stat().st_size / 1e6:.1f} MB; decode {1000 * decode_s / frames:.2f} ms/frame, "
              f"track {1000 * track_s / frames:.2f} ms/frame")
        print(json.dumps({"track_s": round(track_s, 3), "decode_s": round(decode_s, 3),
                          "ratio": round(track_s / decode_s, 3), "realtime_factor": round(duration / track_s, 2),
                          "frames": frames}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
