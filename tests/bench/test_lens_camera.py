"""The twin's independent lens camera (bench/twin/lens.py) and tracking through a real lens.

Truth: the poses the robots were rendered or placed at. The lens camera shares no code with
calibration.synth or calibration.geometry (it casts each pixel's ray through OpenCV's lens
model onto the floor and marker planes), so the tracker meets a camera it was not built from:
strong barrel distortion, a tilted and turned camera, exposure blur, vignetting and a light
gradient, sensor noise.
"""

from __future__ import annotations

import csv
import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from bench.lab import LabRobot, read_lab, robot_spec
from bench.twin.client import TwinProcess
from bench.twin.lens import LensCamera, LensSpec
from calibration.camera import estimate_camera
from calibration.geometry import marker_pose, robot_from_marker
from calibration.synth import arena_markers
from calibration.track import _detector
from tests.conftest import gapbench_cmd

ARENA = (325.0, 280.0)


def _wrap_deg(a: float) -> float:
    return (a + 180.0) % 360.0 - 180.0


def test_tracking_through_a_distorting_lens_recovers_the_rendered_poses() -> None:
    spec = LensSpec()
    markers = arena_markers(ARENA)
    robots = {
        "pred": robot_spec("pred", LabRobot(marker_id=10, marker_offset_cm=(-2.0, 0.0)), None),
        "prey": robot_spec("prey", LabRobot(marker_id=11, marker_offset_cm=(1.0, 1.5), marker_yaw_deg=30.0), None),
    }
    cam = LensCamera(spec, ARENA, markers, robots, "DICT_4X4_50")
    det = _detector("DICT_4X4_50")
    rng = np.random.default_rng(7)
    errs_cm, errs_deg, blind_cm = [], [], []
    for _ in range(8):
        truth = {n: np.array([rng.uniform(40, 285), rng.uniform(40, 240), rng.uniform(-math.pi, math.pi)])
                 for n in robots}
        img = cam.render([truth] * 3)
        corners, ids, _ = det.detectMarkers(img[:, :, 0])
        found = dict(zip(ids.ravel().tolist(), (c.reshape(4, 2) for c in corners), strict=True))
        floor = {i: c for i, c in found.items() if i < 10}
        assert len(floor) >= 4
        for dist, out in ((np.array(spec.dist), errs_cm), (np.zeros(5), blind_cm)):
            camera, _ = estimate_camera(spec.K, dist, markers, [floor])
            for name, r in robots.items():
                plane = camera.on_plane(found[r.marker_id], r.marker_height_cm).reshape(1, 4, 2)
                c, ang = marker_pose(plane)
                got = robot_from_marker(r, c, ang)[0]
                out.append(float(np.hypot(*(got[:2] - truth[name][:2]))))
                if out is errs_cm:
                    errs_deg.append(abs(_wrap_deg(math.degrees(got[2] - truth[name][2]))))
    assert max(errs_cm) < 0.5 and np.median(errs_cm) < 0.2, errs_cm
    assert max(errs_deg) < 1.5 and np.median(errs_deg) < 0.6, errs_deg
    assert np.median(blind_cm) > 2.0  # the lens matters: ignoring its distortion misplaces robots


def test_a_twin_with_the_lens_camera_records_and_tracks_placed_robots(tmp_path: Path) -> None:
    """End to end: twin (lens camera) -> MJPEG -> trial -> recording (the lab's K and dist) ->
    `gapbench track`; the robots stand where they were placed until their programs start."""
    placed = {"pred": (90.0, 80.0, 30.0), "prey": (240.0, 190.0, -120.0)}
    rec = tmp_path / "rec"
    with TwinProcess(reality="thesis-like", robots={"pred": None, "prey": None}, lab_out=tmp_path / "lab.toml",
                     extra_args=("--camera-model", "lens")) as twin:
        lab = read_lab(twin.lab)
        assert lab.dist == pytest.approx(list(LensSpec().dist))
        twin.place(placed)
        r = subprocess.run(
            gapbench_cmd() + ["trial", "--robot", f"pred={twin.ports['pred']}", "--robot", f"prey={twin.ports['prey']}",
                              "--camera", twin.camera, "--lab", str(twin.lab), "--script", "motor-steps",
                              "--duration", "3", "--out", str(rec), "--quiet"],
            capture_output=True, text=True, timeout=120,
        )
    assert r.returncode == 0, r.stderr
    run_t = json.loads((rec / "recording.json").read_text())["trial"]["run_t"]
    t = subprocess.run(gapbench_cmd() + ["track", str(rec), "--out", str(tmp_path / "t.csv"), "--quiet"],
                       capture_output=True, text=True, timeout=300)
    assert t.returncode == 0, t.stderr
    rows = list(csv.DictReader((tmp_path / "t.csv").open()))
    for name, (x, y, yaw) in placed.items():
        # the frames whose detection the filter used (a detection in a timestamp burst of a busy
        # host is not, and before the first used one the track has no pose: NaN)
        still = [row for row in rows if row["robot"] == name and row["used"] == "1" and float(row["t"]) < run_t]
        assert len(still) >= 10, name
        ex = [math.hypot(float(row["x_cm"]) - x, float(row["y_cm"]) - y) for row in still]
        ey = [abs(_wrap_deg(float(row["yaw_deg"]) - yaw)) for row in still]
        assert np.median(ex) < 0.6 and np.median(ey) < 1.5, (name, np.median(ex), np.median(ey))
