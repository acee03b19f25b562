"""Does choosing champions by master tournament pick better controllers than the one-contest best?

    python benchmarks/champion_selection.py RUN_DIR:OTHER_RUN_DIR [...] [--workers N]

For each pair, the run's champions are chosen as `gapbench demo` chooses them
(sim.evolve.champions.select_champions), and the generation's stored best (the best of its one
contest, what the demo took before) is kept beside them. Both are then played out of sample, in
the run's own envelope, on contest seeds the selection never used:
- against the run's own last generation (fresh starts and noise), and
- against OTHER_RUN_DIR's last generation, opponents neither was chosen against (as the other
  set's champion is in the demo's cross-play).
Prints each figure as mean +- standard error and the master champion's ratio to the one-contest
best, per species and pair, then the mean ratio over all pairs.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from sim.evolve.champions import run_candidates, select_champions, tournament
from sim.evolve.run import stored_config
from sim.evolve.store import RunStore

OUT_OF_SAMPLE_SEED = 99_991  # added to the run seed: seeds the selection never drew
REPEATS = 3


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("pairs", nargs="+", metavar="RUN_DIR:OTHER_RUN_DIR")
    ap.add_argument("--workers", type=int, default=1)
    args = ap.parse_args(argv)
    ratios: dict[str, list[float]] = {"own": [], "other": []}
    print(f"{'run':<40} {'opponents':<10} {'species':<9} {'master':>12} {'one-contest':>12} {'ratio':>6}")
    for pair in args.pairs:
        run, _, other = pair.partition(":")
        if not other:
            print(f"error: {pair}: give RUN_DIR:OTHER_RUN_DIR", file=sys.stderr)
            return 2
        t0 = time.monotonic()
        sel = select_champions(run, workers=args.workers)
        took = time.monotonic() - t0
        store = RunStore(run)
        try:
            cfg, envs = stored_config(store)
        finally:
            store.close()
        chosen = {s: [sel.champions[s].candidate, sel.one_contest[s].candidate] for s in ("predator", "prey")}
        for label, opp_run in (("own", run), ("other", other)):
            _, opponents, _ = run_candidates(opp_run, 0)
            res = tournament(chosen, opponents, cfg.contest, envs, repeats=REPEATS,
                             run_seed=cfg.seed + OUT_OF_SAMPLE_SEED, workers=args.workers)
            for s, (a, b) in res.items():
                same = a.candidate.hash == b.candidate.hash
                ratio = a.mean / b.mean if b.mean > 0 else float("nan")
                ratios[label].append(ratio)
                name = f"{Path(run).parent.parent.name}/{Path(run).name}"
                print(f"{name:<40} {label:<10} {s:<9} {a.mean:6.2f}+-{a.se:4.2f} {b.mean:6.2f}+-{b.se:4.2f} "
                      f"{ratio:6.2f}{'  (the same genome)' if same else ''}")
        print(f"  (selection {took:.0f} s, opponents {sel.opponents}, {sel.repeats} contests a pair)")
    for label, r in ratios.items():
        good = [x for x in r if np.isfinite(x)]
        if good:
            print(f"mean ratio master / one-contest against {label} opponents: {np.mean(good):.2f} "
                  f"(min {min(good):.2f}, max {max(good):.2f}, {len(good)} figures)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
