"""Trials on a busy host: frames kept, frame times and telemetry placed, idle and with both cores busy.

    .venv/bin/python benchmarks/trial_load.py [--seconds 60] [--no-baseline]

For each load (idle; two CPU-bound processes started here), a `gapbench trial` of the
motor-steps script on the twin (1280x720 at 30 fps, its own process) is compared with the
twin's truth (bench.twin.truth): frames recorded of those the camera served while the
programs ran, the largest gap, grab time minus publish time, and each board's telemetry placed
on the host clock minus its true time (and, for comparison, the lines' arrival times).

The baseline, measured in the same run under the same load: the recorder trials had before
(OpenCV opens the stream, decodes each frame and encodes it again as MPEG-4 in the loop that
grabs it, timestamps taken after each read), recording the same twin for the same time in its
own process; the twin draws each frame's counter into the image (`twin up --stamp-frames`) so
the baseline's lateness can be measured too. Last line: one JSON object with every figure.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench.twin.client import TwinProcess  # noqa: E402
from bench.twin.truth import recording_truth  # noqa: E402
from tests.load import busy_cores  # noqa: E402

GOALS = {"recorded_fraction": 0.97, "max_gap_s": 0.100, "grab_p95_s": 0.010, "telemetry_p95_s": 0.005}


def baseline(url: str, seconds: float, out: str) -> dict:
    """The former recorder: OpenCV reads the stream, each frame is decoded and encoded again in
    the loop that grabs it. Which frame it got is read from the counter the twin draws into the
    image; a header reader on a second connection learns when the twin published each."""
    import threading

    import cv2
    import numpy as np

    from bench.capture import MjpegHttpSource
    from bench.twin.camera import read_counter

    published: dict[int, float] = {}
    src = MjpegHttpSource(url)
    done = threading.Event()

    def headers() -> None:
        while not done.is_set():
            f = src.read()
            if f is None:
                return
            if f.source_seq is not None and f.source_t is not None:
                published[f.source_seq] = f.source_t

    threading.Thread(target=headers, daemon=True).start()
    cap = cv2.VideoCapture(url)
    ts: list[float] = []
    late: list[float] = []
    writer = None
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        ok, img = cap.read()
        t = time.monotonic()
        if not ok:
            break
        if writer is None:
            h, w = img.shape[:2]
            writer = cv2.VideoWriter(out, cv2.VideoWriter_fourcc(*"mp4v"), 30.0, (w, h))  # type: ignore[attr-defined]
        writer.write(img)
        ts.append(t)
        n = read_counter(img)
        if n in published:
            late.append(t - published[n])
    done.set()
    src.close()
    if writer is not None:
        writer.release()
    d = np.diff(ts)
    return {"frames": len(ts), "fps": len(ts) / seconds, "max_gap_s": float(d.max()) if len(d) else None,
            "grab_minus_publish_s": {"median": float(np.median(late)) if late else None,
                                     "p95": float(np.percentile(late, 95)) if late else None,
                                     "matched": len(late)}}


def one(load: int, seconds: float, with_baseline: bool, tmp: Path) -> dict:
    rec = tmp / f"rec-load{load}"
    with busy_cores(load, seconds=4 * seconds + 120), TwinProcess(
        reality="thesis-like", robots={"pred": None, "prey": None}, lab_out=tmp / f"lab{load}.toml",
        extra_args=("--stamp-frames",),
    ) as twin:
        time.sleep(2.0)  # let the twin settle
        r = subprocess.run(
            [sys.executable, "-m", "bench.cli", "trial", "--robot", f"pred={twin.ports['pred']}",
             "--robot", f"prey={twin.ports['prey']}", "--camera", twin.camera, "--lab", str(twin.lab),
             "--script", "motor-steps", "--duration", f"{seconds:g}", "--out", str(rec), "--quiet"],
            capture_output=True, text=True, cwd=ROOT, timeout=seconds + 120,
        )
        if r.returncode != 0:
            raise SystemExit(f"trial failed: {r.stderr.strip()}")
        truth = recording_truth(rec, twin.state()["board_t0"])
        base = None
        if with_baseline:
            b = subprocess.run(
                [sys.executable, __file__, "--baseline-of", twin.camera, "--seconds", f"{seconds:g}",
                 "--baseline-out", str(tmp / f"base{load}.mp4")],
                capture_output=True, text=True, cwd=ROOT, timeout=seconds + 60,
            )
            base = json.loads(b.stdout.strip().splitlines()[-1])
    timing = json.loads((rec / "recording.json").read_text())["trial"]["timing"]
    return {"load": load, "truth": truth, "timing_problems": timing["problems"], "camera": timing["camera"],
            "baseline": base}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--no-baseline", action="store_true")
    ap.add_argument("--baseline-of", help=argparse.SUPPRESS)
    ap.add_argument("--baseline-out", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.baseline_of:
        print(json.dumps(baseline(a.baseline_of, a.seconds, a.baseline_out)))
        return
    results = []
    with tempfile.TemporaryDirectory() as d:
        for load in (0, 2):
            res = one(load, a.seconds, not a.no_baseline, Path(d))
            results.append(res)
            t = res["truth"]
            tel = t["telemetry"]
            g = t["grab_minus_publish_s"]
            print(f"load {load} (CPU-bound processes): frames {t['frames_recorded']}/{t['frames_served']} served "
                  f"({t['recorded_fraction']:.1%}), max gap {t['max_gap_s'] * 1000:.0f} ms, "
                  f"grab - publish median {g['median'] * 1000:.1f} / p95 {g['p95'] * 1000:.1f} / max "
                  f"{g['max'] * 1000:.1f} ms")
            for name, v in tel.items():
                print(f"  {name}: telemetry placed by board clock p95 {v['placed_error_s']['p95'] * 1000:.2f} ms "
                      f"(max {v['placed_error_s']['max'] * 1000:.2f}); arrival late median "
                      f"{v['arrival_late_s']['median'] * 1000:.1f} / p95 {v['arrival_late_s']['p95'] * 1000:.1f} ms")
            if res["baseline"]:
                b = res["baseline"]
                bg = b["grab_minus_publish_s"]
                print(f"  baseline (OpenCV decodes and re-encodes in the grab loop): {b['fps']:.1f} fps, max gap "
                      f"{b['max_gap_s'] * 1000:.0f} ms, grab - publish median {bg['median'] * 1000:.1f} / p95 "
                      f"{bg['p95'] * 1000:.1f} ms ({bg['matched']} frames matched); grab p95 ratio baseline / this "
                      f"{bg['p95'] / max(g['p95'], 1e-9):.0f}x")
            print(f"  timing gates: {'; '.join(res['timing_problems']) or 'all pass'}")
    loaded = results[-1]["truth"]
    met = {
        "recorded_fraction": loaded["recorded_fraction"] >= GOALS["recorded_fraction"],
        "max_gap_s": loaded["max_gap_s"] <= GOALS["max_gap_s"],
        "grab_p95_s": loaded["grab_minus_publish_s"]["p95"] <= GOALS["grab_p95_s"],
        "telemetry_p95_s": all(v["placed_error_s"]["p95"] <= GOALS["telemetry_p95_s"]
                               for v in loaded["telemetry"].values()),
    }
    print("goals under load: " + ", ".join(f"{k} {'met' if v else 'NOT met'}" for k, v in met.items()))
    print(json.dumps({"seconds": a.seconds, "results": results, "goals": GOALS, "met": met}))


if __name__ == "__main__":
    main()
