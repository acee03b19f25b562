"""Evolution speed: generations of population 20 from the standard genomes, with 1 and 2 workers.

    .venv/bin/python benchmarks/evolve_speed.py [--generations 8]

Generation 0 of each species is 20 mutated copies of the standard 20-brick genome
(tests/data); the GA is the thesis's experiment 2 (one contest per pair, 600 x 0.1 s,
thesis preset envelope). Times every generation after the first (which includes starting
the workers); per worker count, the median generation of a run, best of --repeat runs
(alternating 1 and 2 workers); reports seconds per generation for 1 and 2 workers, the
speed-up, and projects experiment 2 (1000 generations x 20). Last line: one JSON object
with s_per_generation_1w, s_per_generation_2w, projected_exp2_min.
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
    for rep in range(args.repeat):
        for workers in (1, 2):
            times: list[float] = []
            catches: list[int] = []
            with tempfile.TemporaryDirectory() as tmp:
                evolve(cfg, Path(tmp) / "run", (env, env), workers=workers, initial=initial,
                       progress=lambda p, t=times, c=catches: (t.append(p["seconds"]), c.append(p["catches"])))
            s = float(np.median(times[1:]))  # the median generation; the first includes starting the workers
            figures[workers] = min(figures.get(workers, np.inf), s)
            print(f"run {rep + 1}, {workers} worker(s): {s:.3f} s per generation ({20 / s:.1f} contests/s), "
                  f"catches per generation {np.mean(catches):.1f}/20")
    speedup = figures[1] / figures[2]
    projected = 1000 * figures[2] / 60
    print(f"machine: {platform.machine()}, {os.cpu_count()} cpus; speed-up 2 workers / 1: {speedup:.2f}x")
    print(f"projected thesis experiment 2 (1000 generations x 20) with 2 workers: {projected:.1f} min "
          f"(the thesis: just under 4 days)")
    print(json.dumps({"s_per_generation_1w": round(figures[1], 4), "s_per_generation_2w": round(figures[2], 4),
                      "speedup": round(speedup, 3), "projected_exp2_min": round(projected, 2)}))


if __name__ == "__main__":
    main()
