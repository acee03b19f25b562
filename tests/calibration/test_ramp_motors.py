"""Acceleration-limited wheels: the envelope holds the ramp where it explains the transients better
than the lag, and the lag where the lag does.

Truth: the profile the synthetic recording's robot obeys (`calibration.synth`: each wheel's speed
moves toward its command, after the dead time, by the lag's step clipped to the acceleration
limit, integrated at the camera's frames). The fits judge the transients in closed form (a ramp
`min(|b - a|, A t)`, a lag `1 - exp(-t / tau)`), so the two share the model's definition but no
code. The same question on a world built differently (bench/twin/independent.py's ramp) is asked
in tests/bench/test_independent_reality.py."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import pytest

from bench.realities import read_reality
from calibration.calibrate import calibrate
from calibration.synth import protocol_scene, write_synthetic
from sim.envelope import Interval

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)


def _calibrated(real, tmp_path: Path):  # type: ignore[no-untyped-def]
    scene = protocol_scene(real, "motor-steps", robots=("pred",), seed=11)
    write_synthetic(scene, tmp_path / "rec")
    return calibrate([str(tmp_path / "rec")], allow_prior=True)


def test_a_ramp_is_held_as_the_acceleration_limit_with_its_dead_time(tmp_path: Path) -> None:
    """Wheels that ramp at 150 cm/s^2 after 0.12 s and have no lag: the envelope holds the ramp
    (within 10 %), no lag, and the ramp's dead time (within 33 ms, the goal); the note says so."""
    real = replace(read_reality("thesis-like"), actuation_time_constant_s=None,
                   actuation_accel_cm_s2=Interval.fixed(150.0))
    cal = _calibrated(real, tmp_path)
    env = cal.envelope
    assert cal.actuation is not None and cal.actuation.ramp, cal.actuation.shapes
    assert env.actuation_accel_cm_s2 is not None and env.actuation_time_constant_s is None
    assert env.actuation_accel_cm_s2.estimate == pytest.approx(150.0, rel=0.1)
    assert env.actuation_accel_cm_s2.low <= 150.0 <= env.actuation_accel_cm_s2.high
    assert abs(env.actuation_latency_s.estimate - 0.12) < 0.033, env.actuation_latency_s
    assert env.fit["motor_accel_cm_s2"] == env.actuation_accel_cm_s2.estimate
    assert any(n.startswith("actuation: acceleration-limited motors") and "the envelope holds the ramp" in n
               for n in env.fit["notes"])


def test_a_lag_is_held_as_the_lag_without_an_acceleration_limit(tmp_path: Path) -> None:
    """The thesis-like profile's wheels (0.12 s dead time, 0.04 s lag, no limit): the envelope holds
    a lag and no acceleration limit, and says nothing of a ramp; a prior's limit does not carry over."""
    real = read_reality("thesis-like")
    assert real.actuation_accel_cm_s2 is None and real.lag_s > 0
    scene = protocol_scene(real, "motor-steps", robots=("pred",), seed=11)
    write_synthetic(scene, tmp_path / "rec")
    prior = replace(real, actuation_accel_cm_s2=Interval.fixed(80.0))
    cal = calibrate([str(tmp_path / "rec")], prior=prior, allow_prior=True)
    env = cal.envelope
    assert cal.actuation is not None and not cal.actuation.ramp, cal.actuation.shapes
    assert env.actuation_accel_cm_s2 is None and math.isinf(env.accel_cm_s2)
    assert env.actuation_time_constant_s is not None
    assert not any("acceleration-limited" in n for n in env.fit["notes"])


def test_the_commanded_speeds_of_limited_wheels_solve_their_equation() -> None:
    """`commanded` for an acceleration limit (what the replay check and the report drive with) is
    closed form, segment by segment. Truth: a fine Euler integration (0.1 ms) of the wheels'
    equation dv/dt = clip((u - v) / tau, -A, A), u the command in force after the dead time,
    over 60 random commands held 0.05-0.8 s each (mostly too short for the wheels to arrive)."""
    import numpy as np

    from calibration.fit_motion import _limited

    rng = np.random.default_rng(1)
    starts = np.cumsum(rng.uniform(0.05, 0.8, 60))
    speeds = np.array([-33.0, -20.0, 0.0, 20.0, 33.0])
    lut_l, lut_r = rng.choice(speeds, 60), rng.choice(speeds, 60)
    t = np.sort(rng.uniform(0, starts[-1] + 1, 500))
    dt, dead = 1e-4, 0.12
    grid = np.arange(0, starts[-1] + 1.1, dt)
    for tau, accel in ((0.0, 150.0), (0.04, 150.0), (0.1, 400.0)):
        left, right = _limited(starts, lut_l, lut_r, t, dead, tau, accel)
        for lut, got in ((lut_l, left), (lut_r, right)):
            u = lut[np.clip(np.searchsorted(starts + dead, grid, side="right") - 1, 0, 59)]
            v = np.empty(len(grid))
            cur = float(lut[0])
            for i, target in enumerate(u.tolist()):
                gap = target - cur
                rate = gap / tau if tau > 0 else math.copysign(math.inf, gap) if gap else 0.0
                step = max(-accel, min(accel, rate)) * dt
                cur = target if abs(step) >= abs(gap) else cur + step
                v[i] = cur
            assert np.abs(np.interp(t, grid, v) - got).max() < 0.05, (tau, accel)
        assert np.ptp(left) > 40  # the wheels did move between the speeds


@pytest.mark.parametrize(("lag_rms", "t", "changes", "ramp"), [
    (11.0, 0.0, 5, True),  # the lag's residual 10 % above the ramp's: the ramp, whatever the count
    (10.2, 6.0, 200, True),  # 2 % above, but the ramp better change by change over many changes
    (10.2, 2.0, 200, False),  # 2 % above and within chance
    (10.2, 6.0, 10, False),  # too few changes to judge change by change
    (9.9, 6.0, 200, False),  # the lag's pooled residual the lower: the lag
])
def test_the_ramp_is_held_on_a_clear_residual_or_a_clear_paired_win(lag_rms: float, t: float, changes: int,
                                                                     ramp: bool) -> None:
    """`LatencyFit.ramp`'s rule as docs/calibration.md states it (the ramp's residual 10.0 cm/s)."""
    import numpy as np

    from calibration.fit_motion import LatencyFit, TransientShape

    shapes = {"lag": TransientShape("lag", 0.15, 0.1, lag_rms), "ramp": TransientShape("ramp", 0.12, 150.0, 10.0)}
    fit = LatencyFit(np.zeros(1), np.zeros(1), 0.15, [0.15] * changes, 0.1, shapes, 0.12, [0.12] * changes, t)
    assert fit.ramp is ramp and (fit.accel_cm_s2 == 150.0) is ramp


def test_the_dead_times_interval_spans_the_runs_own_dead_times_when_there_are_enough(tmp_path: Path) -> None:
    """Six robot runs (two recordings of three robots, 20 s of the motor-steps script each, 14
    changes a run) of wheels that ramp after 0.12 s: each run's own dead time is within 15 ms of
    the truth, and the interval spans those (p10-p90 and the margin), not the single changes'
    estimates, which scatter more; a simulated trial draws one dead time for all its changes.
    Truth: the profile the synthetic robots obey (`calibration.synth`)."""
    import numpy as np

    real = replace(read_reality("thesis-like"), actuation_time_constant_s=None,
                   actuation_accel_cm_s2=Interval.fixed(150.0))
    recs = []
    for seed in (21, 22):
        scene = replace(protocol_scene(real, "motor-steps", robots=("pred", "prey", "third"), seed=seed),
                        duration_s=20.0)
        write_synthetic(scene, tmp_path / f"rec{seed}")
        recs.append(str(tmp_path / f"rec{seed}"))
    cal = calibrate(recs, allow_prior=True)
    fit, env = cal.actuation, cal.envelope
    assert fit is not None and fit.ramp and len(fit.ramp_per_run) == 6
    assert env.fit["actuation_latency_spread"]["from"] == "runs"
    assert all(abs(d - 0.12) < 0.015 for d in fit.ramp_per_run), fit.ramp_per_run
    lo, hi = np.percentile(fit.ramp_per_run, [10, 90])
    pad = 0.05 * env.actuation_latency_s.estimate
    assert env.actuation_latency_s.low == pytest.approx(min(lo, env.actuation_latency_s.estimate) - pad, abs=1e-4)
    assert env.actuation_latency_s.high == pytest.approx(max(hi, env.actuation_latency_s.estimate) + pad, abs=1e-4)
    c_lo, c_hi = np.percentile(fit.ramp_per_change, [10, 90])
    assert c_hi - c_lo > hi - lo
