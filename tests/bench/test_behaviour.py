"""Behaviour descriptors of a trial (`bench.score.descriptors`) and their means over a set
(`bench.gap_stats.set_figures`' `behaviour`). Truth: plane geometry worked by hand (a square
outline's distance to the walls, rotated and not) and means of given numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.gap_stats import set_figures
from bench.score import AT_WALL_CM, descriptors, outline_wall_gap

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)

SQUARE = np.array([[10.0, 10.0], [-10.0, 10.0], [-10.0, -10.0], [10.0, -10.0]])  # half-side 10 cm
ARENA = (300.0, 200.0)


def test_the_outlines_distance_to_the_walls() -> None:
    """A square of half-side 10: its side is x - 10 from the west wall; turned 45 deg its corner
    reaches 10 sqrt 2 from the centre; in a corner the nearer wall counts; past a wall it is negative."""
    xy = np.array([[11.0, 100.0], [20.0, 100.0], [20.0, 100.0], [289.5, 195.0], [8.0, 100.0]])
    yaw = np.array([0.0, 0.0, 45.0, 0.0, 0.0])
    gap = outline_wall_gap(xy, yaw, SQUARE, ARENA)
    assert gap == pytest.approx([1.0, 10.0, 20.0 - 10.0 * math.sqrt(2.0), -5.0, -2.0])


def test_the_share_of_a_run_touching_a_wall() -> None:
    """Half the samples 1 cm from the west wall (touching, within AT_WALL_CM), half in the middle: 0.5;
    the centre-based near_wall of the same run counts only centres within 15 cm (all of the first half)."""
    n = 40
    xy = np.array([[11.0, 100.0]] * (n // 2) + [[150.0, 100.0]] * (n // 2))
    t = 0.1 * np.arange(n)
    d = descriptors(t, xy, np.zeros(n), ARENA, SQUARE)
    assert AT_WALL_CM >= 1.0
    assert d.at_wall == pytest.approx(0.5) and d.near_wall == pytest.approx(0.5)
    off = descriptors(t, xy + [[3.0, 0.0]], np.zeros(n), ARENA, SQUARE)  # 4 cm off the wall: near, not touching
    assert off.at_wall == 0.0 and off.near_wall == pytest.approx(0.5)
    assert "at_wall" not in descriptors(t, xy, np.zeros(n), ARENA).to_json()  # no outline, no descriptor


def test_a_sets_behaviour_means_and_their_difference() -> None:
    """Three trials: bench at_wall 0.8, 0.9, 1.0 against simulated 0.5, 0.5, 0.6: means 0.9 and 0.5333,
    difference +0.3667; with every trial the same difference the interval is a point."""
    def score(real: float, sim: float) -> dict:
        beh = {"real": {"at_wall": real, "near_wall": 0.0}, "sim": {"at_wall": sim, "near_wall": 0.0}}
        return {"real": {"fitness": {"predator": 1.0, "prey": 1.0}, "caught": False},
                "sim": {"fitness": {"predator": {"mean": 1.0}, "prey": {"mean": 1.0}}, "catch_rate": 0.0},
                "behaviour": {"pred": beh, "prey": beh}}
    f = set_figures([score(0.8, 0.5), score(0.9, 0.5), score(1.0, 0.6)])
    w = f["behaviour"]["pred"]["at_wall"]
    assert w["bench"] == pytest.approx(0.9) and w["sim"] == pytest.approx(0.5333, abs=1e-4)
    assert w["difference"]["mean"] == pytest.approx(0.3667, abs=1e-4)
    lo, hi = w["difference"]["ci95"]
    assert 0.3 <= lo <= 0.3667 <= hi <= 0.4 + 1e-9
    same = set_figures([score(0.7, 0.2)] * 4)["behaviour"]["pred"]["at_wall"]["difference"]
    assert same["ci95"] == [0.5, 0.5]
    assert "mean_speed_cm_s" not in f["behaviour"]["pred"]  # only what every trial lists
    old = set_figures([{k: v for k, v in score(0.8, 0.5).items() if k != "behaviour"}])
    assert old["behaviour"] == {}


def test_a_set_that_touches_the_walls_more_on_the_bench_is_warned_of() -> None:
    """`bench.demo_report.walls_warnings`: a warning where the bench and simulated shares differ by at
    least 0.1 with an interval clear of 0; none for a small or an uncertain difference. Truth: the
    interval of a constant difference is that point; differences of +0.5 and -0.2 in turn (mean
    +0.15) have an interval across 0 over six trials, and the prey's +0.05 is too small."""
    from bench.demo_report import walls_warnings

    def score(real: float, sim: float) -> dict:
        beh = {"real": {"at_wall": real}, "sim": {"at_wall": sim}}
        return {"real": {"fitness": {"predator": 1.0, "prey": 1.0}, "caught": False},
                "sim": {"fitness": {"predator": {"mean": 1.0}, "prey": {"mean": 1.0}}, "catch_rate": 0.0},
                "behaviour": {"pred": beh, "prey": {"real": {"at_wall": 0.2}, "sim": {"at_wall": 0.15}}}}
    held = walls_warnings("perfect-round3", set_figures([score(0.85, 0.5)] * 6))
    assert len(held) == 1 and held[0].startswith("'perfect-round3' pred touches a wall 0.85 of the time on the bench")
    assert "+0.35" in held[0]
    mixed = set_figures([score(1.0, 0.5), score(0.3, 0.5)] * 3)
    assert mixed["behaviour"]["pred"]["at_wall"]["difference"]["mean"] == pytest.approx(0.15)
    assert walls_warnings("fitted", mixed) == []
