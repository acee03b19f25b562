"""A controller set's figures over its trials: ratios of means, the catch's Brier score, bootstrap intervals."""

from __future__ import annotations

import numpy as np
import pytest

from bench.gap_stats import set_figures

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)


def _score(bench: tuple[float, float], sim: tuple[float, float], caught: bool, rate: float) -> dict:
    return {"real": {"fitness": {"predator": bench[0], "prey": bench[1]}, "caught": caught},
            "sim": {"fitness": {"predator": {"mean": sim[0]}, "prey": {"mean": sim[1]}}, "catch_rate": rate}}


def test_ratios_are_of_means_and_the_brier_score_is_per_trial() -> None:
    f = set_figures([_score((4.0, 6.0), (2.0, 6.0), True, 0.5), _score((0.0, 6.0), (2.0, 2.0), False, 0.0)])
    assert f["transfer_ratio"] == {"predator": 1.0, "prey": 1.5}
    assert f["transfer_ratio_total"] == pytest.approx(16 / 12, abs=1e-4)
    assert f["bench_catches"] == 1 and f["sim_catch_rate"] == 0.25
    assert f["catch_brier"] == pytest.approx((0.25 + 0.0) / 2)
    assert f["per_trial"][1] == {"bench": {"predator": 0.0, "prey": 6.0}, "sim": {"predator": 2.0, "prey": 2.0},
                                 "caught": False, "sim_catch_rate": 0.0}


def test_identical_trials_give_a_point_interval_and_spread_trials_a_wide_one() -> None:
    same = set_figures([_score((3.0, 2.0), (3.0, 4.0), True, 1.0)] * 6)
    assert same["ci95"]["transfer_ratio"] == {"predator": [1.0, 1.0], "prey": [0.5, 0.5]}
    assert same["ci95"]["catch_brier"] == [0.0, 0.0]
    rng = np.random.default_rng(1)
    spread = [_score((float(b), 5.0), (5.0, 5.0), bool(c), 0.5) for b, c in zip(rng.uniform(0, 10, 8),
                                                                                  rng.integers(0, 2, 8))]
    f = set_figures(spread)
    lo, hi = f["ci95"]["transfer_ratio"]["predator"]
    assert lo < f["transfer_ratio"]["predator"] < hi and hi - lo > 0.3
    assert f["ci95"]["transfer_ratio"]["prey"] == [1.0, 1.0]
    assert f["ci95"]["catch_brier"] == [0.25, 0.25]  # every trial misses by exactly 0.5
    assert set_figures(spread) == f  # seeded: the same figures every time


def test_no_simulated_fitness_gives_no_ratio_and_no_trials_is_refused() -> None:
    f = set_figures([_score((1.0, 1.0), (0.0, 2.0), False, 0.0)])
    assert f["transfer_ratio"]["predator"] is None and f["ci95"]["transfer_ratio"]["predator"] is None
    with pytest.raises(ValueError):
        set_figures([])


def _drawn(rng: np.random.Generator, bench_scale: float, n_sim: int = 10) -> dict:
    """A trial whose simulated contests and bench run are draws of one contest model (the bench's scaled)."""
    def contest(scale: float) -> tuple[float, float, bool]:
        caught = bool(rng.random() < 0.3)
        pred = (10.0 if caught else 0.0) + rng.uniform(1.0, 4.0)
        return pred * scale, rng.uniform(3.0, 9.0), caught
    sims = [contest(1.0) for _ in range(n_sim)]
    real = contest(bench_scale)
    return {"real": {"fitness": {"predator": real[0], "prey": real[1]}, "caught": real[2]},
            "sim": {"fitness": {sp: {"mean": float(np.mean([c[i] for c in sims])), "all": [c[i] for c in sims]}
                                for i, sp in enumerate(("predator", "prey"))},
                    "catch_rate": float(np.mean([c[2] for c in sims])), "caught": [c[2] for c in sims]}}


def test_the_simulations_own_band_holds_a_bench_that_behaves_as_simulated_and_not_one_that_does_not() -> None:
    rng = np.random.default_rng(7)
    same = [set_figures([_drawn(rng, 1.0) for _ in range(8)], resamples=500)["sim_null"] for _ in range(120)]
    # halving the predator's bench fitness is found reliably with 30 trials (with 8, about half the time)
    halved = [set_figures([_drawn(rng, 0.5) for _ in range(30)], resamples=500)["sim_null"] for _ in range(40)]
    p_same = np.array([n["transfer_ratio"]["predator"]["p"] for n in same])
    p_half = np.array([n["transfer_ratio"]["predator"]["p"] for n in halved])
    # a bench that is the simulation is flagged about as often as the level says; a halved predator nearly always
    assert np.mean(p_same < 0.05) <= 0.12 and np.mean(p_same > 0.5) >= 0.35
    assert np.mean(p_half < 0.05) >= 0.85
    assert np.mean([n["catch_brier"]["p"] < 0.05 for n in same]) <= 0.12
    # the prey was not changed: its band holds it either way
    assert np.mean([n["transfer_ratio"]["prey"]["p"] < 0.05 for n in halved]) <= 0.15
    lo, hi = same[0]["transfer_ratio_total"]["band95"]
    assert lo < 1.0 < hi


def test_a_deterministic_simulation_has_a_point_band_and_without_contests_there_is_none() -> None:
    def trial(bench: float, caught: bool) -> dict:
        return {"real": {"fitness": {"predator": bench, "prey": 5.0}, "caught": caught},
                "sim": {"fitness": {"predator": {"mean": 3.0, "all": [3.0] * 4},
                                    "prey": {"mean": 5.0, "all": [5.0] * 4}},
                        "catch_rate": 0.0, "caught": [False] * 4}}
    exact = set_figures([trial(3.0, False)] * 5)["sim_null"]
    assert exact["transfer_ratio"]["predator"] == {"band95": [1.0, 1.0], "p": 1.0}
    assert exact["catch_brier"] == {"band95": [0.0, 0.0], "p": 1.0, "expected": 0.0,
                                    "goal": {"at_most": 0.15, "exact_share": 1.0}}
    off = set_figures([trial(3.0, False)] * 4 + [trial(11.0, True)])["sim_null"]
    assert off["transfer_ratio"]["predator"]["p"] == 0.0 and off["transfer_ratio"]["prey"]["p"] == 1.0
    assert off["catch_brier"]["p"] == 0.0
    # without each contest's catch listed, the catch rate gives how many there were
    caught_once = trial(11.0, True)
    caught_once["sim"].update(catch_rate=0.25, caught=[False, True, False, False])
    unlisted = {**caught_once, "sim": {k: v for k, v in caught_once["sim"].items() if k != "caught"}}
    listed_band = set_figures([caught_once] * 6)["sim_null"]["catch_brier"]
    unlisted_band = set_figures([unlisted] * 6)["sim_null"]["catch_brier"]
    assert unlisted_band["band95"] == pytest.approx(listed_band["band95"], abs=0.06)
    assert unlisted_band["p"] == pytest.approx(listed_band["p"], abs=0.02)
    assert listed_band["band95"][1] > 0.3  # a stand-in catch is foretold at 0 (the other three contests)
    assert set_figures([_score((1.0, 1.0), (1.0, 1.0), False, 0.0)])["sim_null"] is None  # no contests listed


def test_cross_play_compares_each_species_against_the_same_opponents():
    """Analytic: four pairings with known bench fitness per start; each champion's mean is over
    both opponents, the difference is paired, and a constant difference has a point interval."""
    from bench.gap_stats import cross_play

    def trials(pred, prey):
        return [{"bench": {"predator": pred + k, "prey": prey - k}} for k in range(3)]

    # (predator set, prey set): FF, PP, FP (fitted predator vs perfect prey), PF
    per = {"fitted": trials(0.6, 0.5), "perfect": trials(0.4, 0.3), "cross_fitted_predator": trials(0.7, 0.2),
           "cross_perfect_predator": trials(0.3, 0.6)}
    out = cross_play(per, resamples=500, seed=1)
    # predator: fitted over FF and FP, perfect over PF and PP (the same two opponents)
    assert abs(out["predator"]["fitted"]["mean"] - (0.6 + 0.7) / 2 - 1) < 1e-9
    assert abs(out["predator"]["perfect"]["mean"] - (0.3 + 0.4) / 2 - 1) < 1e-9
    # prey: fitted over FF and PF, perfect over FP and PP
    assert abs(out["prey"]["fitted"]["mean"] - ((0.5 + 0.6) / 2 - 1)) < 1e-9
    assert abs(out["prey"]["perfect"]["mean"] - ((0.2 + 0.3) / 2 - 1)) < 1e-9
    assert out["predator"]["difference"]["ci95"] == [0.3, 0.3]  # the same difference at every start
    assert out["predator"]["by_opponent"]["perfect"] == {"fitted": 1.7, "perfect": 1.4}
    # the same comparison of the simulated side: each trial's "sim" fitness, the bench's ignored
    for t in (t for v in per.values() for t in v):
        t["sim"] = {"predator": 2 * t["bench"]["predator"], "prey": 0.0}
    sim = cross_play(per, resamples=500, seed=1, side="sim")
    assert abs(sim["predator"]["fitted"]["mean"] - 2 * ((0.6 + 0.7) / 2 + 1)) < 1e-9
    assert sim["prey"]["difference"]["ci95"] == [0.0, 0.0]
    with pytest.raises(ValueError, match="not 'real'"):
        cross_play(per, side="real")
    assert sim["predator"]["bench_band"] is None  # no trial lists its contests


def test_cross_play_forecast_band_of_the_bench_difference():
    """Analytic: where every simulated contest of a pairing gives the same fitness, the bench
    difference the simulation expects is that point (p 1 at it, 0 away from it). With contests of
    0 and 2 for one champion and 1 for the other, the stand-in difference is centred on 0 and its
    band is symmetric; a bench difference far outside it gets a small p."""
    from bench.gap_stats import cross_play

    def trials(pred, prey, bench_pred, n=6, m=4):
        return [{"bench": {"predator": bench_pred, "prey": 0.0},
                 "sim": {"predator": float(np.mean(pred)), "prey": prey},
                 "sim_all": {"predator": list(pred), "prey": [prey] * m}} for _ in range(n)]

    # the fitted predator's contests give 3, the perfect predator's 1: a forecast difference of 2
    per = {"fitted": trials([3.0] * 4, 0.0, 3.0), "cross_fitted_predator": trials([3.0] * 4, 0.0, 3.0),
           "perfect": trials([1.0] * 4, 0.0, 1.0), "cross_perfect_predator": trials([1.0] * 4, 0.0, 1.0)}
    band = cross_play(per, resamples=400, seed=3, side="sim")["predator"]["bench_band"]
    assert band == {"band95": [2.0, 2.0], "p": 1.0, "bench": 2.0}
    per["fitted"] = trials([3.0] * 4, 0.0, 0.0)  # a fitted predator that fails on the bench against one opponent
    band = cross_play(per, resamples=400, seed=3, side="sim")["predator"]["bench_band"]
    assert band["bench"] == 0.5 and band["p"] == 0.0
    # spread: fitted contests 0 or 2 (mean 1), perfect always 1; 12 starts x 2 opponents
    per = {k: trials([0.0, 2.0, 0.0, 2.0] if k in ("fitted", "cross_fitted_predator") else [1.0] * 4, 0.0, 1.0,
                     n=12) for k in ("fitted", "cross_fitted_predator", "perfect", "cross_perfect_predator")}
    band = cross_play(per, resamples=4000, seed=5, side="sim")["predator"]["bench_band"]
    lo, hi = band["band95"]
    # the stand-in mean of 24 fair draws of 0 or 2, minus 1: sd 1/sqrt(24) = 0.204
    assert -0.5 < lo < -0.3 and 0.3 < hi < 0.5 and band["p"] == 1.0
    for t in per["fitted"] + per["cross_fitted_predator"]:
        t["bench"]["predator"] = 2.0  # the bench difference +1: about 5 sd out
    assert cross_play(per, resamples=4000, seed=5, side="sim")["predator"]["bench_band"]["p"] < 0.01


def test_envelope_change_in_interval_widths():
    """Analytic: an envelope against itself moved 0; one aspect moved by one interval width (or
    the floor, 10 ms, for the preset's point at 0) moves 1 and is the largest; a point interval
    is measured against 5 % of its estimate."""
    import dataclasses

    from bench.refine import envelope_change
    from sim.envelope import Interval, thesis_preset

    env = thesis_preset()
    same = envelope_change(env, env)
    assert same["max"] == 0.0 and same["mean"] == 0.0
    iv = env.actuation_latency_s
    step = max(iv.high - iv.low, 0.05 * abs(iv.estimate), 0.01)  # 10 ms: the floor for times
    moved = dataclasses.replace(env, actuation_latency_s=Interval(iv.estimate + step, iv.low, iv.high + step))
    ch = envelope_change(env, moved)
    assert ch["largest"] == "actuation_latency_s" and abs(ch["max"] - 1.0) < 1e-3
    point = dataclasses.replace(env, ir_max_range_cm=Interval(40.0, 40.0, 40.0))
    ch = envelope_change(point, dataclasses.replace(point, ir_max_range_cm=Interval(42.0, 42.0, 42.0)))
    assert abs(ch["per_aspect"]["ir.max_range_cm"] - 1.0) < 1e-3  # 2 cm against 5 % of 40 cm
    # a robot factor first fitted counts against the 1 its absence means: 0.8 moved 0.2 / 5 % of 1
    dim = dataclasses.replace(env, ir_robot_factor=Interval(0.8, 0.8, 0.8))
    ch = envelope_change(env, dim)
    assert ch["largest"] == "ir.robot_factor" and abs(ch["per_aspect"]["ir.robot_factor"] - 4.0) < 1e-3
    # an incidence exponent first fitted counts against the 0 its absence means, in steps of 0.1
    slanted = dataclasses.replace(env, ir_incidence_exponent=Interval(1.0, 1.0, 1.0))
    ch = envelope_change(env, slanted)
    assert abs(ch["per_aspect"]["ir.incidence_exponent"] - 10.0) < 1e-3


def test_the_brier_score_an_exactly_right_simulation_expects() -> None:
    """`sim_null.catch_brier.expected`: the mean Brier score if each bench trial were one more of its
    own simulated contests. Truth: by hand, leaving one contest out of n with c catches, a left-out
    catch is forecast (c - 1) / (n - 1) and a left-out miss c / (n - 1): 2 of 4 gives
    (2 (1 - 1/3)^2 + 2 (2/3)^2) / 4 = 4/9; 1 of 5 gives (1 + 4 (1/4)^2) / 5 = 1/4; none or all, 0.
    The resampled band's centre agrees with it (the same quantity drawn at random)."""
    def trial(caught: list[bool]) -> dict:
        n = len(caught)
        return {"real": {"fitness": {"predator": 3.0, "prey": 5.0}, "caught": False},
                "sim": {"fitness": {"predator": {"mean": 3.0, "all": [3.0] * n},
                                    "prey": {"mean": 5.0, "all": [5.0] * n}},
                        "catch_rate": sum(caught) / n, "caught": caught}}
    sets = [trial([True, True, False, False]), trial([True, False, False, False, False]), trial([False] * 6),
            trial([True] * 3)]
    null = set_figures(sets, resamples=4000)["sim_null"]["catch_brier"]
    assert null["expected"] == pytest.approx((4 / 9 + 1 / 4 + 0 + 0) / 4, abs=1e-4)
    lo, hi = null["band95"]
    assert lo < null["expected"] < hi


def _trial_of(caught: list[bool], bench_caught: bool) -> dict:
    n = len(caught)
    return {"real": {"fitness": {"predator": 3.0, "prey": 5.0}, "caught": bench_caught},
            "sim": {"fitness": {"predator": {"mean": 3.0, "all": [3.0] * n}, "prey": {"mean": 5.0, "all": [5.0] * n}},
                    "catch_rate": sum(caught) / n, "caught": caught}}


def _exact_change(before: list[dict], after: list[dict]) -> tuple[float, float, float]:
    """The Brier change's null by brute force, written apart from the code under test: every bench
    outcome of every trial of both rounds enumerated. A trial's bench run is one of its n contests
    at random, forecast by the other n - 1; its squared error and probability are summed over each
    contest left out. Returns (mean change, P(change >= observed), P(change <= 0))."""
    import itertools

    def outcomes(trial: dict) -> list[tuple[float, float]]:  # (squared error, probability) per left-out contest
        flags = trial["sim"]["caught"]
        n = len(flags)
        res = []
        for j in range(n):
            rest = [f for i, f in enumerate(flags) if i != j]
            res.append(((sum(rest) / (n - 1) - float(flags[j])) ** 2, 1.0 / n))
        return res

    def distribution(trials: list[dict]) -> list[tuple[float, float]]:
        dist = []
        for combo in itertools.product(*(outcomes(t) for t in trials)):
            dist.append((sum(e for e, _ in combo) / len(trials), float(np.prod([p for _, p in combo]))))
        return dist

    def brier(trials: list[dict]) -> float:
        return sum((t["sim"]["catch_rate"] - float(t["real"]["caught"])) ** 2 for t in trials) / len(trials)

    observed = brier(after) - brier(before)
    mean = ge = le = 0.0
    for b, pb in distribution(before):
        for a, pa in distribution(after):
            mean += (a - b) * pb * pa
            ge += pb * pa * (a - b >= observed - 1e-9)
            le += pb * pa * (a - b <= 1e-9)
    return mean, ge, le


def test_the_brier_scores_change_against_an_exactly_right_simulations() -> None:
    """`brier_change`: the round-to-round change of a set's Brier score, and how it would move if the
    simulation were exact. Truth: brute-force enumeration of every left-out contest of every trial
    (`_exact_change`, which shares no code with the resampling). Point forecasts (all or no contests
    caught) give a point null: an exact simulation cannot rise, and any rise has p 0."""
    from bench.gap_stats import brier_change

    # round 1's champions decide every contest, round 2's are near coin tosses: an exact simulation rises
    before = [_trial_of([False] * 5, False), _trial_of([True] * 5, True),
              _trial_of([True, False, False, False, False], False)]
    after = [_trial_of([True, True, False, False], True), _trial_of([True, False, True, False, False], False),
             _trial_of([True, True, True, False], True), _trial_of([False, False, True, True, False], True)]
    got = brier_change(before, after, resamples=40000, seed=3)
    mean, ge, le = _exact_change(before, after)
    assert got["expected"] == pytest.approx(mean, abs=1e-4)
    assert got["p"] == pytest.approx(ge, abs=0.01)
    assert got["exact_no_rise"] == pytest.approx(le, abs=0.01)
    assert 0.05 < le < 0.5 and got["observed"] > 0  # the raw goal fails often even for an exact simulation
    lo, hi = got["band95"]
    assert lo < got["expected"] < hi

    # decided contests: the null is a point at 0
    sure = [_trial_of([False] * 4, False), _trial_of([True] * 4, True)]
    assert brier_change(sure, sure)["band95"] == [0.0, 0.0]
    assert brier_change(sure, sure)["exact_no_rise"] == 1.0
    worse = [_trial_of([False] * 4, True), _trial_of([True] * 4, True)]  # the bench catches where no contest did
    got = brier_change(sure, worse)
    assert got["observed"] == 0.5 and got["p"] == 0.0 and got["expected"] == 0.0
    # an improvement is no rise: p 1
    assert brier_change(worse, sure)["p"] == 1.0
    # without listed contests there is no null
    assert brier_change([_score((1.0, 1.0), (1.0, 1.0), False, 0.0)], sure) is None


def test_how_often_an_exact_simulation_meets_the_brier_goal() -> None:
    """`sim_null.catch_brier.goal.exact_share`. Truth by hand: four trials, each 1 catch in 5
    contests. A left-out catch (chance 1/5) is forecast 0 and misses by 1; a left-out miss is
    forecast 1/4 and misses by 1/16 squared. The mean of four is at most 0.15 only with no
    left-out catch: 0.8^4 = 0.4096. One catch in 2 contests misses by 1 either way: never."""
    rare = [_trial_of([True, False, False, False, False], False)] * 4
    goal = set_figures(rare, resamples=8000)["sim_null"]["catch_brier"]["goal"]
    assert goal["at_most"] == 0.15 and goal["exact_share"] == pytest.approx(0.8 ** 4, abs=0.03)
    even = [_trial_of([True, False], False)] * 4
    assert set_figures(even)["sim_null"]["catch_brier"]["goal"]["exact_share"] == 0.0
