"""Fitness from hand-made trajectories gives the thesis tables' numbers."""

from __future__ import annotations

import numpy as np
import pytest

from sim.fitness import contest_fitness, second_marks

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)

T = np.round(np.arange(0, 60.01, 0.1), 10)  # 601 samples: 0 .. 60 s


def line(speed_cm_s, start, direction=(1.0, 0.0), t=T):
    return np.asarray(start) + np.outer(t * speed_cm_s, direction)


def test_second_marks_every_ten_control_steps():
    assert second_marks(T).tolist() == list(range(0, 601, 10))


def test_stationary_robots_no_catch():
    f = contest_fitness(T, line(0, (0, 0)), line(0, (100, 0)), None)
    assert f.predator == 0.0
    assert f.prey == pytest.approx(6.0)  # 60 uncaught seconds x 0.1


def test_chase_without_catch():
    # Predator closes in at 5 cm/s, prey stands still 400 cm away: 60 stalking seconds.
    f = contest_fitness(T, line(5, (0, 0)), line(0, (400, 0)), None)
    assert f.stalking_seconds == 60 and f.predator_moving_seconds == 60
    assert f.predator == pytest.approx(60 * 0.1 + 60 * 0.01)
    assert f.prey == pytest.approx(6.0)


def test_prey_flees_faster_than_predator():
    f = contest_fitness(T, line(5, (0, 0)), line(10, (50, 0)), None)
    assert f.stalking_seconds == 0 and f.avoiding_seconds == 60
    assert f.prey == pytest.approx(6.0 + 6.0 + 0.6)
    assert f.predator == pytest.approx(0.6)


def test_catch_after_and_within_two_seconds():
    t = T[T <= 10.0 + 1e-9]
    f = contest_fitness(t, line(10, (0, 0), t=t), line(0, (100, 0), t=t), 10.0)
    assert f.caught and f.seconds == 10
    assert f.predator == pytest.approx(10.0 + 10 * 0.1 + 10 * 0.01)
    assert f.prey == pytest.approx(1.0)
    t2 = T[T <= 1.5 + 1e-9]
    f2 = contest_fitness(t2, line(10, (0, 0), t=t2), line(0, (15, 0), t=t2), 1.5)
    assert f2.predator == pytest.approx(2.0 + 0.1 + 0.01)


def test_experiment_1_form():
    t = T[T <= 20.0 + 1e-9]
    f = contest_fitness(t, line(5, (0, 0), t=t), line(0, (100, 0), t=t), 20.0, form="exp1")
    assert f.predator == pytest.approx(10.0 + 20 * 0.1)
    assert f.prey == pytest.approx(0.5 * 20 * 0.1)
    t4 = T[T <= 4.0 + 1e-9]
    f4 = contest_fitness(t4, line(5, (0, 0), t=t4), line(0, (20, 0), t=t4), 4.0, form="exp1")
    assert f4.predator == pytest.approx(5.0 + 0.4)


def test_thresholds_are_strict():
    # Exactly 1 cm closer per second is not "more than 1 cm".
    f = contest_fitness(T, line(1.0, (0, 0)), line(0, (400, 0)), None)
    assert f.stalking_seconds == 0 and f.predator_moving_seconds == 60
    f = contest_fitness(T, line(0.5, (0, 0)), line(0, (400, 0)), None)
    assert f.predator_moving_seconds == 0


def test_bad_input():
    with pytest.raises(ValueError):
        contest_fitness(T, line(0, (0, 0)), line(0, (1, 0))[:-1], None)
    with pytest.raises(ValueError):
        contest_fitness(T, line(0, (0, 0)), line(0, (1, 0)), None, form="exp9")
