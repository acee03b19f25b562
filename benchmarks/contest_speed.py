"""Contest speed: lockstep contests of the standard 20-brick pair against bare MuJoCo stepping.

    .venv/bin/python benchmarks/contest_speed.py [--contests 20] [--envelope FILE] [--rays 5]

Runs the contests of one generation (default 20, seeds 0..19) in lockstep, then steps the
same compiled models bare for the same physics steps with the same drive set-points
(mujoco.rollout: no controller, sensing, noise or fitness, no Python per step). Prints ms per
60 s contest for both (normalised by the physics steps actually simulated, since catches end
contests early) and as its last line one JSON object with ms_per_contest,
bare_ms_per_contest and ratio (= bare / contest; 1.0 would mean no overhead).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import mujoco
import numpy as np
from mujoco import rollout

from sim.config import ContestConfig
from sim.envelope import read_envelope, thesis_preset
from sim.genome.xmlio import read_genome
from sim.world.engine import ContestBatch

DATA = Path(__file__).resolve().parent.parent / "tests" / "data"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--contests", type=int, default=20)
    ap.add_argument("--envelope", help="envelope file (default: the thesis preset)")
    ap.add_argument("--rays", type=int, default=5, choices=(1, 5, 9), help="rays per IR beam")
    ap.add_argument("--repeat", type=int, default=5, help="best of N timings (the machine is shared)")
    args = ap.parse_args()
    pred = read_genome(DATA / "standard-predator-20.xml")
    prey = read_genome(DATA / "standard-prey-20.xml")
    env = read_envelope(args.envelope) if args.envelope else thesis_preset()
    cfg = ContestConfig(ir_cone_rays=args.rays)
    k = args.contests
    nominal = cfg.steps * cfg.substeps
    ContestBatch([(pred, prey)] * 2, cfg, (env, env), [0, 1]).run()  # warm-up
    best_run = best_build = best_bare = float("inf")
    split = (0.0, 0.0)
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        batch = ContestBatch([(pred, prey)] * k, cfg, (env, env), list(range(k)))
        t1 = time.perf_counter()
        results = batch.run()
        t2 = time.perf_counter()
        steps = batch.end_step
        best_build = min(best_build, t1 - t0)
        if t2 - t1 < best_run:
            best_run, split = t2 - t1, (batch.rob.time_physics_s, batch.rob.time_rays_s)
        # bare: the same models and drive set-points, stepped in C
        t3 = time.perf_counter()
        drive = batch.drive_log()  # recomputed from the command logs: not part of the bare figure
        t_log = time.perf_counter() - t3
        for i, m in enumerate(batch.models):
            d = mujoco.MjData(m)
            d.qpos[:] = [v for p in batch.setups[i].start for v in (p.x_cm / 100, p.y_cm / 100, np.radians(p.yaw_deg))]
            state = np.empty(mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS))
            mujoco.mj_getState(m, d, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
            n = int(steps[i])
            if n:
                rollout.rollout(m, d, state[None], np.ascontiguousarray(drive[i:i + 1, :n]))
        best_bare = min(best_bare, time.perf_counter() - t3 - t_log)
    total_steps = float(np.sum(batch.end_step))
    ms_contest = best_run / total_steps * nominal * 1000
    ms_bare = best_bare / total_steps * nominal * 1000
    caught = sum(r.caught for r in results)
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cpus; mujoco {mujoco.__version__}")
    print(f"{k} contests in lockstep, {cfg.steps} x {cfg.step_s} s, physics {cfg.physics_dt_s} s, "
          f"IR rays per beam {cfg.ir_cone_rays}; {caught} caught, {total_steps / k:.0f} physics steps per contest")
    print(f"model build: {best_build / k * 1000:.1f} ms per contest")
    print(f"contest: {ms_contest:.1f} ms per 60 s contest (one thread)")
    per = nominal * 1000 / total_steps
    print(f"  of which MuJoCo stepping {split[0] * per:.1f} ms, MuJoCo ray casts (IR beams, brushes) "
          f"{split[1] * per:.1f} ms, Python (controllers, noise, delay lines, bookkeeping) "
          f"{(best_run - split[0] - split[1]) * per:.1f} ms")
    print(f"bare   : {ms_bare:.1f} ms per 60 s contest (mujoco.rollout, same models and set-points)")
    print(f"ratio bare/contest: {ms_bare / ms_contest:.2f}")
    print(json.dumps({"ms_per_contest": round(ms_contest, 2), "bare_ms_per_contest": round(ms_bare, 2),
                      "ratio": round(ms_bare / ms_contest, 3), "contests": k, "rays_per_beam": cfg.ir_cone_rays,
                      "build_ms_per_contest": round(best_build / k * 1000, 2),
                      "stepping_ms": round(split[0] * per, 2), "rays_ms": round(split[1] * per, 2),
                      "python_ms": round((best_run - split[0] - split[1]) * per, 2)}))


if __name__ == "__main__":
    main()
