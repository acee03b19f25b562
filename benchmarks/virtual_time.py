"""A run's champions on the independent world in virtual time (`bench.twin.virtual`): many
contests from the run's own starts, beside the run's scores of the same starts.

    .venv/bin/python benchmarks/virtual_time.py RUN_DIR --set fitted-round2 [--starts 12]
        [--seeds 5] [--variant NAME=JSON ...] [--workers 2] [--out FILE]

A bench set is 12 trials in real time; one trial's outcome is one draw of the independent world's
noise, so a set cannot tell a world's effect from chance. Here each of the first STARTS trials'
starts is played SEEDS times on the run's world (its reality profile, with each variant's
`unmodelled.independent` numbers laid over it), each as long after the world began as the run's
trial was (a set's twin runs all its trials, and the batteries droop with the world's age: the
age is the trial's start on the boards' clocks).

Printed per world: the catch rate and mean fitness over starts x seeds, and the catch rate per
start; above them the run's own simulated contests (its `score.json`, at each trial's charge) and
its bench outcomes. The last line is one JSON object with every figure; bad arguments get one
line and exit code 2.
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

from bench.demo import PLAN_NAME, contest_starts, kept_score  # noqa: E402
from bench.errors import CliError  # noqa: E402
from bench.realities import read_reality, reality_path  # noqa: E402
from sim.envelope import EnvelopeError  # noqa: E402


def contest(args: tuple[str, dict[str, str], int, int, float, float]) -> dict[str, Any]:
    """One contest from trial `start`'s start, `age_s` after the world began (`virtual_contest`)."""
    from bench.twin.virtual import virtual_contest
    from sim.genome.xmlio import read_genome

    reality_file, genome_files, start, seed, duration, age_s = args
    genomes = {n: read_genome(Path(genome_files[n])) for n in ("pred", "prey")}
    r = virtual_contest(read_reality(reality_file), genomes, contest_starts(start), seed=seed,
                        duration_s=duration, age_s=age_s)
    return {"start": start, "seed": seed, "caught": r.caught, "catch_time_s": r.catch_time_s,
            "predator": r.predator, "prey": r.prey}


def main() -> int:
    from world_ablation import variant, variant_reality  # this script's folder is on the path

    from bench.score import trial_section
    from calibration.recording import read_recording

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path, metavar="RUN_DIR")
    ap.add_argument("--set", default="fitted")
    ap.add_argument("--starts", type=int, default=12)
    ap.add_argument("--seeds", type=int, default=5, help="contests per start on each world")
    ap.add_argument("--variant", action="append", default=[], metavar="NAME=JSON")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, help="write the JSON here too")
    args = ap.parse_args()
    if args.starts < 1 or args.seeds < 1 or args.workers < 1:
        raise CliError("--starts, --seeds and --workers must be at least 1")
    try:
        doc = json.loads((args.run / PLAN_NAME).read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise CliError(f"{args.run / PLAN_NAME}: not a demo plan: {exc}") from None
    champs = {n: str(args.run / "champions" / f"{args.set}-{sp}.xml") for n, sp in (("pred", "predator"),
                                                                                    ("prey", "prey"))}
    for path in champs.values():
        if not Path(path).is_file():
            raise CliError(f"{path}: no such champion (--set {args.set})")
    duration = float(doc["plan"].get("trial_seconds", 60.0))
    base = json.loads(reality_path(doc["reality"]).read_text(encoding="utf-8"))
    worlds = {"as run": {}, **dict(variant(v) for v in args.variant)}
    files = {}
    tmp = args.run / "virtual-time"
    tmp.mkdir(exist_ok=True)
    for name, changes in worlds.items():
        files[name] = str(variant_reality(base, changes, tmp / f"reality-{name.replace(' ', '-')}.json"))
    sims, bench, age = [], [], []
    for k in range(args.starts):
        s = kept_score(args.run, args.set, k)
        if s is None:
            raise CliError(f"{args.run}: trial {k} of set {args.set} was not scored (give fewer --starts)")
        bench.append({"caught": bool(s["real"]["caught"]), **s["real"]["fitness"]})
        sims.append({"catch_rate": float(s["sim"]["catch_rate"]),
                     **{sp: float(s["sim"]["fitness"][sp]["mean"]) for sp in ("predator", "prey")}})
        rec = read_recording(s["recording"])
        age.append(float(trial_section(rec)["run_t"]) - rec.board_clock("pred").offset_s)
    rows: dict[str, Any] = {}
    with ProcessPoolExecutor(args.workers) as pool:
        for name, path in files.items():
            t0 = time.monotonic()
            jobs = [(path, champs, k, 7919 * k + j, duration, age[k])
                    for k in range(args.starts) for j in range(args.seeds)]
            out = list(pool.map(contest, jobs))
            per = [[o for o in out if o["start"] == k] for k in range(args.starts)]
            rows[name] = {
                "changes": worlds[name], "seconds": round(time.monotonic() - t0, 1),
                "catch_rate": round(float(np.mean([o["caught"] for o in out])), 3),
                "predator": round(float(np.mean([o["predator"] for o in out])), 3),
                "prey": round(float(np.mean([o["prey"] for o in out])), 3),
                "per_start": [round(float(np.mean([o["caught"] for o in q])), 2) for q in per],
            }
    sim_rate = float(np.mean([s["catch_rate"] for s in sims]))
    print(f"set {args.set} of {args.run}: {args.starts} starts; the independent world {args.seeds} contests a "
          "start in virtual time; the simulator's contests as the run scored them")
    print(f"{'':14s} {'catch rate':>10s} {'predator':>9s} {'prey':>7s}  per start")
    print(f"{'simulated':14s} {sim_rate:10.2f} {np.mean([s['predator'] for s in sims]):9.2f} "
          f"{np.mean([s['prey'] for s in sims]):7.2f}  " + " ".join(f"{s['catch_rate']:.2f}" for s in sims))
    print(f"{'bench (run)':14s} {np.mean([b['caught'] for b in bench]):10.2f} "
          f"{np.mean([b['predator'] for b in bench]):9.2f} {np.mean([b['prey'] for b in bench]):7.2f}  "
          + " ".join(f"{float(b['caught']):.2f}" for b in bench))
    for name, r in rows.items():
        print(f"{name:14s} {r['catch_rate']:10.2f} {r['predator']:9.2f} {r['prey']:7.2f}  "
              + " ".join(f"{v:.2f}" for v in r["per_start"]) + f"   ({r['seconds']:.0f} s)")
    result = {"run": str(args.run), "set": args.set, "starts": args.starts, "seeds": args.seeds,
              "simulated": sims, "bench": bench, "worlds": rows}
    if args.out:
        args.out.write_text(json.dumps(result, indent=1) + "\n", encoding="utf-8")
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except (CliError, EnvelopeError) as exc:
        print(f"virtual_time: {exc}", file=sys.stderr)
        sys.exit(2)
