"""Can the calibration scripts tell a castor's turn from a difference between the wheels?

    .venv/bin/python benchmarks/castor_identifiability.py DEMO_OUT[=TRUTH] [DEMO_OUT[=TRUTH] ...]

Each DEMO_OUT is a `gapbench demo --out` directory (its `recordings/calibration-*`); TRUTH is the
world's castor turn in deg/s per cm/s (0 for the engine twin, whose drive has none; 0.15 for the
independent world's default). The script fits the three calibration recordings as `calibrate`
does, takes every steady segment's body motion (speed v, turn rate w), and solves all of them at
once for one speed per robot, wheel and command plus a turn `castor * |v|` to the same side
whichever way the robot drives: v = (left + right) / 2, w b / 2 = (right - left) / 2 +
castor |v| b / 2. Straight runs alone cannot separate the turn from the wheels' difference;
spins (v near zero) can, so the answer rests on how spins and straight runs agree.

Prints, per directory: the estimate with its least-squares standard error, the truth, and the
wheel-speed residual with and without the term. Last line: one JSON object with the rows.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from calibration.calibrate import calibrate
from calibration.fit_motion import MotorSample

SCRIPTS = ("motor-steps", "ir-approach", "bump")


def design(samples: list[MotorSample], base: float, with_castor: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Two rows per segment (cm/s at the wheels) and a start: each speed its segments' median."""
    robot = [s.run.rsplit(":", 1)[-1] for s in samples]
    keys = sorted({(r, "L", s.left_cmd) for r, s in zip(robot, samples, strict=True)}
                  | {(r, "R", s.right_cmd) for r, s in zip(robot, samples, strict=True)})
    col = {k: i for i, k in enumerate(keys)}
    a = np.zeros((2 * len(samples), len(keys) + int(with_castor)))
    y = np.zeros(2 * len(samples))
    own: list[list[float]] = [[] for _ in keys]
    for i, (r, s) in enumerate(zip(robot, samples, strict=True)):
        li, ri = col[(r, "L", s.left_cmd)], col[(r, "R", s.right_cmd)]
        v, half_diff = (s.left + s.right) / 2, (s.right - s.left) / 2  # w b / 2
        a[2 * i, li] = a[2 * i, ri] = 0.5
        a[2 * i + 1, li], a[2 * i + 1, ri] = -0.5, 0.5
        if with_castor:
            a[2 * i + 1, -1] = math.radians(1.0) * abs(v) * base / 2
        y[2 * i], y[2 * i + 1] = v, half_diff
        own[li].append(s.left)
        own[ri].append(s.right)
    return a, y, np.array([float(np.median(o)) for o in own] + [0.0] * int(with_castor))


def residuals(a: np.ndarray, y: np.ndarray, x: np.ndarray) -> np.ndarray:
    return np.asarray(np.abs(a @ x - y).reshape(-1, 2).max(axis=1))


def solve(a: np.ndarray, y: np.ndarray, keep: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    rows = np.repeat(keep, 2)
    x, *_ = np.linalg.lstsq(a[rows], y[rows], rcond=None)
    rss = float(np.sum((a[rows] @ x - y[rows]) ** 2))
    cov = rss / max(int(rows.sum()) - a.shape[1], 1) * np.linalg.pinv(a[rows].T @ a[rows])
    return x, cov, rss


def analyse(out: Path) -> dict[str, float | int]:
    cal = calibrate([str(out / "recordings" / f"calibration-{s}") for s in SCRIPTS])
    samples = cal.motor.samples
    base = cal.runs[0].wheel_base
    a, y, x0 = design(samples, base, True)
    res = residuals(a, y, x0)
    keep = res <= max(4 * 1.4826 * float(np.median(res)), 0.5)  # pushing a wall, a bad stretch
    x, cov, rss = solve(a, y, keep)
    _, _, rss0 = solve(a[:, :-1], y, keep)
    return {"castor": float(x[-1]), "se": math.sqrt(max(float(cov[-1, -1]), 0.0)), "segments": int(keep.sum()),
            "rejected": int((~keep).sum()), "rss": rss, "rss_without": rss0}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("outs", nargs="+", help="DEMO_OUT[=TRUTH deg/s per cm/s]")
    args = ap.parse_args()
    rows = []
    for spec in args.outs:
        path, _, truth = spec.partition("=")
        if not (Path(path) / "recordings" / "calibration-motor-steps").is_dir():
            print(f"castor_identifiability: {path}: no recordings/calibration-motor-steps", file=sys.stderr)
            return 2
        r = analyse(Path(path))
        r_out = {"out": path, "truth": float(truth) if truth else None, **r}
        rows.append(r_out)
        t = f"{float(truth):.3f}" if truth else "?"
        print(f"{path}: castor {r['castor']:+.3f} +- {r['se']:.3f} deg/s per cm/s (truth {t}); "
              f"{r['segments']} segments ({r['rejected']} left out); residual sum of squares "
              f"{r['rss']:.3f} with the term, {r['rss_without']:.3f} without", flush=True)
    print(json.dumps({"rows": rows}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
