"""A contest on the independent world in virtual time (bench.twin.virtual): the boards' programs,
the world's motion and the bench's catch test, on a virtual clock.

Truth: closed-form kinematics of the independent world's documented motor model (a dead time,
then each wheel ramping at its acceleration limit to the profile's speed; bench.twin.independent)
and the board protocol's timing (a program's first step at RUN, its motor words in effect at once
with no step cost), not the code under test. The catch distance is found with the bench's own
touch test (bench.score), which is the definition of a bench catch, by bisection over a pure
translation, and checked against a brute-force distance between points along the two outlines
(no code of the bench's); what is tested is when the world gets there."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from bench.realities import read_reality
from bench.score import TOUCH_CM, _shapes_gap, catch_shapes
from bench.twin.virtual import virtual_contest
from sim.controller import FASTFORWARD, STOP
from sim.envelope import Interval
from sim.genome.model import Controller, HiddenNode, OutputNode
from tests.sim.test_world import PRED, PREY, constant

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)

DEAD_S = 0.12  # the thesis-like profile's actuation latency
V = 33.0  # both wheels' fast-forward speed in the profile below (cm/s)
A = 150.0  # the independent world's acceleration limit (cm/s^2)
BASE_CM = 11.0  # the chassis's wheel base


def _reality():
    """The thesis-like profile with equal wheels and none of the world's random motor effects."""
    env = read_reality("thesis-like")
    speeds = {w: dict(d) for w, d in env.motor_speed_cm_s.items()}
    for w in speeds:
        speeds[w]["fastforward"] = Interval.fixed(V)
    unmodelled = {**env.unmodelled, "independent": {"slip": 0.0, "castor_deg_s_per_cm_s": 0.0, "droop_per_min": 0.0,
                                                    "accel_cm_s2": A}}
    return dataclasses.replace(env, motor_speed_cm_s=speeds, unmodelled=unmodelled)


def test_a_straight_run_at_a_still_prey_is_caught_when_the_ramped_wheels_get_there() -> None:
    """The predator drives straight at the prey standing ahead. Its program's first step runs at
    0 s; the world takes the words at its next step (10 ms) and moves them after the dead time,
    so the wheels start at 0.13 s, reach V after V / A, and have then lost V^2 / (2 A) = 3.63 cm:
    the distance s to the catch is covered at 0.13 + (s + V^2 / (2 A)) / V, and the catch is seen
    on the next 20 ms test."""
    pred, prey = constant(PRED, FASTFORWARD, FASTFORWARD), constant(PREY, STOP, STOP)
    starts = {"pred": (60.0, 140.0, 0.0), "prey": (200.0, 140.0, 0.0)}
    shapes = {"pred": catch_shapes(pred, "sim"), "prey": catch_shapes(prey, "sim")}
    b = np.array([starts["prey"][0], starts["prey"][1], 0.0])

    def gap(s: float) -> float:
        return _shapes_gap(np.array([starts["pred"][0] + s, starts["pred"][1], 0.0]), shapes["pred"], b, shapes["prey"])

    lo, hi = 0.0, 140.0
    assert gap(lo) > TOUCH_CM >= gap(hi)
    for _ in range(60):
        mid = (lo + hi) / 2
        lo, hi = (lo, mid) if gap(mid) <= TOUCH_CM else (mid, hi)
    # the same distance from the outlines alone, by brute force over points along their edges
    # (not the bench's separating-axis code): the smallest pairwise distance at the catch is TOUCH_CM
    pts = {n: _edge_points(shapes[n][0]) for n in shapes}
    prey_pts = pts["prey"] + b[:2]

    def brute(s: float) -> float:
        pred_pts = pts["pred"] + np.array([starts["pred"][0] + s, starts["pred"][1]])
        return float(np.sqrt(((pred_pts[:, None, :] - prey_pts[None, :, :]) ** 2).sum(-1)).min())

    assert brute(hi) == pytest.approx(TOUCH_CM, abs=0.05)
    t_star = DEAD_S + 0.01 + (hi + V * V / (2 * A)) / V
    r = virtual_contest(_reality(), {"pred": pred, "prey": prey}, starts, seed=3, duration_s=10.0)
    assert r.caught
    assert t_star - 0.005 <= r.catch_time_s <= t_star + 0.025, (r.catch_time_s, t_star)
    assert r.t_s[-1] == r.catch_time_s  # the trajectory ends at the catch, as a scored trial's
    assert np.allclose(r.poses[:, 0, 1], 140.0, atol=1e-9)  # equal wheels: straight along x
    assert np.allclose(r.poses[:, 1, :], r.poses[0, 1, :])  # the prey never moved
    assert r.predator > 10  # a catch after the first 2 s scores the predator's +10


def _edge_points(poly: np.ndarray, per_edge: int = 40) -> np.ndarray:
    """Points every 1/per_edge along each edge of a closed polygon (n, 2)."""
    u = np.arange(per_edge)[:, None] / per_edge
    nxt = np.roll(poly, -1, axis=0)
    return (poly[:, None, :] + u[None] * (nxt - poly)[:, None, :]).reshape(-1, 2)


def _hall_turner():
    """A predator whose left wheel drives while its Hall reads 1 (not moving) and stops otherwise."""
    inputs = PRED.controller.inputs
    hidden = (HiddenNode(name="h1", threshold=0.5, weights=tuple((i, 1.0 if i == "Hall" else 0.0) for i in inputs)),)
    outs = (OutputNode(name="left", lower=-2.0, upper=0.5, weights=(("h1", 1.0),)),  # h1 = 1: fast forward
            OutputNode(name="right", lower=-1.0, upper=2.0, weights=(("h1", 1.0),)))  # always stop
    return dataclasses.replace(PRED, controller=Controller(hidden=hidden, outputs=outs))


def test_a_placed_robot_reads_its_hall_as_still_at_the_start() -> None:
    """On the bench a robot stands at its start before the programs run, so its Hall (moved less
    than 1 cm in the last second) reads 1 at the first step, as the simulator's does. A program
    that drives its left wheel only while the Hall reads 1 therefore pivots at once: the wheel
    starts at 0.13 s and has gone A (0.3 - 0.13)^2 / 2 = 2.17 cm by 0.3 s, turning the robot by
    that over the wheel base (11.3 degrees, clockwise). A world that had no history before the
    start would read 0 for the first second and not move."""
    starts = {"pred": (100.0, 140.0, 0.0), "prey": (250.0, 140.0, 0.0)}
    r = virtual_contest(_reality(), {"pred": _hall_turner(), "prey": constant(PREY, STOP, STOP)}, starts,
                        seed=1, duration_s=1.0)
    at = {round(float(t), 2): r.poses[k, 0] for k, t in enumerate(r.t_s)}
    assert at[0.1][2] == pytest.approx(0.0, abs=1e-12)  # the dead time: nothing yet
    turned = -math.degrees(at[0.3][2])
    assert turned == pytest.approx(math.degrees(A * (0.3 - DEAD_S - 0.01) ** 2 / 2 / BASE_CM), abs=0.3)


@pytest.mark.parametrize("slide", [0.0, 1.0])
def test_the_wall_slide_measure_reads_the_independent_world_s_wall_slide(slide: float) -> None:
    """Truth: the independent world's `wall_slide`, the share of its wheels' motion along a wall
    that a pressed robot keeps, by that model's definition (bench.twin.independent, which shares
    no code with the measure). The standard pair plays two contests in virtual time (its prey
    drives along the walls); the slide measure (calibration.fit_walls.slide_samples) on the
    world's poses and the boards' commands, with the profile's speeds, must read it: each wall
    stretch's made / asked within 0.05 of `slide` times the free stretches' median (the world's
    speeds against the profile's table). `benchmarks/walls_known_slide.py` does this over 36
    contests of three pairs per world (1.00, 0.50 and 0.00 read for 1, 0.5 and 0)."""
    from bench.demo import contest_starts
    from bench.lab import LabRobot, robot_spec
    from calibration.fit_motion import speed_table
    from calibration.fit_walls import slide_samples
    from sim.genome.xmlio import read_genome
    from tests.conftest import DATA

    env = read_reality("thesis-like")
    env = dataclasses.replace(env, unmodelled={**env.unmodelled,
                                               "independent": {**env.unmodelled.get("independent", {}),
                                                               "wall_slide": slide}})
    genomes = {n: read_genome(DATA / f"standard-{s}-20.xml") for n, s in (("pred", "predator"), ("prey", "prey"))}
    samples = []
    for k in range(2):
        r = virtual_contest(env, genomes, contest_starts(k), seed=k, trace=True)
        assert r.trace is not None and r.trace["motors"].shape == (len(r.trace["t"]), 2, 2)
        for j, n in enumerate(("pred", "prey")):
            spec = robot_spec(n, LabRobot(marker_id=10 + j), genomes[n])
            samples += slide_samples(r.trace["t"], r.trace["motors"][:, j, 0], r.trace["motors"][:, j, 1],
                                     r.trace["t"], r.trace["poses"][:, j], footprint=np.array(spec.footprint_cm),
                                     arena_cm=(325.0, 280.0), wheel_base_cm=spec.wheel_base_cm,
                                     speeds=speed_table(env), latency_s=env.actuation_latency_s.estimate,
                                     other_xy=r.trace["poses"][:, 1 - j, :2])
    free = [s.made / s.asked for s in samples if s.place == "free"]
    wall = [s.made / s.asked for s in samples if s.place == "wall"]
    assert len(free) >= 1 and len(wall) >= 3, (len(free), len(wall))
    assert float(np.median(free)) == pytest.approx(1.0, abs=0.1)
    np.testing.assert_allclose(wall, slide * float(np.median(free)), atol=0.05)
