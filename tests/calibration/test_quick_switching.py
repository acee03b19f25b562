"""A contest controller's quick switching must not pull the actuation dead time to 0.

Truth: the thesis-like profile's dead time (0.12 s, with a 0.04 s lag) that the synthetic
recording's robot obeys (`calibration.synth`, which shares the fits' kinematics; what is tested
here is which command changes the fit may judge). The robot runs the motor-steps script, then
10 s of a new command every 0.1 s, as an evolved controller does. Judged as steps from steady
speeds, those changes once gave a dead time of 0.0 s (lag model; the wheels were still answering
the change before); on the independent world's contest recordings, 0.0 s where the scripts gave
0.15 s."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from bench.realities import read_reality
from calibration.calibrate import calibrate
from calibration.protocols import motor_steps
from calibration.synth import protocol_scene, write_synthetic

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)


def test_quick_switching_leaves_the_dead_time_where_the_steps_put_it(tmp_path: Path) -> None:
    real = read_reality("thesis-like")
    scene = protocol_scene(real, "motor-steps", robots=("pred",), seed=7)
    quick = [(0.1, a, b) for _ in range(25) for a, b in (
        ("fastforward", "fastreverse"), ("fastforward", "fastforward"), ("slowreverse", "slowforward"),
        ("fastreverse", "fastforward"))]
    robot = replace(scene.robots[0], schedule=motor_steps() + quick + [(1.0, "stop", "stop")])
    write_synthetic(replace(scene, robots=(robot,)), tmp_path / "rec")
    cal = calibrate([str(tmp_path / "rec")], allow_prior=True)
    dead = real.actuation_latency_s.estimate
    assert abs(cal.envelope.actuation_latency_s.estimate - dead) < 0.033, cal.envelope.actuation_latency_s
    assert abs(cal.actuation.shapes["lag"].latency_s - dead) < 0.033, cal.actuation.shapes
