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


def read_luma(video: Path) -> float:
    """The tracker's own frame source (grey frames, luma plane when the codec allows)."""
    from calibration.track import GrayFrames

    t0 = time.perf_counter()
    frames = GrayFrames(video, luma=True)
    while frames.read() is not None:
        pass
    frames.close()
    return time.perf_counter() - t0


def grab_only(video: Path) -> float:
    """Bitstream decoding without handing any frame over (a lower bound for any reader)."""
    t0 = time.perf_counter()
    cap = cv2.VideoCapture(str(video))
    while cap.grab():
        pass
    cap.release()
    return time.perf_counter() - t0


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
            write_synthetic(
                protocol_scene(read_reality("thesis-like"), "motor-steps", robots=("pred", "prey")), rec_dir
            )
            print(f"wrote synthetic recording in {time.perf_counter() - t0:.1f} s")
        from calibration.recording import read_recording

        rec = read_recording(rec_dir)
        duration = float(rec.frame_t[-1] - rec.frame_t[0])
        track_once(rec_dir, Path(tmp) / "warm.csv")  # imports, JIT-free warm-up of caches
        dec, trk, luma, grab = [], [], [], []
        frames = 0
        for _ in range(args.repeat):
            d, frames = decode_only(rec.video)
            dec.append(d)
            trk.append(track_once(rec_dir, Path(tmp) / "tracks.csv"))
            luma.append(read_luma(rec.video))
            grab.append(grab_only(rec.video))
            print(f"decode (BGR) {d:.2f} s  track {trk[-1]:.2f} s  grey read {luma[-1]:.2f} s  grab {grab[-1]:.2f} s")
        decode_s, track_s, luma_s, grab_s = min(dec), min(trk), min(luma), min(grab)
        ms = lambda v: 1000 * v / frames  # noqa: E731
        print(
            f"{frames} frames, {rec.video.stat().st_size / 1e6:.1f} MB, {duration:.1f} s of video, one core: "
            f"decode {ms(decode_s):.2f} ms/frame (BGR, VideoCapture.read), grey read {ms(luma_s):.2f}, "
            f"bitstream only {ms(grab_s):.2f}; track {ms(track_s):.2f} ms/frame = grey read + "
            f"{ms(track_s - luma_s):.2f} ms/frame of detection, filtering and output"
        )
        print(
            json.dumps(
                {
                    "track_s": round(track_s, 3),
                    "decode_s": round(decode_s, 3),
                    "ratio": round(track_s / decode_s, 3),
                    "realtime_factor": round(duration / track_s, 2),
                    "frames": frames,
                    "grey_read_s": round(luma_s, 3),
                    "grab_s": round(grab_s, 3),
                    "ratio_vs_grey_read": round(track_s / luma_s, 3),
                }
            )
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
