"""Is a set of bench trials like one more set made in a reality at one fixed point of the envelope?

    .venv/bin/python benchmarks/fixed_reality.py REC_DIR [REC_DIR ...] --envelope FILE
        [--replicates 30] [--seed 2005]

The set's bands as simulated (`bench.gap_stats.sim_null`) take each bench trial as one more
simulated contest, each with its own draw from the envelope. A real bench is not that: its
robots' latencies, speeds and sensors are one point of the envelope, the same in every trial
of the set, and the envelope's width is what calibration does not know about that point. This
script makes replicate sets both ways, from the recordings' own starts, one simulated contest
per trial and replicate:
- `per-trial`: each contest draws its own point (as the bands do);
- `fixed`: each replicate draws one point per robot (`sim.envelope.fixed_at`) and plays every
  trial of the set there; the batteries' charge stays per trial (`bench.score.at_charge`), the
  IR sensors' phases and every reading's noise stay per contest.
For both it prints the replicate sets' mean fitness per species and catches (median and 95 %
band) beside the bench's, and where the bench falls in each (two-sided p). When the bench lies
outside the `per-trial` band and inside the `fixed` one, the bench differs from the
simulation's average over the envelope as one point of the envelope may. The last line is one
JSON object with every figure.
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

from bench.errors import CliError  # noqa: E402
from bench.gap_stats import _band95, _two_sided_p  # noqa: E402
from bench.score import score_recording  # noqa: E402
from calibration.errors import CalibrationPackageError  # noqa: E402
from calibration.recording import read_recording  # noqa: E402
from calibration.track import track_recording  # noqa: E402
from sim.envelope import Envelope, EnvelopeError, draw_trial, fixed_at, read_envelope  # noqa: E402

SPECIES = ("predator", "prey")


def points(env: Envelope, rng: np.random.Generator) -> tuple[Envelope, Envelope]:
    """One point of the envelope per robot (the speeds' common factor left to each trial's charge)."""
    base = dataclasses.replace(env, motor_speed_scale=None, motor_speed_scale_shared=False)
    return fixed_at(env, draw_trial(base, rng)), fixed_at(env, draw_trial(base, rng))


def band(values: np.ndarray, observed: float) -> dict[str, Any]:
    """The replicate sets' median, central 95 % and the bench's two-sided p, as the set bands give them."""
    return {"median": round(float(np.median(values)), 3), "band95": _band95(values),
            "p": _two_sided_p(values, observed)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("recordings", type=Path, nargs="+", metavar="REC_DIR")
    ap.add_argument("--envelope", type=Path, required=True)
    ap.add_argument("--replicates", type=int, default=30)
    ap.add_argument("--seed", type=int, default=2005)
    args = ap.parse_args()
    if args.replicates < 10:
        raise CliError(f"--replicates {args.replicates}: at least 10 are needed for a band")
    try:
        env = read_envelope(args.envelope)
    except (OSError, EnvelopeError) as exc:
        raise CliError(str(exc)) from None
    recs = []
    for path in args.recordings:
        try:
            rec = read_recording(path)
            recs.append((path, track_recording(rec)))
        except (OSError, CalibrationPackageError) as exc:
            raise CliError(str(exc) if str(path) in str(exc) else f"{path}: {exc}") from None
    t0 = time.monotonic()
    bench: list[dict[str, Any]] = []
    sets: dict[str, np.ndarray] = {m: np.zeros((args.replicates, len(recs), 3)) for m in ("per-trial", "fixed")}
    for r in range(args.replicates):
        fixed = points(env, np.random.default_rng([args.seed, r]))
        for j, (path, tracks) in enumerate(recs):
            for mode in ("per-trial", "fixed"):
                pair = fixed if mode == "fixed" else points(env, np.random.default_rng([args.seed, r, j + 1]))
                s = score_recording(path, envelope=pair[0], prey_envelope=pair[1], sim_trials=1,
                                    seed=args.seed + 1000 * j + 500 + r, tracks=tracks).summary
                sim = s["sim"]
                sets[mode][r, j] = (sim["fitness"]["predator"]["mean"], sim["fitness"]["prey"]["mean"],
                                    sim["catch_rate"])
                if r == 0 and mode == "fixed":
                    bench.append(s["real"])
    observed = np.array([[b["fitness"]["predator"], b["fitness"]["prey"], float(b["caught"])] for b in bench])
    obs = observed.mean(0)
    doc: dict[str, Any] = {"recordings": [str(p) for p in args.recordings], "envelope": str(args.envelope),
                           "replicates": args.replicates, "seed": args.seed,
                           "bench": {"predator": round(float(obs[0]), 3), "prey": round(float(obs[1]), 3),
                                     "catches": int(observed[:, 2].sum())},
                           "seconds": round(time.monotonic() - t0, 1)}
    print(f"{len(recs)} trials, {args.replicates} replicate sets each way, one contest per trial "
          f"({doc['seconds']} s)")
    print(f"bench: predator {obs[0]:.2f}, prey {obs[1]:.2f}, {int(observed[:, 2].sum())} catches")
    for mode, vals in sets.items():
        means = vals.mean(1)  # (replicates, 3)
        doc[mode] = {"predator": band(means[:, 0], float(obs[0])), "prey": band(means[:, 1], float(obs[1])),
                     "catches": band(vals[:, :, 2].sum(1), float(observed[:, 2].sum()))}
        said = "; ".join(f"{k} {v['median']:.2f} ({v['band95'][0]:.2f}-{v['band95'][1]:.2f}, p {v['p']:.2f})"
                         for k, v in doc[mode].items())
        print(f"{mode:9s}: {said}")
    print(json.dumps(doc))
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except CliError as exc:
        print(f"fixed_reality: {exc}", file=sys.stderr)
        sys.exit(2)
