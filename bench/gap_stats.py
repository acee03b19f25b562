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
- the simulation's own band (`sim_null`): the 95 % range each figure would take, with the
  same trials and start poses, if every bench trial had gone as one more simulated contest.
  Each resample stands one of a trial's N simulated contests in for its bench run and the
  other N - 1 for its simulated contests (so stand-in and prediction stay independent, as
  the bench run and its simulation are). A figure outside its band, or with a small `p`,
  is a gap the simulation's own spread does not explain; a figure inside it is no evidence
  of a gap at that number of trials, however far from 1 it is. Its Brier band also says how often
  an exactly right simulation would meet the Brier goal (BRIER_GOAL) with these trials.
- the behaviour descriptors' bench and simulated means and their difference (`behaviour`);
- between two rounds of a set, the Brier score's change against an exactly right simulation's
  (`brier_change`); and the four pairings' cross-play (`cross_play`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

SPECIES = ("predator", "prey")
# the fitted set's Brier goal (docs/reality-gap.md); `sim_null` says how often an exactly right
# simulation would meet it with a set's trials, since near-even contests put it out of reach
BRIER_GOAL = 0.15


def _ratio(num: float, den: float) -> float | None:
    return round(float(num / den), 4) if den > 0 else None


def _resampled_ratios(bb: np.ndarray, ss: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-species and total ratios of resampled bench and simulated means, each (resamples, 2);
    NaN where the simulated mean is 0."""
    with np.errstate(divide="ignore", invalid="ignore"):
        per = np.where(ss > 0, bb / ss, np.nan)
        tot = np.where(ss.sum(1) > 0, bb.sum(1) / ss.sum(1), np.nan)
    return per, tot


def _band95(v: np.ndarray) -> list[float] | None:
    """The central 95 % of the finite values (None if there are none)."""
    v = v[np.isfinite(v)]
    return None if v.size == 0 else [round(float(q), 4) for q in np.percentile(v, [2.5, 97.5])]


def set_figures(scores: Sequence[dict[str, Any]], *, resamples: int = 2000, seed: int = 0) -> dict[str, Any]:
    """The figures of one controller set from its trials' score summaries (`score.json` documents)."""
    if not scores:
        raise ValueError("a controller set needs at least one scored trial")
    bench = np.array([[s["real"]["fitness"][sp] for sp in SPECIES] for s in scores], float)  # (n, 2)
    sim = np.array([[s["sim"]["fitness"][sp]["mean"] for sp in SPECIES] for s in scores], float)
    caught = np.array([float(s["real"]["caught"]) for s in scores])
    rate = np.array([float(s["sim"]["catch_rate"]) for s in scores])
    sq = _squared_misses(scores)
    mb, ms = bench.mean(0), sim.mean(0)

    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(scores), (resamples, len(scores)))
    bb, ss = bench[idx].mean(1), sim[idx].mean(1)  # (resamples, 2)
    per, tot = _resampled_ratios(bb, ss)

    return {
        "sim_null": sim_null(scores, (mb, ms, float(sq.mean())), resamples=resamples, seed=seed),
        "bench_fitness": {sp: float(mb[i]) for i, sp in enumerate(SPECIES)},
        "sim_fitness": {sp: float(ms[i]) for i, sp in enumerate(SPECIES)},
        "transfer_ratio": {sp: _ratio(mb[i], ms[i]) for i, sp in enumerate(SPECIES)},
        "transfer_ratio_total": _ratio(float(mb.sum()), float(ms.sum())),
        "bench_catches": int(caught.sum()),
        "sim_catch_rate": float(rate.mean()),
        # how well the simulated contests foretell each bench trial's outcome: 0 exactly, 0.25 a coin toss
        "catch_brier": round(float(sq.mean()), 4),
        "ci95": {
            "transfer_ratio": {sp: _band95(per[:, i]) for i, sp in enumerate(SPECIES)},
            "transfer_ratio_total": _band95(tot),
            "catch_brier": _band95(sq[idx].mean(1)),
            "resamples": resamples,
        },
        "per_trial": [trial_entry(s) for s in scores],
        "behaviour": _behaviour(scores, idx),
    }


BEHAVIOUR_KEYS = ("at_wall", "near_wall", "mean_speed_cm_s", "mean_turn_deg_s")


def _behaviour(scores: Sequence[dict[str, Any]], idx: np.ndarray) -> dict[str, Any]:
    """Per robot and behaviour descriptor (`bench.score.descriptors`) that every trial lists: the
    mean over trials on the bench and in simulation (each trial's simulated value is the mean of its
    contests), and their difference (bench - sim) with a 95 % bootstrap interval over the same
    resampled trials as the ratios. A controller that spends a different share of its time touching
    the walls on the bench than in simulation is one whose forecast the simulation does not back."""
    out: dict[str, Any] = {}
    robots = set.intersection(*(set(s.get("behaviour") or {}) for s in scores)) if scores else set()
    for robot in sorted(robots):
        entry = {}
        for key in BEHAVIOUR_KEYS:
            try:
                pairs = np.array([[float(s["behaviour"][robot]["real"][key]), float(s["behaviour"][robot]["sim"][key])]
                                  for s in scores])
            except (KeyError, TypeError, ValueError):
                continue
            d = pairs[:, 0] - pairs[:, 1]
            entry[key] = {"bench": round(float(pairs[:, 0].mean()), 4), "sim": round(float(pairs[:, 1].mean()), 4),
                          "difference": {"mean": round(float(d.mean()), 4), "ci95": _band95(d[idx].mean(1))}}
        if entry:
            out[robot] = entry
    return out


def trial_entry(score: dict[str, Any]) -> dict[str, Any]:
    """A trial's line in `per_trial`: bench and mean simulated fitness, the bench outcome and the
    simulated catch rate, from its score summary."""
    entry = {"bench": {sp: float(score["real"]["fitness"][sp]) for sp in SPECIES},
             "sim": {sp: float(score["sim"]["fitness"][sp]["mean"]) for sp in SPECIES},
             "caught": bool(score["real"]["caught"]), "sim_catch_rate": float(score["sim"]["catch_rate"])}
    if all(score["sim"]["fitness"][sp].get("all") for sp in SPECIES):  # each simulated contest's fitness
        entry["sim_all"] = {sp: [float(v) for v in score["sim"]["fitness"][sp]["all"]] for sp in SPECIES}
    return entry


def _two_sided_p(draws: np.ndarray, observed: float | None) -> float | None:
    """The share of draws at least as far out as `observed` on its side, doubled (at most 1)."""
    draws = draws[np.isfinite(draws)]
    if observed is None or draws.size == 0:
        return None
    # a draw equal to the observed value counts on both sides (a deterministic simulation gives p = 1 at 1.0)
    tail = min(float(np.mean(draws <= observed + 1e-9)), float(np.mean(draws >= observed - 1e-9)))
    return round(min(1.0, 2.0 * tail), 4)


def _catches(score: dict[str, Any], n: int) -> np.ndarray:
    """Each simulated contest's catch (1.0 or 0.0): `sim.caught` where listed, else as many catches
    as the catch rate gives (the Brier score's stand-ins depend only on how many there are)."""
    if "caught" in score["sim"]:
        return np.array(score["sim"]["caught"], float)
    c = int(round(float(score["sim"]["catch_rate"]) * n))
    return np.array([1.0] * c + [0.0] * (n - c))


def sim_null(scores: Sequence[dict[str, Any]], observed: tuple[np.ndarray, np.ndarray, float], *,
             resamples: int = 2000, seed: int = 0) -> dict[str, Any] | None:
    """Each figure's 95 % band and p-value if the bench had behaved exactly as the simulation.

    None when a trial does not list its simulated contests' fitness or has fewer than two of
    them (no stand-in can be left out).
    """
    if not all("all" in s["sim"]["fitness"][sp] for s in scores for sp in SPECIES):
        return None
    alls = [np.array([s["sim"]["fitness"][sp]["all"] for sp in SPECIES], float).T for s in scores]  # (N, 2) each
    if any(len(a) < 2 for a in alls):
        return None
    flags = [_catches(s, len(a)) for s, a in zip(scores, alls, strict=True)]
    rng = np.random.default_rng(seed + 1)
    stand = np.empty((resamples, len(scores), 2))
    pred = np.empty((resamples, len(scores), 2))
    sq = np.empty((resamples, len(scores)))
    for k, a in enumerate(alls):
        n = len(a)
        j = rng.integers(0, n, resamples)
        stand[:, k] = a[j]
        pred[:, k] = (a.sum(0) - a[j]) / (n - 1)
        f = flags[k]
        sq[:, k] = ((f.sum() - f[j]) / (n - 1) - f[j]) ** 2
    bb, ss = stand.mean(1), pred.mean(1)
    per, tot = _resampled_ratios(bb, ss)
    mb, ms, brier = observed

    def entry(v: np.ndarray, obs: float | None) -> dict[str, Any]:
        return {"band95": _band95(v), "p": _two_sided_p(v, obs)}

    briers = sq.mean(1)
    # what an exactly right simulation scores on average (no set of these trials can expect less)
    expected = _expected_brier(np.array(_null_terms(flags)))
    return {
        "transfer_ratio": {sp: entry(per[:, i], _ratio(mb[i], ms[i])) for i, sp in enumerate(SPECIES)},
        "transfer_ratio_total": entry(tot, _ratio(float(mb.sum()), float(ms.sum()))),
        # one-sided: only a Brier score above the simulation's own is a gap
        "catch_brier": {"band95": _band95(briers), "p": round(float(np.mean(briers >= brier - 1e-9)), 4),
                        "expected": round(expected, 4),
                        # how often an exactly right simulation meets the project's Brier goal with these trials
                        "goal": {"at_most": BRIER_GOAL,
                                 "exact_share": round(float(np.mean(briers <= BRIER_GOAL + 1e-9)), 4)}},
        "resamples": resamples,
    }


def _null_terms(flags: Sequence[np.ndarray]) -> list[tuple[float, float, float]]:
    """Per trial, its Brier term if the bench run were one more of its n simulated contests, forecast
    by the other n - 1 (c catches of n): with chance c / n the stand-in is a catch, forecast
    (c - 1) / (n - 1), and misses by 1 - (c - 1) / (n - 1); else it is forecast c / (n - 1) and
    misses by that. (chance, squared miss if a catch, squared miss if not)."""
    out = []
    for f in flags:
        n, c = len(f), float(f.sum())
        out.append((c / n, (1 - (c - 1) / (n - 1)) ** 2, (c / (n - 1)) ** 2))
    return out


def _expected_brier(terms: np.ndarray) -> float:
    """The mean Brier score over trials of `_null_terms` rows (trials, 3)."""
    return float(np.mean(terms[:, 0] * terms[:, 1] + (1 - terms[:, 0]) * terms[:, 2]))


def _squared_misses(scores: Sequence[dict[str, Any]]) -> np.ndarray:
    """Each trial's (simulated catch rate - bench outcome)^2: the Brier score's terms."""
    return np.array([(float(s["sim"]["catch_rate"]) - float(s["real"]["caught"])) ** 2 for s in scores])


def _contest_flags(scores: Sequence[dict[str, Any]]) -> list[np.ndarray] | None:
    """Each trial's simulated catches (None if a trial lists fewer than two simulated contests)."""
    flags = []
    for s in scores:
        listed = s["sim"]["fitness"]["predator"].get("all")
        n = len(s["sim"]["caught"]) if "caught" in s["sim"] else len(listed or [])
        if n < 2:
            return None
        flags.append(_catches(s, n))
    return flags


def brier_change(before: Sequence[dict[str, Any]], after: Sequence[dict[str, Any]], *,
                 resamples: int = 20000, seed: int = 0) -> dict[str, Any] | None:
    """How a set's catch Brier score moved from one round's trials (`before`) to the next's (`after`),
    against how it would move if the simulation were exactly right in both rounds.

    The two rounds trial different champions, and an exactly right simulation scores worse on
    champions whose contests are closer to a coin toss, so a raw rise says little by itself. The
    null draws each round's Brier score as `sim_null` does (every bench run one more simulated
    contest), the two rounds independently:
    - `observed`: the bench's change; `expected`: the change an exactly right simulation expects;
    - `band95`: the 95 % band of the change under that null; `p`: the share of its draws at least
      as high as `observed` (one-sided: a small p is a rise chance does not explain, a worse forecast);
    - `exact_no_rise`: the share of its draws that do not rise, i.e. how often an exactly right
      simulation would keep a goal of "the Brier score does not rise" with these trials.
    None when a trial lists fewer than two simulated contests."""
    fb, fa = _contest_flags(before), _contest_flags(after)
    if fb is None or fa is None or not before or not after:
        return None
    rng = np.random.default_rng(seed + 2)

    def draws(flags: list[np.ndarray]) -> tuple[np.ndarray, float]:
        t = np.array(_null_terms(flags))  # (trials, 3)
        u = rng.random((resamples, len(flags))) < t[:, 0]
        return np.where(u, t[:, 1], t[:, 2]).mean(1), _expected_brier(t)

    (db, eb), (da, ea) = draws(fb), draws(fa)
    d = da - db
    observed = float(_squared_misses(after).mean() - _squared_misses(before).mean())
    return {"observed": round(observed, 4), "expected": round(ea - eb, 4), "band95": _band95(d),
            "p": round(float(np.mean(d >= observed - 1e-9)), 4),
            "exact_no_rise": round(float(np.mean(d <= 1e-9)), 4), "resamples": resamples}


# the four pairings of the two sets' champions: (predator's set, prey's set) -> the trials' key
PAIRINGS = {("fitted", "fitted"): "fitted", ("perfect", "perfect"): "perfect",
            ("fitted", "perfect"): "cross_fitted_predator", ("perfect", "fitted"): "cross_perfect_predator"}


SETS = ("fitted", "perfect")


def _champion_fitness(per_trial: dict[str, Sequence[dict[str, Any]]], n: int, species: str, own: str,
                      side: str = "bench") -> np.ndarray:
    """(n, 2): the fitness (`side`: "bench", or "sim", the mean of the simulated contests) of
    `species`' champion of set `own` against each opponent set (SETS order), start by start."""
    return np.array([[float(t[side][species]) for t in per_trial[key][:n]] for key in _opponent_pairings(species, own)],
                    float).T


def _opponent_pairings(species: str, own: str) -> list[str]:
    """The trials' keys of `species`' champion of set `own` against each opponent set (SETS order)."""
    return [PAIRINGS[(own, opp) if species == "predator" else (opp, own)] for opp in SETS]


def cross_play(per_trial: dict[str, Sequence[dict[str, Any]]], *, resamples: int = 2000,
               seed: int = 0, side: str = "bench") -> dict[str, Any]:
    """Each species' fitted and perfect champion on the bench against the same opponents.

    `per_trial` holds the `per_trial` lists of `set_figures` for the four pairings (PAIRINGS),
    trial k of each from the same start poses. For a species, its fitted champion's bench
    fitness is taken against both opponents (the other species' fitted and perfect champions)
    and so is its perfect champion's, start by start: the comparison is paired. Means, their
    difference (fitted - perfect) and 95 % percentile bootstrap intervals resampling starts.
    `side` "sim" makes the same comparison of the trials' simulated fitness instead: what the
    simulation forecasts for it, when every pairing was simulated with the same envelope.
    """
    if side not in ("bench", "sim"):
        raise ValueError(f"cross-play compares bench or sim fitness, not {side!r}")
    n = min(len(v) for v in per_trial.values())
    if n == 0:
        raise ValueError("cross-play needs at least one trial of each pairing")
    idx = np.random.default_rng(seed).integers(0, n, (resamples, n))

    def entry(v: np.ndarray) -> dict[str, Any]:
        return {"mean": round(float(v.mean()), 4), "ci95": _band95(v[idx].mean(axis=(1, 2)))}

    out: dict[str, Any] = {"trials_per_pairing": n, "resamples": resamples}
    for sp in SPECIES:
        f, p = (_champion_fitness(per_trial, n, sp, "fitted", side),
                _champion_fitness(per_trial, n, sp, "perfect", side))
        out[sp] = {
            "fitted": entry(f),
            "perfect": entry(p),
            "difference": entry(f - p),
            "by_opponent": {opp: {"fitted": round(float(f[:, j].mean()), 4),
                                  "perfect": round(float(p[:, j].mean()), 4)} for j, opp in enumerate(SETS)},
        }
        if side == "sim":
            out[sp]["bench_band"] = _difference_band(per_trial, n, sp, resamples, seed)
    return out


def _difference_band(per_trial: dict[str, Sequence[dict[str, Any]]], n: int, species: str, resamples: int,
                     seed: int) -> dict[str, Any] | None:
    """The band of `species`' bench cross-play difference (fitted - perfect champion) if every bench
    trial had gone as one of its own simulated contests (`sim_all`), and the two-sided p of the
    bench's difference in it. Each resample draws the starts and, per pairing and start, the
    contest that stands in for the bench run. None when a trial lists no contests."""
    trials = {k: list(v[:n]) for k, v in per_trial.items()}
    if any("sim_all" not in t for v in trials.values() for t in v):
        return None
    rng = np.random.default_rng(seed + 1)
    starts = rng.integers(0, n, (resamples, n))
    drawn = {}  # pairing -> (resamples, n): a stand-in contest's fitness of `species`
    for key, ts in trials.items():
        m = min(len(t["sim_all"][species]) for t in ts)
        table = np.array([t["sim_all"][species][:m] for t in ts], float)  # (n, m)
        drawn[key] = table[starts, rng.integers(0, m, (resamples, n))]

    def champion(own: str) -> np.ndarray:  # (resamples,): mean over starts and both opponents
        return np.mean([drawn[k].mean(1) for k in _opponent_pairings(species, own)], axis=0)

    diffs = champion("fitted") - champion("perfect")
    observed = float((_champion_fitness(per_trial, n, species, "fitted")
                      - _champion_fitness(per_trial, n, species, "perfect")).mean())
    return {"band95": _band95(diffs), "p": _two_sided_p(diffs, observed), "bench": round(observed, 4)}
