"""A controller set's figures over its trials: ratios of means, the catch's Brier score, bootstrap intervals."""

from __future__ import annotations

import numpy as np
import pytest

from bench.gap_stats import set_figures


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
