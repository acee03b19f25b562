"""A bench catch is what ends a simulated contest: the simulator's collision solids touching, and
those solids are the robots' outlines to within a few millimetres."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from bench.score import _shapes_gap, catch_shapes, real_contest
from sim.config import ContestConfig
from sim.envelope import thesis_preset
from sim.genome.xmlio import read_genome
from sim.world.engine import run_contests
from sim.world.mjcf import HULL_ROUNDING_CM

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)

DATA = Path(__file__).resolve().parent.parent / "data"
GENOMES = [read_genome(DATA / f"standard-{s}-20.xml") for s in ("predator", "prey")]


@pytest.fixture(scope="module")
def caught() -> list:
    env = thesis_preset()
    res = run_contests([(GENOMES[0], GENOMES[1])] * 12, ContestConfig(steps=600), (env, env), list(range(12)))
    out = [r for r in res if r.caught]
    assert len(out) >= 6
    return out


def _gap(p: np.ndarray, shapes: list[list[np.ndarray]]) -> float:
    a = np.array([p[0, 0], p[0, 1], math.radians(p[0, 2])])
    b = np.array([p[1, 0], p[1, 1], math.radians(p[1, 2])])
    return _shapes_gap(a, shapes[0], b, shapes[1])


def test_simulated_catches_are_contacts_of_the_sim_shapes_and_of_the_outlines(caught: list) -> None:
    sim = [catch_shapes(g, "sim") for g in GENOMES]
    outline = [catch_shapes(g, "outline") for g in GENOMES]
    at_catch = [_gap(r.poses[-1], sim) for r in caught]
    assert max(at_catch) <= 0.05, at_catch
    assert all(_gap(r.poses[-2], sim) > 0 for r in caught if r.catch_time_s > 0.2)  # not touching before
    # the solids are the outlines grown by the rounding: the bricks' hulls meet within a few mm
    # (the 8 axis-aligned slabs of earlier versions met with the outlines up to 4.4 cm apart)
    gaps = [_gap(r.poses[-1], outline) for r in caught]
    assert max(gaps) <= 2 * HULL_ROUNDING_CM + 0.1, gaps


class _Tracks:
    """A simulated contest's poses in place of tracked ones (interpolated, yaw unwrapped)."""

    def __init__(self, res, t0: float):
        self.t = t0 + res.t_s
        self.t0, self.res = t0, res
        self.end = float(res.t_s[-1])

    def at(self, name: str, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        j = ("pred", "prey").index(name)
        rel = np.asarray(t) - self.t0
        p = self.res.poses[:, j]
        yaw = np.unwrap(np.radians(p[:, 2]))
        x = np.stack([np.interp(rel, self.res.t_s, p[:, 0]), np.interp(rel, self.res.t_s, p[:, 1]),
                      np.interp(rel, self.res.t_s, yaw), np.zeros_like(rel), np.zeros_like(rel)], -1)
        return x, np.zeros_like(x)


def test_scoring_a_simulated_contests_own_paths_finds_its_catch_and_fitness(caught: list) -> None:
    shapes = {n: catch_shapes(g, "sim") for n, g in zip(("pred", "prey"), GENOMES, strict=True)}
    for res in caught[:4]:
        rec = SimpleNamespace(meta={"trial": {"run_t": 100.0, "stop_t": 160.0}}, frame_t=np.zeros(0),
                              path=Path("rec"), robots={})
        real = real_contest(rec, _Tracks(res, 100.0), 0.1, 600, "final", shapes)  # type: ignore[arg-type]
        assert real.catch_time_s is not None
        # within a control step: the touch is tested every 20 ms with a 1 cm tolerance, on the
        # path's 0.1 s samples interpolated
        assert abs(real.catch_time_s - res.catch_time_s) <= 0.1, (real.catch_time_s, res.catch_time_s)
        assert real.fitness.caught and real.fitness.predator == pytest.approx(res.fitness.predator, abs=0.15)
    # the outline test finds the same catches, within a control step: its 1 cm tolerance is more
    # than the solids' rounding, so it may fire a little before they meet
    outline = {n: catch_shapes(g, "outline") for n, g in zip(("pred", "prey"), GENOMES, strict=True)}
    for res in caught:
        rec = SimpleNamespace(meta={"trial": {"run_t": 0.0, "stop_t": 60.0}}, frame_t=np.zeros(0), path=Path("rec"),
                              robots={})
        real = real_contest(rec, _Tracks(res, 0.0), 0.1, 600, "final", outline)  # type: ignore[arg-type]
        assert real.catch_time_s is not None and abs(real.catch_time_s - res.catch_time_s) <= 0.1


def test_an_unknown_catch_shape_is_refused() -> None:
    with pytest.raises(ValueError, match="catch shape"):
        catch_shapes(GENOMES[0], "circle")


def test_the_speeds_are_taken_at_the_trials_charge_when_calibration_measured_a_drift() -> None:
    """`at_charge`, by its definition: with `fit.motor_speed_drift` significant (-2 % a minute,
    the speeds' medians at 6 minutes of uptime), a trial whose middle frame is 11 minutes into
    the pred board's uptime and 1 minute into the prey's gets every speed interval times
    1 - 0.02 * 5 = 0.9 and 1 + 0.02 * 5 = 1.1; without the fit, or not significant, the
    envelope is unchanged. The recording stand-in gives only what the function reads."""
    import dataclasses
    from types import SimpleNamespace

    import numpy as np

    from bench.score import at_charge
    from calibration.clock import BoardClock
    from sim.envelope import Interval, thesis_preset

    clocks = {"pred": BoardClock(offset_s=1000.0), "prey": BoardClock(offset_s=1600.0)}
    rec = SimpleNamespace(frame_t=np.array([1630.0, 1690.0]), robots={"pred": None, "prey": None},
                          board_clock=lambda r: clocks[r])
    drift = {"per_min": -0.02, "se_per_min": 0.001, "significant": True, "ref_uptime_min": 6.0}
    env = dataclasses.replace(thesis_preset(), fit={"motor_speed_drift": drift})
    for robot, factor in (("pred", 0.9), ("prey", 1.1)):
        got, f = at_charge(env, rec, robot)  # type: ignore[arg-type]
        assert f == pytest.approx(factor)
        for w in ("left", "right"):
            for c, iv in env.motor_speed_cm_s[w].items():
                new = got.motor_speed_cm_s[w][c]
                assert (new.estimate, new.low, new.high) == pytest.approx((iv.estimate * factor, iv.low * factor,
                                                                           iv.high * factor))
    # the charge known, an envelope's common speed factor (which spans the session's) is not drawn too
    scaled = dataclasses.replace(env, motor_speed_scale=Interval(1.0, 0.8, 1.2))
    got, f = at_charge(scaled, rec, "pred")  # type: ignore[arg-type]
    assert f == pytest.approx(0.9) and got.motor_speed_scale is None
    assert got.motor_speed_cm_s == at_charge(env, rec, "pred")[0].motor_speed_cm_s  # type: ignore[arg-type]
    quiet = dataclasses.replace(env, fit={"motor_speed_drift": dict(drift, significant=False)})
    assert at_charge(quiet, rec, "pred") == (quiet, None)  # type: ignore[arg-type]
    assert at_charge(thesis_preset(), rec, "pred")[1] is None  # type: ignore[arg-type]
