"""Plane geometry: marker corner conventions, pose round trips, ray casts, contacts."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from calibration.geometry import (
    brush_touching,
    marker_corners,
    marker_from_robot,
    marker_pose,
    raycast,
    raycast_hit,
    robot_from_marker,
    wrap,
)
from calibration.recording import SensorMount
from calibration.synth import _as_recording, default_robot, protocol_scene
from tests.calibration.synthetic import truth

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)

coord = st.floats(-500, 500, allow_nan=False)
angle = st.floats(-720, 720, allow_nan=False)


@given(coord, coord, st.floats(1, 50), angle)
def test_marker_pose_recovers_centre_and_axis(x: float, y: float, size: float, yaw: float) -> None:
    c, a = marker_pose(marker_corners((x, y), size, yaw))
    assert np.allclose(c, [x, y], atol=1e-9)
    assert abs(float(wrap(a - math.radians(yaw)))) < 1e-9


def test_marker_corners_follow_opencv_order_seen_from_above() -> None:
    # yaw 90: top edge faces +y, so the first two corners (top-left, top-right) have the larger y,
    # and top-right lies at larger x (the right edge is clockwise from the top edge)
    c = marker_corners((0, 0), 2, 90)
    assert np.allclose(c, [[-1, 1], [1, 1], [1, -1], [-1, -1]])


@given(coord, coord, angle, st.floats(-10, 10), st.floats(-10, 10), angle)
def test_robot_pose_round_trips_through_its_marker(
    x: float, y: float, yaw: float, ox: float, oy: float, myaw: float
) -> None:
    from dataclasses import replace

    spec = replace(default_robot(), marker_offset_cm=(ox, oy), marker_yaw_deg=myaw)
    pose = np.array([x, y, math.radians(yaw)])
    c, a = marker_from_robot(spec, pose)
    back = robot_from_marker(spec, c, np.array(a))
    assert np.allclose(back[:2], pose[:2], atol=1e-7)
    assert abs(float(wrap(back[2] - pose[2]))) < 1e-9


def test_raycast_distances_to_walls() -> None:
    walls = np.array([[0, 0, 100, 0], [100, 0, 100, 50], [100, 50, 0, 50], [0, 50, 0, 0]], float)
    org = np.array([[10.0, 10.0], [10.0, 10.0], [50.0, 25.0]])
    d = np.array([[1.0, 0.0], [0.0, 1.0], [math.cos(math.radians(45)), math.sin(math.radians(45))]])
    got = raycast(org, d, walls)
    assert np.allclose(got, [90.0, 40.0, 25 * math.sqrt(2)])
    # per-ray segment sets: a segment behind the origin is not hit
    per = np.array([[[0, -5, 0, 5]], [[20, 0, 20, 30]], [[0, 0, 1, 1]]], float)
    assert np.allclose(raycast(org, d, per), [np.inf, np.inf, np.inf])


@given(st.floats(-85, 85), st.floats(5, 60))
def test_raycast_hit_gives_the_angle_of_incidence(theta: float, dist: float) -> None:
    """Analytic: a ray leaving `dist` cm from a wall at `theta` degrees to the wall's normal meets
    it after dist / cos(theta), at incidence cos(theta), whichever way the segment is drawn."""
    for seg in ([[100.0, -1e4, 100.0, 1e4]], [[100.0, 1e4, 100.0, -1e4]]):
        org = np.array([[100.0 - dist, 0.0]])
        d = np.array([[math.cos(math.radians(theta)), math.sin(math.radians(theta))]])
        t, cos_i = raycast_hit(org, d, np.array(seg))
        assert t[0] == pytest.approx(dist / math.cos(math.radians(theta)), rel=1e-9)
        assert cos_i[0] == pytest.approx(math.cos(math.radians(theta)), abs=1e-9)
    t, cos_i = raycast_hit(np.array([[0.0, 0.0]]), np.array([[-1.0, 0.0]]), np.array([[100.0, -1.0, 100.0, 1.0]]))
    assert t[0] == np.inf and np.isnan(cos_i[0])


def test_brush_touches_a_wall_within_its_length_only() -> None:
    scene = protocol_scene(truth(), "bump")
    rec = _as_recording(scene)
    s = SensorMount("Brush1", "brush", (8.0, 0.0), 0.0, 20.0)
    w = rec.arena_cm[0]
    poses = np.array([[w - 8 - 19.0, 100.0, 0.0], [w - 8 - 21.0, 100.0, 0.0], [w - 8 - 19.0, 100.0, math.pi / 2]])
    assert brush_touching(rec, "pred", s, {"pred": poses}).tolist() == [True, False, False]
