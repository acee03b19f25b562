"""Evolution speed: generations of population 20 from the standard genomes, with 1 and 2 workers.

    .venv/bin/python benchmarks/evolve_speed.py [--generations 8]

Generation 0 of each species is 20 mutated copies of the standard 20-brick genome
(tests/data); the GA is the thesis's experiment 2 (one contest per pair, 600 x 0.1 s,
thesis preset envelope). Times every generation after the first (which includes starting
the workers); per worker count, the median generation of a run, best of --repeat runs
(alternating 1 and 2 workers); reports seconds per generation for 1 and 2 workers, the
speed-up, and projects experiment 2 (1000 generations x 20).

It also splits a 2-worker generation into its parts, medians over its generations: the
serial work of the main process (breeding, XML, the store's commit), the workers' compute
(each worker's chunk), the load imbalance between the two chunks (contests end at a catch,
so two halves of a generation rarely cost the same) and the messaging between processes.
From the 1-worker figures and those parts it prints the speed-up a perfect split of the same
contests would reach (no imbalance, no messaging), and how much slower each contest ran with
both workers busy than in one process alone (a shared machine's second core is often not a
full core), to tell the bounds of the software apart from those of the machine.
Last line: one JSON object with s_per_generation_1w, s_per_generation_2w, projected_exp2_min.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import tempfile
from pathlib import Path

import numpy as np

from sim.envelope import thesis_preset
from sim.evolve.config import read_evolve_config
from sim.evolve.run import evolve
from sim.genome.operators import mutate
from sim.genome.xmlio import read_genome

DATA = Path(__file__).resolve().parent.parent / "tests" / "data"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--generations", type=int, default=8)
    ap.add_argument("--repeat", type=int, default=2, help="runs per worker count, alternating (the machine is shared)")
    args = ap.parse_args()
    cfg = dataclasses.replace(read_evolve_config("thesis-exp2"), population=20, generations=args.generations, seed=3)
    rng = np.random.default_rng(0)
    initial = {s: [mutate(read_genome(DATA / f"standard-{s}-20.xml"), rng, cfg.mutation) for _ in range(20)]
               for s in ("predator", "prey")}
    env = thesis_preset()
    figures: dict[int, float] = {}
    parts: dict[int, dict[str, float]] = {}
    for rep in range(args.repeat):
        for workers in (1, 2):
            log: list[dict] = []
            with tempfile.TemporaryDirectory() as tmp:
                evolve(cfg, Path(tmp) / "run", (env, env), workers=workers, initial=initial, progress=log.append)
            log = log[1:]  # the first generation includes starting the workers
            s = float(np.median([p["seconds"] for p in log]))
            if s < figures.get(workers, np.inf):
                figures[workers] = s
                parts[workers] = _parts(log)
            print(f"run {rep + 1}, {workers} worker(s): {s:.3f} s per generation ({20 / s:.1f} contests/s), "
                  f"catches per generation {np.mean([p['catches'] for p in log]):.1f}/20")
    speedup = figures[1] / figures[2]
    projected = 1000 * figures[2] / 60
    one, two = parts[1], parts[2]
    print("2-worker generation, medians (s): "
          f"serial {two['serial']:.3f}, chunk mean {two['chunk_mean']:.3f}, imbalance (max - mean) "
          f"{two['imbalance']:.3f}, messaging {two['messaging']:.3f}")
    perfect = figures[1] / (one["serial"] + one["chunk_mean"] / 2)
    print(f"1-worker generation: serial {one['serial']:.3f} s, contests {one['chunk_mean']:.3f} s; a perfect 2-way "
          f"split of the contests would give {perfect:.2f}x (the serial part alone bounds it)")
    slowdown = 2 * two["chunk_mean"] / one["chunk_mean"]
    print(f"contest compute with both workers busy vs one process alone: {slowdown:.2f}x the time per contest "
          f"(1.00 = the second core is a full core; above 1 the machine, not the split, takes the rest)")
    print(f"machine: {platform.machine()}, {os.cpu_count()} cpus; speed-up 2 workers / 1: {speedup:.2f}x")
    print(f"projected thesis experiment 2 (1000 generations x 20) with 2 workers: {projected:.1f} min "
          f"(the thesis: just under 4 days)")
    print(json.dumps({"s_per_generation_1w": round(figures[1], 4), "s_per_generation_2w": round(figures[2], 4),
                      "speedup": round(speedup, 3), "projected_exp2_min": round(projected, 2),
                      "perfect_split_speedup": round(perfect, 3), "two_busy_cores_slowdown": round(slowdown, 3),
                      "parts_2w_s": {k: round(v, 4) for k, v in two.items()}}))


def _parts(log: list[dict]) -> dict[str, float]:
    """Medians over generations: serial main-process time, mean chunk, imbalance, messaging."""
    serial = [p["seconds"] - p["evaluate_s"] for p in log]
    mean = [float(np.mean(p["chunk_s"])) for p in log]
    imb = [max(p["chunk_s"]) - float(np.mean(p["chunk_s"])) for p in log]
    msg = [p["evaluate_s"] - max(p["chunk_s"]) for p in log]
    return {"serial": float(np.median(serial)), "chunk_mean": float(np.median(mean)),
            "imbalance": float(np.median(imb)), "messaging": float(np.median(msg))}


if __name__ == "__main__":
    main()
