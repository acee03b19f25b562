"""The calibration report's stills: each is the video frame its track row names, annotated.

Truth: the same frames decoded by a separate sequential `VideoCapture.read` pass, then drawn with
`overlay.draw`; the stills skip the frames between with `grab` and decode only the picked ones,
so a miscount of frames there shows as a different image."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from calibration.overlay import draw, jpeg_frames, stills
from calibration.recording import read_recording
from calibration.synth import write_synthetic
from calibration.track import track_recording
from tests.calibration.synthetic import small_scene

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)


@pytest.fixture(scope="module")
def small(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("rec") / "small"
    write_synthetic(small_scene(), root)
    return root


def _decoded(video: Path) -> list[np.ndarray]:
    """Every frame of a video, by one sequential OpenCV read."""
    cap = cv2.VideoCapture(str(video))
    frames = []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        frames.append(img)
    cap.release()
    return frames


def test_stills_are_the_picked_frames_annotated(small: Path) -> None:
    rec = read_recording(small)
    tracks = track_recording(rec)
    got = stills(rec, tracks, count=3)
    assert len(got) == 3
    rows = np.linspace(0, len(tracks.frames) - 1, 5)[1:-1].astype(int).tolist()
    frames = _decoded(rec.video)
    for still, row in zip(got, rows, strict=True):
        want = draw(frames[int(tracks.frames[row])].copy(), rec, tracks, row)
        assert np.array_equal(still, want)
        # and not a neighbour's: the scene moves between frames
        other = draw(frames[int(tracks.frames[row]) + 1].copy(), rec, tracks, row)
        assert not np.array_equal(still, other)


def _mjpeg_of(frames: list[np.ndarray], path: Path) -> Path:
    with path.open("wb") as f:
        for img in frames:
            ok, buf = cv2.imencode(".jpg", img)
            assert ok
            f.write(buf.tobytes())
    return path


def test_a_motion_jpeg_stream_is_cut_into_its_images(tmp_path: Path) -> None:
    """Truth: the images written, each a flat grey of its own index's level, so a decoded image
    says which one it is; a stream cut short or not Motion-JPEG at all is refused (None)."""
    levels = [(7 * k) % 250 for k in range(40)]
    path = _mjpeg_of([np.full((48, 64, 3), v, np.uint8) for v in levels], tmp_path / "video.mjpeg")
    got = jpeg_frames(path, {0, 13, 39})
    assert got is not None and sorted(got) == [0, 13, 39]
    for k, data in got.items():
        img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE)
        assert abs(float(img.mean()) - levels[k]) < 1.5
    assert jpeg_frames(path, {40}) is None  # past the end
    cut = tmp_path / "cut.mjpeg"
    cut.write_bytes(path.read_bytes()[:-100])
    assert jpeg_frames(cut, {39}) is None and jpeg_frames(cut, {5}) is not None
    not_jpeg = tmp_path / "x.mjpeg"
    not_jpeg.write_bytes(b"\x00\x00\x00\x18ftypisom" + bytes(100))
    assert jpeg_frames(not_jpeg, {0}) is None


def test_stills_of_a_motion_jpeg_video_are_its_picked_frames(small: Path, tmp_path: Path) -> None:
    """The same recording's frames re-encoded as a Motion-JPEG stream: each still must be the
    picked frame (within JPEG's decoder differences), not its neighbour."""
    rec = read_recording(small)
    tracks = track_recording(rec)
    frames = _decoded(rec.video)
    rec.video = _mjpeg_of(frames, tmp_path / "video.mjpeg")
    got = stills(rec, tracks, count=3)
    rows = np.linspace(0, len(tracks.frames) - 1, 5)[1:-1].astype(int).tolist()
    assert len(got) == 3
    for still, row in zip(got, rows, strict=True):
        k = int(tracks.frames[row])
        err = [float(np.abs(still.astype(int) - draw(frames[j].copy(), rec, tracks, row).astype(int)).mean())
               for j in (k, k + 1)]
        assert err[0] < 2.0 and err[1] > err[0]
