"""The calibration scripts' schedules and where they put the robots.

Truth: the thesis's own numbers (Table 3.1's slowforward of 20 cm/s, the chassis's 11 cm wheel
base: ../shared/spec/thesis-facts.md) and the shipped thesis-like profile's timing, none of
them computed by the code under test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.demo import PLACEMENTS
from bench.lab import LabRobot, robot_spec
from bench.realities import read_reality
from calibration.protocols import FACING, PROTOCOLS, ROBOT_GAP_CM, SF, SR, ST, duration
from calibration.synth import protocol_scene
from sim.genome.xmlio import read_genome
from tests.conftest import DATA

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)

THESIS_SLOW_CM_S = 20.0  # Table 3.1
WHEEL_BASE_CM = 11.0  # the chassis: wheels at y = +-5.5


def test_ir_robot_turns_a_whole_turn_each_way_in_steps_each_ending_at_rest() -> None:
    """On the thesis's wheels each step turns 2 * 20 * t / 11 rad: small enough that a sensor
    cannot step over the other robot (it spans about 35 degrees at the gap), a whole turn or
    more each way, and every pause outlasts the thesis-like profile's dead time plus its IR
    delay and refresh, so the readings at rest show the robot where it stands."""
    s = PROTOCOLS["ir-robot"]()
    assert s[0][1:] == (ST, ST) and s[-1][1:] == (ST, ST)
    reality = read_reality("thesis-like")
    settle = reality.actuation_latency_s.estimate + reality.ir_delay_s.estimate + reality.ir_refresh_s.estimate
    turned = {(SF, SR): 0.0, (SR, SF): 0.0}
    for k, (dur, left, right) in enumerate(s):
        if (left, right) == (ST, ST):
            continue
        step = math.degrees(2 * THESIS_SLOW_CM_S * dur / WHEEL_BASE_CM)
        assert step <= 45.0, (k, step)
        turned[(left, right)] += step
        assert s[k + 1][1:] == (ST, ST) and s[k + 1][0] >= settle, s[k + 1]
    assert min(turned.values()) >= 360.0, turned
    assert duration(s) < 20.0


def test_ir_robot_places_the_robots_facing_each_other_clear_of_each_other() -> None:
    """The demo's and the synthetic recording's placements: the two robots face each other,
    their origins ROBOT_GAP_CM apart, and two of the standard bodies turning on the spot (each
    sweeping its outline's largest radius) do not touch."""
    assert {"ir-robot"} == FACING
    for starts in (PLACEMENTS["ir-robot"],
                   {r.spec.name: r.start for r in protocol_scene(read_reality("thesis-like"), "ir-robot",
                                                                 robots=("pred", "prey")).robots}):
        (x1, y1, a1), (x2, y2, a2) = starts["pred"], starts["prey"]
        assert math.hypot(x2 - x1, y2 - y1) == ROBOT_GAP_CM
        toward = math.degrees(math.atan2(y2 - y1, x2 - x1))
        assert abs((a1 - toward + 180) % 360 - 180) < 1e-9 and abs((a2 - toward) % 360 - 180) < 1e-9
    radii = []
    for name, f in (("pred", "standard-predator-20.xml"), ("prey", "standard-prey-20.xml")):
        spec = robot_spec(name, LabRobot(marker_id=10, marker_offset_cm=(-2.0, 0.0)), read_genome(DATA / f))
        radii.append(float(np.max(np.hypot(*np.asarray(spec.footprint_cm).T))))
    assert sum(radii) < ROBOT_GAP_CM - 5.0, radii
