"""The engine twin's true step response, from its own physics poses (no camera, no calibration).

    .venv/bin/python benchmarks/twin_response.py [--trials 20]

For each shipped reality profile: a bare-chassis robot on the twin's world (`bench.twin.world`,
stepped by hand every 10 ms as the twin's world thread does), stopped, then sent fastforward
on both wheels at a random moment within a world step; its x over the next 1.2 s is fitted
with a dead time D then a first-order lag T to the profile's mean fastforward speed. The
truth is the physics state itself, so this is what calibration's actuation fits should find
on the engine twin: the profile's dead time, and its lag plus the drive servo's own.
Last line: one JSON object with the rows.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from scipy.optimize import least_squares

from bench.lab import LabRobot, robot_spec
from bench.realities import read_reality
from bench.twin.world import TwinRobot, TwinWorld

STEP_S = 0.010  # the twin's world thread (bench.twin.run.WORLD_HZ)


def response(profile: str, trials: int, rng: np.random.Generator) -> dict[str, float | str]:
    real = read_reality(profile)
    ff = real.motor_speed_cm_s
    speed = (ff["left"]["fastforward"].estimate + ff["right"]["fastforward"].estimate) / 2
    rows = []
    for _ in range(trials):
        word = {"w": ("stop", "stop")}
        spec = robot_spec("pred", LabRobot(marker_id=10), None)
        world = TwinWorld(real, [TwinRobot(spec, np.array([60.0, 140.0, 0.0]), motors=lambda w=word: w["w"])],
                          (400.0, 280.0))
        t, t_cmd = 100.0 + rng.uniform(0, STEP_S), 101.0 + rng.uniform(0, STEP_S)
        ts, xs = [], []
        while t < t_cmd + 1.2:
            if t >= t_cmd:
                word["w"] = ("fastforward", "fastforward")
            world.step(t)
            ts.append(t - t_cmd)
            xs.append(float(world.physics.pose("pred", t)[0]))
            t += STEP_S
        ta, xa = np.array(ts), np.array(xs)
        use = ta > -0.3

        def model(p: np.ndarray, ta: np.ndarray = ta) -> np.ndarray:
            s = np.clip(ta - p[0], 0, None)
            lag = max(p[1], 1e-4)
            return np.asarray(p[2] + speed * (s - lag * (1 - np.exp(-s / lag))))

        def resid(p: np.ndarray, xa: np.ndarray = xa, use: np.ndarray = use) -> np.ndarray:
            return np.asarray((model(p) - xa)[use])

        fit = least_squares(resid, [real.actuation_latency_s.estimate, 0.03, xa[0]],
                            bounds=([0, 0, -1e9], [1, 1, 1e9]))
        rows.append(fit.x[:2])
    a = np.array(rows)
    return {"profile": profile, "profile_dead_time_s": real.actuation_latency_s.estimate,
            "profile_lag_s": real.lag_s, "dead_time_s": round(float(a[:, 0].mean()), 4),
            "dead_time_sd_s": round(float(a[:, 0].std()), 4), "lag_s": round(float(a[:, 1].mean()), 4)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--trials", type=int, default=20)
    args = ap.parse_args()
    rng = np.random.default_rng(1)
    rows = []
    for profile in ("thesis-like", "benign"):
        r = response(profile, args.trials, rng)
        rows.append(r)
        print(f"{profile}: dead time {r['dead_time_s']:.4f} s (sd {r['dead_time_sd_s']:.4f}; profile "
              f"{r['profile_dead_time_s']:.3f}), lag {r['lag_s']:.4f} s (profile {r['profile_lag_s']:.3f})", flush=True)
    print(json.dumps({"rows": rows}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
