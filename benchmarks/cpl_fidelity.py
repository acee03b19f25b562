"""CPL fidelity benchmark: compiled+interpreted programs vs the controller's semantics.

For random genomes and random raw inputs, counts how often the interpreted compiled program
and the controller in `cpl` semantics give the same motor commands (must be 100 %), how
often `float` semantics agrees with `cpl`, and how many interpreter loop iterations per
second one core runs. Last line: one JSON object.

    .venv/bin/python benchmarks/cpl_fidelity.py [--cases 1000000] [--workers 2] [--ir linear]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from firmware_cpl.compiler import CompileOptions, compile_genome  # noqa: E402
from firmware_cpl.devices import StaticDevices  # noqa: E402
from firmware_cpl.interpreter import Machine  # noqa: E402
from sim.controller import COMMAND_WORDS, commands_for  # noqa: E402
from sim.genome import random_genome  # noqa: E402

INPUTS_PER_GENOME = 500


def chunk(args: tuple[int, int, str]) -> tuple[int, int, int, float]:
    """(cases, interpreter agreements, float agreements, interpreter seconds) of one chunk."""
    seed, n_genomes, ir = args
    rng = np.random.default_rng(seed)
    cases = agree = float_agree = 0
    interp_s = 0.0
    for _ in range(n_genomes):
        g = random_genome(rng, "predator", n_hidden=int(rng.integers(1, 10)), hall=bool(rng.integers(2)))
        raw = rng.integers(0, 256, (INPUTS_PER_GENOME, 9))
        raw[:, 4:] = rng.integers(0, 2, (INPUTS_PER_GENOME, 5))
        ref = commands_for(g.controller, raw, ir=ir)
        flo = commands_for(g.controller, raw, ir=ir, semantics="float")
        float_agree += int((ref == flo).all(axis=1).sum())
        d = StaticDevices()
        m = Machine(compile_genome(g, CompileOptions(ir=ir)), d)
        words = [(COMMAND_WORDS[a], COMMAND_WORDS[b]) for a, b in ref.tolist()]
        rows = raw.tolist()
        t0 = time.perf_counter()
        for r, want in zip(rows, words):
            d.set(r[:4], r[4:8], r[8])
            m.run_until_pause()
            if d.motors == want:
                agree += 1
        interp_s += time.perf_counter() - t0
        cases += len(rows)
    return cases, agree, float_agree, interp_s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", type=int, default=1_000_000)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--ir", choices=("linear", "three-level"), default="linear")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    n_genomes = max(1, a.cases // INPUTS_PER_GENOME)
    per = 20
    jobs = [(a.seed * 100_003 + i, min(per, n_genomes - i * per), a.ir)
            for i in range((n_genomes + per - 1) // per)]
    t0 = time.perf_counter()
    with mp.get_context("spawn").Pool(a.workers) as pool:
        results = pool.map(chunk, jobs)
    wall = time.perf_counter() - t0
    cases = sum(r[0] for r in results)
    agree = sum(r[1] for r in results)
    float_agree = sum(r[2] for r in results)
    interp_s = sum(r[3] for r in results)
    out = {
        "cases": cases,
        "genomes": n_genomes,
        "ir": a.ir,
        "interpreter_vs_cpl_agreement_pct": 100.0 * agree / cases,
        "float_vs_cpl_agreement_pct": 100.0 * float_agree / cases,
        "interpreter_steps_per_s_per_core": cases / interp_s,
        "wall_s": wall,
        "workers": a.workers,
    }
    print(f"cases: {cases} ({n_genomes} random genomes x {INPUTS_PER_GENOME} random raw inputs, IR {a.ir})")
    print(f"interpreted compiled program vs controller (cpl): {out['interpreter_vs_cpl_agreement_pct']:.4f} % agree")
    print(f"controller float vs cpl semantics:               {out['float_vs_cpl_agreement_pct']:.4f} % agree")
    print(f"interpreter: {out['interpreter_steps_per_s_per_core']:.0f} loop iterations/s per core; "
          f"wall {wall:.1f} s on {a.workers} worker(s)")
    print(json.dumps(out))
    if agree != cases:
        sys.exit(1)


if __name__ == "__main__":
    main()
