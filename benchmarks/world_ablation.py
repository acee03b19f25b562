"""Which of the independent world's effects keeps a controller set from its simulated fitness: the
set's champions benched again, from the run's own starts, on the run's world with some of its
effects taken away or changed.

    .venv/bin/python benchmarks/world_ablation.py RUN_DIR --set fitted-round2 [--trials 6]
        [--variant NAME=JSON ...] [--out DIR]

RUN_DIR is a finished (or stopped) `gapbench demo --reality-model independent` run. Each variant
is a JSON object of `unmodelled.independent` numbers (docs/bench.md) laid over the run's reality
profile; the default variants take away the motors' effects (acceleration limit, slip, castor,
droop), the IR's (cross-talk, noise, switch bounce) and both. The world's defaults are today's:
for a run made on the disc bodies of before (docs/bench.md), give `"body": "disc"` to bench on
its own world. For each, the demo's own contest
trials (`bench.demo._bench`: the run's plan, seed, twin and starts; the set's envelope for the
simulated side, the round's fitted one or the perfect world's) put the set's two champions on
that world for the first TRIALS starts, and the set's figures are printed beside the run's own
first TRIALS trials, with each species' bench fitness minus the run's own, start by start, and a
95 % bootstrap interval over the starts (a set's figures alone mix the change with chance: one
12-trial set moves by several catches). Recordings and scores are kept under DIR/NAME; a variant already run there
is kept (run again with the same DIR to finish one that was stopped). The last line is one JSON
object with every figure.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench.demo import PLAN_NAME, DemoPlan, _bench, kept_score  # noqa: E402
from bench.errors import CliError  # noqa: E402
from bench.gap_stats import set_figures  # noqa: E402
from bench.realities import read_reality, reality_path  # noqa: E402
from bench.twin.independent import physics_of  # noqa: E402
from sim.envelope import EnvelopeError, perfect_preset, read_envelope  # noqa: E402

STILL_MOTORS = {"accel_cm_s2": 10000.0, "slip": 0.0, "castor_deg_s_per_cm_s": 0.0, "droop_per_min": 0.0}
CLEAN_IR = {"crosstalk": 0.0, "ir_noise_sd": 0.0, "bounce_s": 0.0}
DEFAULT_VARIANTS = {"still-motors": STILL_MOTORS, "clean-ir": CLEAN_IR, "both": {**STILL_MOTORS, **CLEAN_IR}}


def set_envelope(run: Path, name: str) -> Any:
    """The envelope a set of the run was scored with: the perfect world's for a perfect set, else
    its round's fitted one (the cross sets play on the fitted simulation too)."""
    if name.split("-round")[0] == "perfect":
        return perfect_preset()
    rnd = int(name.split("-round")[1]) if "-round" in name else 1
    path = run / "rounds" / f"envelope-{rnd}.json"
    if not path.is_file():
        if rnd != 1:
            raise CliError(f"{run}: no {path.relative_to(run)} for set {name}")
        path = run / "envelope.json"
    return read_envelope(path)


def figures(scores: list[dict[str, Any]], seed: int) -> dict[str, Any]:
    f = set_figures(scores, seed=seed)
    return {"trials": len(scores), "bench_catches": f["bench_catches"],
            "sim_catch_rate": round(f["sim_catch_rate"], 3), "catch_brier": f["catch_brier"],
            "brier_ci95": f["ci95"]["catch_brier"], "transfer_ratio": f["transfer_ratio"],
            "bench_fitness": {k: round(v, 2) for k, v in f["bench_fitness"].items()},
            "sim_fitness": {k: round(v, 2) for k, v in f["sim_fitness"].items()}}


def paired(own: list[dict[str, Any]], scores: list[dict[str, Any]], seed: int,
           resamples: int = 2000) -> dict[str, Any]:
    """Each species' bench fitness on the variant minus as run, start by start (the same starts,
    controllers and simulated side), with a 95 % bootstrap interval over the starts: the test of
    whether taking effects away changed the bench, apart from one set's chance."""
    n = min(len(own), len(scores))
    rng = np.random.default_rng(seed + 7)
    idx = rng.integers(0, n, (resamples, n))
    out: dict[str, Any] = {"starts": n, "catches_changed": sum(
        bool(a["real"]["caught"]) != bool(b["real"]["caught"]) for a, b in zip(own[:n], scores[:n], strict=True))}
    for sp in ("predator", "prey"):
        d = np.array([b["real"]["fitness"][sp] - a["real"]["fitness"][sp]
                      for a, b in zip(own[:n], scores[:n], strict=True)], float)
        lo, hi = np.percentile(d[idx].mean(1), [2.5, 97.5])
        out[sp] = {"mean": round(float(d.mean()), 3), "ci95": [round(float(lo), 3), round(float(hi), 3)]}
    return out


def variant_reality(base: dict[str, Any], changes: dict[str, Any], path: Path) -> Path:
    """Write the reality profile `base` with `changes` laid over its `unmodelled.independent`
    numbers to `path`; a bad number is refused here, in one line naming the file and the field."""
    real = json.loads(json.dumps(base))
    real.setdefault("unmodelled", {}).setdefault("independent", {}).update(changes)
    path.write_text(json.dumps(real, indent=1) + "\n", encoding="utf-8")
    physics_of(read_reality(str(path)), str(path))
    return path


def variant(text: str) -> tuple[str, dict[str, float]]:
    name, sep, doc = text.partition("=")
    if not sep or not name:
        raise CliError(f"--variant {text!r}: give NAME=JSON, e.g. still-motors='{{\"slip\": 0}}'")
    try:
        numbers = json.loads(doc)
    except ValueError as exc:
        raise CliError(f"--variant {name}: not JSON: {exc}") from None
    if not isinstance(numbers, dict):
        raise CliError(f"--variant {name} = {doc}: must be a JSON object of unmodelled.independent numbers")
    return name, numbers


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path, metavar="RUN_DIR")
    ap.add_argument("--set", default="fitted", help="the controller set (fitted, perfect-round2, ...)")
    ap.add_argument("--trials", type=int, default=6)
    ap.add_argument("--variant", action="append", default=[], metavar="NAME=JSON")
    ap.add_argument("--out", type=Path, help="default: RUN_DIR/ablation-SET")
    args = ap.parse_args()
    try:
        doc = json.loads((args.run / PLAN_NAME).read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise CliError(f"{args.run / PLAN_NAME}: not a demo plan: {exc}") from None
    plan = dataclasses.replace(DemoPlan(**doc["plan"]), trials=args.trials)
    if plan.reality_model != "independent":
        raise CliError(f"{args.run / PLAN_NAME}: field plan.reality_model = {plan.reality_model!r}: the "
                       "variants are of the independent world")
    seed, base = int(doc["seed"]), json.loads(reality_path(doc["reality"]).read_text(encoding="utf-8"))
    champs = {sp: args.run / "champions" / f"{args.set}-{sp}.xml" for sp in ("predator", "prey")}
    for path in champs.values():
        if not path.is_file():
            raise CliError(f"{path}: no such champion (--set {args.set})")
    envelope = set_envelope(args.run, args.set)
    variants = dict(variant(v) for v in args.variant) if args.variant else DEFAULT_VARIANTS
    root = args.out or args.run / f"ablation-{args.set}"

    own = [kept_score(args.run, args.set, k) for k in range(args.trials)]
    rows: dict[str, Any] = {}
    if all(s is not None for s in own):
        rows["as run"] = {"changes": {}, **figures([s for s in own if s is not None], seed)}
    for name, changes in variants.items():
        out = root / name
        out.mkdir(parents=True, exist_ok=True)
        path = variant_reality(base, changes, out / "reality.json")  # refused before the twin starts
        t0 = time.monotonic()
        res = _bench(out, str(path.resolve()), args.set, champs, envelope, plan, seed, resume=True)
        scores = [kept_score(out, args.set, k) for k in range(args.trials)]
        rows[name] = {"changes": changes, "seconds": round(time.monotonic() - t0, 1),
                      "timing_repeats": res["timing_repeats"], **figures([s for s in scores if s], seed)}
        if all(s is not None for s in own) and all(s is not None for s in scores):
            rows[name]["paired_vs_as_run"] = paired([s for s in own if s], [s for s in scores if s], seed)

    print(f"\nset {args.set} of {args.run}, first {args.trials} starts, reality {doc['reality']}:")
    print(f"{'world':14s} {'catches':>8s} {'sim rate':>8s} {'Brier':>6s} {'95 %':>13s} {'ratio pred/prey':>16s} "
          f"{'bench pred':>10s}")
    for name, r in rows.items():
        lo, hi = r["brier_ci95"]
        tr = r["transfer_ratio"]
        print(f"{name:14s} {r['bench_catches']:>4d}/{r['trials']:<3d} {r['sim_catch_rate']:8.2f} "
              f"{r['catch_brier']:6.3f} {lo:6.3f}-{hi:<6.3f} {tr['predator']:7.2f}/{tr['prey']:<8.2f} "
              f"{r['bench_fitness']['predator']:10.2f}")
    for name, r in rows.items():
        if "paired_vs_as_run" in r:
            pr = r["paired_vs_as_run"]
            said = ", ".join(f"{sp} {pr[sp]['mean']:+.2f} ({pr[sp]['ci95'][0]:+.2f} to {pr[sp]['ci95'][1]:+.2f})"
                             for sp in ("predator", "prey"))
            print(f"{name}: bench fitness minus as run over the same {pr['starts']} starts: {said}; "
                  f"{pr['catches_changed']} outcome(s) changed")
    print(json.dumps({"run": str(args.run), "set": args.set, "rows": rows}))
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except (CliError, EnvelopeError) as exc:
        print(f"world_ablation: {exc}", file=sys.stderr)
        sys.exit(2)
