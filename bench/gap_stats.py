"""A controller set's reality-gap figures over its bench trials, with bootstrap intervals.

Each bench trial is scored against N simulated contests of the same genomes from the same
start (`bench.score`). Over a set's trials:
- transfer ratio per species (and for both species' fitness summed): mean bench fitness /
  mean simulated fitness;
- catches on the bench against the simulated catch rate, and the Brier score of the catch
  (mean over trials of (simulated catch rate - bench outcome)^2);
- a 95 % percentile bootstrap interval for each ratio and the Brier score, resampling whole
  trials with replacement (a trial's bench run and its simulated contests stay together).
  With a handful of trials these intervals are wide; they say how far a figure could move
  if the experiment were run again from other starts.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

SPECIES = ("predator", "prey")


def _ratio(num: float, den: float) -> float | None:
    return round(float(num / den), 4) if den > 0 else None


def set_figures(scores: Sequence[dict[str, Any]], *, resamples: int = 2000, seed: int = 0) -> dict[str, Any]:
    """The figures of one controller set from its trials' score summaries (`score.json` documents)."""
    if not scores:
        raise ValueError("a controller set needs at least one scored trial")
    bench = np.array([[s["real"]["fitness"][sp] for sp in SPECIES] for s in scores], float)  # (n, 2)
    sim = np.array([[s["sim"]["fitness"][sp]["mean"] for sp in SPECIES] for s in scores], float)
    caught = np.array([float(s["real"]["caught"]) for s in scores])
    rate = np.array([float(s["sim"]["catch_rate"]) for s in scores])
    sq = (rate - caught) ** 2
    mb, ms = bench.mean(0), sim.mean(0)

    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(scores), (resamples, len(scores)))
    bb, ss = bench[idx].mean(1), sim[idx].mean(1)  # (resamples, 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        per = np.where(ss > 0, bb / ss, np.nan)
        tot = np.where(ss.sum(1) > 0, bb.sum(1) / ss.sum(1), np.nan)

    def interval(v: np.ndarray) -> list[float] | None:
        v = v[np.isfinite(v)]
        return None if v.size == 0 else [round(float(q), 4) for q in np.percentile(v, [2.5, 97.5])]

    return {
        "bench_fitness": {sp: float(mb[i]) for i, sp in enumerate(SPECIES)},
        "sim_fitness": {sp: float(ms[i]) for i, sp in enumerate(SPECIES)},
        "transfer_ratio": {sp: _ratio(mb[i], ms[i]) for i, sp in enumerate(SPECIES)},
        "transfer_ratio_total": _ratio(float(mb.sum()), float(ms.sum())),
        "bench_catches": int(caught.sum()),
        "sim_catch_rate": float(rate.mean()),
        # how well the simulated contests foretell each bench trial's outcome: 0 exactly, 0.25 a coin toss
        "catch_brier": round(float(sq.mean()), 4),
        "ci95": {
            "transfer_ratio": {sp: interval(per[:, i]) for i, sp in enumerate(SPECIES)},
            "transfer_ratio_total": interval(tot),
            "catch_brier": interval(sq[idx].mean(1)),
            "resamples": resamples,
        },
        "per_trial": [
            {"bench": {sp: float(bench[k, i]) for i, sp in enumerate(SPECIES)},
             "sim": {sp: float(sim[k, i]) for i, sp in enumerate(SPECIES)},
             "caught": bool(caught[k]), "sim_catch_rate": float(rate[k])}
            for k in range(len(scores))
        ],
    }
