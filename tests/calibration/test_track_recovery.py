"""Tracking keeps its markers on a hard camera: frames lost in bursts, uneven light, more blur.

Truth: OpenCV's own ArUco detector with its default parameters, run over every whole frame of
the same video (decoded as `VideoCapture.read` gives it); the tracker's windows, predictions and
recovery share nothing with it. The video is a synthetic render made harder here: runs of
2-7 frames cut out (the prediction then jumps), lighting falling to 45 % across the arena, and
a blur of 1.3 px on top of the camera's.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from calibration.recording import read_recording
from calibration.synth import SynthCamera, protocol_scene, write_synthetic
from calibration.track import TrackConfig, detect_video
from tests.calibration.synthetic import truth

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)


def harden(src: Path, dst: Path, seed: int = 1) -> None:
    rng = np.random.default_rng(seed)
    dst.mkdir()
    cap = cv2.VideoCapture(str(src / "video.mp4"))
    times = {int(a): float(b) for a, b in (line.split(",") for line in (src / "frames.csv").read_text().split()[1:])}
    w, h = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
    out = cv2.VideoWriter(str(dst / "video.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), 30, (w, h))  # type: ignore[attr-defined]
    yy, xx = np.mgrid[0:h, 0:w]
    light = (0.45 + 0.75 * (xx / w) * (0.6 + 0.4 * np.sin(yy / (h / 3.6))))[..., None]
    rows, k, i, drop = [], 0, -1, 0
    while True:
        ok, img = cap.read()
        if not ok:
            break
        i += 1
        if drop > 0:
            drop -= 1
            continue
        if rng.random() < 0.08:
            drop = int(rng.integers(2, 8))
        out.write(np.clip(cv2.GaussianBlur(img, (0, 0), 1.3) * light, 0, 255).astype(np.uint8))
        if i in times:
            rows.append(f"{k},{times[i]:.6f}\n")
        k += 1
    out.release()
    (dst / "frames.csv").write_text("frame,t\n" + "".join(rows))
    for name in ("recording.json", "telemetry.csv"):
        shutil.copy(src / name, dst / name)


@pytest.fixture(scope="module")
def hard(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("hard")
    scene = protocol_scene(truth(), "motor-steps", robots=("pred", "prey"), seed=5, camera=SynthCamera())
    write_synthetic(scene, root / "src")
    harden(root / "src", root / "hard")
    return root / "hard"


def opencv_sees(video: Path, marker_ids: set[int]) -> dict[int, set[int]]:
    det = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50),
                                  cv2.aruco.DetectorParameters())
    cap = cv2.VideoCapture(str(video))
    seen, k = {}, -1
    while True:
        ok, img = cap.read()
        if not ok:
            break
        k += 1
        _, ids, _ = det.detectMarkers(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY))
        seen[k] = (set() if ids is None else {int(v) for v in ids.ravel()}) & marker_ids
    return seen


def test_the_tracker_finds_99_percent_of_what_opencvs_full_frame_detector_finds(hard: Path) -> None:
    rec = read_recording(hard)
    det = detect_video(rec, TrackConfig())
    seen = opencv_sees(rec.video, {r.marker_id for r in rec.robots.values()})
    for name, spec in rec.robots.items():
        both = [c for k, c in zip(det.frames, det.corners[name], strict=True) if spec.marker_id in seen.get(k, ())]
        assert len(both) > 150, name  # the hard video still shows it often enough to count
        found = sum(c is not None for c in both) / len(both)
        assert found >= 0.99, (name, found, len(both))
    assert det.recovered_passes > 0  # the windows did miss, and the same frame recovered
