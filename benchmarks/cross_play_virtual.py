"""Cross-play of a run's round on the independent world in virtual time: each of the four pairings
of the fitted and perfect champions played many times from the run's own starts, beside the run's
bench cross-play and the fitted envelope's forecast of it.

    .venv/bin/python benchmarks/cross_play_virtual.py RUN_DIR [--round R] [--starts 12] [--seeds 5]
        [--workers 2] [--out FILE]

A bench pairing is 12 trials in real time, one draw of the world's noise per start, and the run's
cross-play differences (`summary.json` `cross_play`) carry that chance. Here every start of every
pairing is played SEEDS times on the run's world (`bench.twin.virtual`, each contest as long after
the world began as the pairing's own trial was), so a species' difference between its fitted and
its perfect champion is measured with SEEDS times the contests from the same starts. The
interval resamples starts (the contests of a start stay together), as the run's does.

Printed per species: the fitted and the perfect champion's mean fitness against the same two
opponents, and the difference with its 95 % interval, from the world in virtual time, from the
run's bench trials and from the run's forecast (`cross_play_sim`, where the run has it). The last
line is one JSON object with every figure; bad arguments get one line and exit code 2.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench.demo import PLAN_NAME, kept_score  # noqa: E402
from bench.errors import CliError  # noqa: E402
from bench.gap_stats import PAIRINGS, cross_play  # noqa: E402
from sim.envelope import EnvelopeError  # noqa: E402

# the pairings' set names in a run (bench.demo.round_sets), by (predator's set, prey's set)
SET_NAMES = {("fitted", "fitted"): "fitted", ("perfect", "perfect"): "perfect",
             ("fitted", "perfect"): "cross-fitted-predator", ("perfect", "fitted"): "cross-perfect-predator"}


def main() -> int:
    from virtual_time import contest  # this script's folder is on the path

    from bench.realities import reality_path
    from bench.score import trial_section
    from calibration.recording import read_recording

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path, metavar="RUN_DIR")
    ap.add_argument("--round", type=int, default=1, dest="rnd")
    ap.add_argument("--starts", type=int, default=12)
    ap.add_argument("--seeds", type=int, default=5, help="contests per start and pairing")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, help="write the JSON here too")
    args = ap.parse_args()
    if min(args.rnd, args.starts, args.seeds, args.workers) < 1:
        raise CliError("--round, --starts, --seeds and --workers must be at least 1")
    try:
        doc = json.loads((args.run / PLAN_NAME).read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise CliError(f"{args.run / PLAN_NAME}: not a demo plan: {exc}") from None
    if doc["plan"].get("reality_model") != "independent":
        raise CliError(f"{args.run / PLAN_NAME}: field plan.reality_model is "
                       f"{doc['plan'].get('reality_model')!r}; virtual time plays the independent world")
    suffix = "" if args.rnd == 1 else f"-round{args.rnd}"
    duration = float(doc["plan"].get("trial_seconds", 60.0))
    reality_file = str(reality_path(doc["reality"]))
    jobs, bench = [], {}
    for (pred_set, prey_set), set_name in SET_NAMES.items():
        champs = {"pred": str(args.run / "champions" / f"{pred_set}{suffix}-predator.xml"),
                  "prey": str(args.run / "champions" / f"{prey_set}{suffix}-prey.xml")}
        for path in champs.values():
            if not Path(path).is_file():
                raise CliError(f"{path}: no such champion (--round {args.rnd})")
        key = PAIRINGS[(pred_set, prey_set)]
        bench[key] = []
        for k in range(args.starts):
            s = kept_score(args.run, set_name + suffix, k)
            if s is None:
                raise CliError(f"{args.run}: trial {k} of set {set_name + suffix} was not scored "
                               "(give fewer --starts)")
            bench[key].append({"bench": s["real"]["fitness"]})
            rec = read_recording(s["recording"])
            age = float(trial_section(rec)["run_t"]) - rec.board_clock("pred").offset_s
            jobs += [(key, (reality_file, champs, k, 7919 * k + j, duration, age)) for j in range(args.seeds)]
    t0 = time.monotonic()
    with ProcessPoolExecutor(args.workers) as pool:
        results = list(pool.map(contest, [a for _, a in jobs]))
    seconds = time.monotonic() - t0
    world: dict[str, list[dict[str, Any]]] = {key: [] for key in bench}
    for key in bench:
        mine = [r for (k, _), r in zip(jobs, results, strict=True) if k == key]
        for start in range(args.starts):
            here = [r for r in mine if r["start"] == start]
            world[key].append({"bench": {sp: float(np.mean([r[sp] for r in here])) for sp in ("predator", "prey")},
                               "catch_rate": float(np.mean([r["caught"] for r in here]))})
    virtual = cross_play(world, seed=doc["seed"])
    measured = cross_play(bench, seed=doc["seed"])
    summary_path = args.run / "summary.json"
    rounds = json.loads(summary_path.read_text(encoding="utf-8")).get("rounds", []) if summary_path.is_file() else []
    row = next((r for r in rounds if r.get("round") == args.rnd), {})
    forecast = row.get("cross_play_sim")
    print(f"round {args.rnd} of {args.run}: {args.starts} starts, the independent world {args.seeds} contests a "
          f"start and pairing in virtual time ({seconds:.0f} s)")
    print(f"{'':9s} {'from':18s} {'fitted':>8s} {'perfect':>8s} {'fitted - perfect (95 %)':>28s}")
    for sp in ("predator", "prey"):
        for name, c in (("world, virtual", virtual[sp]), ("bench (the run)", measured[sp])):
            d = c["difference"]
            print(f"{sp:9s} {name:18s} {c['fitted']['mean']:8.2f} {c['perfect']['mean']:8.2f} "
                  f"{d['mean']:+9.2f} ({d['ci95'][0]:+.2f} to {d['ci95'][1]:+.2f})")
        if forecast:
            f = forecast[sp]
            print(f"{sp:9s} {'forecast (run)':18s} {f['fitted']:8.2f} {f['perfect']:8.2f} "
                  f"{f['fitted'] - f['perfect']:+9.2f}")
    rates = {key: round(float(np.mean([t["catch_rate"] for t in v])), 3) for key, v in world.items()}
    print("catch rate in virtual time: " + ", ".join(f"{k} {v:.2f}" for k, v in rates.items()))
    result = {"run": str(args.run), "round": args.rnd, "starts": args.starts, "seeds": args.seeds,
              "seconds": round(seconds, 1), "virtual": virtual, "bench": measured, "forecast": forecast,
              "catch_rate": rates}
    if args.out:
        args.out.write_text(json.dumps(result, indent=1) + "\n", encoding="utf-8")
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except (CliError, EnvelopeError) as exc:
        print(f"cross_play_virtual: {exc}", file=sys.stderr)
        sys.exit(2)
