"""Calibration's goals on each world and profile: the demo's calibration step on the twin, fitted,
and every goal figure set against the world's truth.

    .venv/bin/python benchmarks/calibration_goals.py [--world engine|independent ...]
        [--reality NAME|FILE ...] [--plan quick|full] [--seed 3] [--out DIR]

For each world and profile: the demo's calibration scripts (`bench.demo._calibration`, with the
quick or the full script lengths, the standard bodies of tests/data) recorded on the twin in
real time, then `calibrate` on them. Truth is the profile's numbers, which the fits never read:
wheel speeds (times, on the independent world, its battery factor at the segments' mean uptime,
`fit.motor_speed_drift.ref_uptime_min`, and its mean slip factor), the actuation dead time (the
best transient shape's, `fit.actuation_dead_time_s`), the IR's true sample ages (uniform over
delay .. delay + refresh) against the fitted latency and its interval, the IR range (walls met
square on), the brush latency and p_miss. Prints one table per world and profile, each figure
with its goal and whether it is met; the last line is one JSON object with every figure.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench.demo import FULL, QUICK, _calibration  # noqa: E402
from bench.realities import read_reality  # noqa: E402
from bench.twin.independent import physics_of  # noqa: E402
from calibration.calibrate import calibrate  # noqa: E402

MOVING = ("fastforward", "slowforward", "slowreverse", "fastreverse")
GOALS = {"wheel_speed_max": 0.02, "dead_time_s": 0.033, "ir_latency_s": 0.033, "ir_age_coverage": 0.90,
         "ir_range": 0.05, "brush_latency_s": 0.033, "p_miss": 0.05}


def figures(cal: Any, reality: Any, world: str, source: str) -> dict[str, Any]:
    """Every goal figure of one calibration against the reality's truth."""
    env, fit = cal.envelope, cal.envelope.fit or {}
    factor = 1.0
    if world == "independent":
        ph = physics_of(reality, source)
        uptime = float((fit.get("motor_speed_drift") or {}).get("ref_uptime_min", 0.0))
        factor = (1 - ph.droop_per_min * uptime) * (1 - ph.slip / 2)
    errs = {f"{w} {c}": env.motor_speed_cm_s[w][c].estimate / (reality.motor_speed_cm_s[w][c].estimate * factor) - 1
            for w in ("left", "right") for c in MOVING}
    dead = (fit.get("actuation_dead_time_s") or {}).get("estimate", env.actuation_latency_s.estimate)
    delay, refresh = reality.ir_timing()
    iv = env.ir_latency_s
    if refresh > 0:
        coverage = max(0.0, min(iv.high, delay + refresh) - max(iv.low, delay)) / refresh
    else:
        coverage = float(iv.low <= delay <= iv.high)
    truth_range = reality.ir_max_range_cm.estimate
    return {
        "wheel_speed_max": max(abs(e) for e in errs.values()),
        "wheel_speed_median": sorted(abs(e) for e in errs.values())[len(errs) // 2],
        "wheel_speed_errors": {k: round(v, 4) for k, v in errs.items()},
        "battery_and_slip_factor": round(factor, 4),
        "dead_time_s": abs(dead - reality.actuation_latency_s.estimate),
        "dead_time_fitted_s": dead,
        "ir_latency_s": abs(iv.estimate - (delay + refresh / 2)),
        "ir_latency_fitted_s": [iv.low, iv.estimate, iv.high],
        "ir_age_coverage": coverage,
        "ir_range": abs(env.ir_max_range_cm.estimate / truth_range - 1),
        "ir_range_fitted_cm": env.ir_max_range_cm.estimate,
        "brush_latency_s": abs(env.brush_latency_s.estimate - reality.brush_latency_s.estimate),
        "p_miss": abs(env.brush_p_miss.estimate - reality.brush_p_miss.estimate),
        "robot_factor": None if env.ir_robot_factor is None else env.ir_robot_factor.estimate,
    }


def met(name: str, value: float) -> bool:
    return value >= GOALS[name] if name == "ir_age_coverage" else value <= GOALS[name]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--world", nargs="+", choices=("engine", "independent"), default=["engine", "independent"])
    ap.add_argument("--reality", nargs="+", default=["thesis-like", "benign"], metavar="NAME|FILE")
    ap.add_argument("--plan", choices=("quick", "full"), default="full")
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--out", help="keep the recordings here (default: a temporary directory, removed)")
    args = ap.parse_args()
    base = QUICK if args.plan == "quick" else FULL
    root = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="calgoals-"))
    data = ROOT / "tests" / "data"
    rows = []
    try:
        for world in args.world:
            for source in args.reality:
                out = root / f"{world}-{Path(source).stem}"
                out.mkdir(parents=True, exist_ok=True)
                bodies = {"predator": out / "predator.xml", "prey": out / "prey.xml"}
                shutil.copy(data / "standard-predator-20.xml", bodies["predator"])
                shutil.copy(data / "standard-prey-20.xml", bodies["prey"])
                plan = dataclasses.replace(base, reality_model=world, board_runtime="emulator")
                t0 = time.monotonic()
                recs = _calibration(out, source, bodies, plan, seed=args.seed)
                cal = calibrate([str(r) for r in recs])
                fig = figures(cal, read_reality(source), world, source)
                fig.update(world=world, reality=source, plan=args.plan, seconds=round(time.monotonic() - t0, 1))
                rows.append(fig)
                print(f"\n{world} world, {source} ({args.plan} scripts, {fig['seconds']} s):")
                for name in GOALS:
                    v = fig[name]
                    shown = f"{100 * v:.1f} %" if name in ("wheel_speed_max", "ir_age_coverage", "ir_range") else \
                        (f"{1000 * v:.0f} ms" if name.endswith("_s") else f"{v:.3f}")
                    print(f"  {name:16s} {shown:>9s}  goal {GOALS[name]:g}  {'met' if met(name, v) else 'NOT MET'}")
                print(f"  wheel speeds: median {100 * fig['wheel_speed_median']:.1f} %; dead time "
                      f"{fig['dead_time_fitted_s']:.3f} s; IR latency {fig['ir_latency_fitted_s']}; range "
                      f"{fig['ir_range_fitted_cm']:.1f} cm; robot factor {fig['robot_factor']}")
    finally:
        if not args.out:
            shutil.rmtree(root, ignore_errors=True)
    print(json.dumps({"goals": GOALS, "rows": rows}))


if __name__ == "__main__":
    main()
