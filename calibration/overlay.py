"""Drawing what the tracker saw on the video: detections, the smoothed pose, the sensor beams."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from calibration.errors import RecordingError
from calibration.geometry import IR_CONE_HALF_ANGLE_DEG, beam_distances, sensor_rays, to_world
from calibration.recording import Recording
from calibration.track import Tracks

COLOURS = [(0, 200, 255), (255, 120, 0), (0, 220, 0), (200, 0, 200)]
BEAM_DRAW_CM = 100.0  # IR beams are drawn up to what they hit, at most this far
DRAW_Z_CM = 10.0


def _line(
    img: np.ndarray, tracks: Tracks, pts: np.ndarray, colour: tuple[int, int, int], closed: bool = False, thick: int = 1
) -> None:
    px = tracks.camera.project(np.concatenate([pts, np.full((len(pts), 1), DRAW_Z_CM)], axis=1))
    cv2.polylines(img, [np.round(px * 8).astype(np.int32)], closed, colour, thick, cv2.LINE_AA, shift=3)


def draw(img: np.ndarray, rec: Recording, tracks: Tracks, i: int) -> np.ndarray:
    """Annotate frame row i of the tracks (in place; returned for convenience)."""
    t = tracks.t[i]
    poses = {n: s.x[i : i + 1, :3] for n, s in tracks.smoothed.items()}
    for k, (name, spec) in enumerate(rec.robots.items()):
        colour = COLOURS[k % len(COLOURS)]
        z = tracks.measured[name][i]
        pose = tracks.smoothed[name].x[i]
        if np.isfinite(z).all():  # the detection: a small cross at the measured position
            px = tracks.camera.project(np.array([[z[0], z[1], 0.0]]))[0]
            cv2.drawMarker(img, (int(px[0]), int(px[1])), (255, 255, 255), cv2.MARKER_TILTED_CROSS, 10, 1)
        _line(img, tracks, to_world(pose, np.asarray(spec.footprint_cm)), colour, closed=True, thick=2)
        _line(img, tracks, to_world(pose, np.array([[0.0, 0.0], [12.0, 0.0]])), colour, thick=2)
        for s in spec.sensors:
            if s.type == "ir":
                d = beam_distances(rec, name, s, poses)[0]
                org, dirs = sensor_rays(s, pose[None, :3], IR_CONE_HALF_ANGLE_DEG)
                reach = min(float(d), BEAM_DRAW_CM) if math.isfinite(d) else BEAM_DRAW_CM
                for j in range(dirs.shape[1]):
                    _line(img, tracks, np.stack([org[0, j], org[0, j] + reach * dirs[0, j]]), (0, 0, 255))
            else:
                org, dirs = sensor_rays(s, pose[None, :3], 0.0)
                _line(img, tracks, np.stack([org[0, 0], org[0, 0] + s.length_cm * dirs[0, 0]]), (255, 255, 0), thick=2)
        label = f"{name} v={pose[3]:5.1f} cm/s w={math.degrees(pose[4]):6.1f} deg/s"
        cv2.putText(img, label, (10, 24 + 22 * k), cv2.FONT_HERSHEY_SIMPLEX, 0.6, colour, 2, cv2.LINE_AA)
    cv2.putText(
        img,
        f"t={t - tracks.t[0]:7.2f} s",
        (img.shape[1] - 170, 24),
        cv2.FONT_HERSHEY_SIMPLEX,
        0.6,
        (255, 255, 255),
        2,
        cv2.LINE_AA,
    )
    return img


def write_overlay(
    rec: Recording, tracks: Tracks, out: str | Path, progress: Callable[[int, int], None] | None = None
) -> None:
    """Re-read the video and write it annotated (frames without a timestamp are left out)."""
    cap = cv2.VideoCapture(str(rec.video))
    if not cap.isOpened():
        raise RecordingError(f"{rec.video}: OpenCV cannot open the video (camera.video)")
    fps = cap.get(cv2.CAP_PROP_FPS) or 30.0
    w, h = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
    p = Path(out)
    tmp = p.with_name("." + p.name + ".tmp" + p.suffix)
    fourcc = cv2.VideoWriter_fourcc(*"mp4v")  # type: ignore[attr-defined]
    writer = cv2.VideoWriter(str(tmp), fourcc, fps, (w, h))
    if not writer.isOpened():
        raise RecordingError(f"{p}: OpenCV cannot write a video here")
    row = {int(k): i for i, k in enumerate(tracks.frames)}
    k = -1
    try:
        while True:
            ok, img = cap.read()
            if not ok:
                break
            k += 1
            if k in row:
                writer.write(draw(img, rec, tracks, row[k]))
            if progress and k % 10 == 0:
                progress(k, len(tracks.frames))
    finally:
        writer.release()
        cap.release()
    tmp.replace(p)
    if progress:
        progress(len(tracks.frames), len(tracks.frames))


def jpeg_frames(path: Path, wanted: set[int]) -> dict[int, bytes] | None:
    """The JPEG bytes of the `wanted` frames (0-based) of a Motion-JPEG stream (concatenated
    JPEG images, as the recorder writes `video.mjpeg`), found by walking each image's marker
    segments to its entropy-coded data and on to its end marker, where the byte stuffing leaves
    0xFFD9 only. None when the file is not such a stream (another container, a broken image),
    so the caller decodes it the slow way."""
    data = path.read_bytes()
    out: dict[int, bytes] = {}
    pos, k, last = 0, 0, max(wanted, default=-1)
    while k <= last and pos < len(data):
        if data[pos:pos + 2] != b"\xff\xd8":
            return None
        i = pos + 2
        while True:  # marker segments up to the start of scan
            if data[i:i + 1] != b"\xff" or i + 4 > len(data):
                return None
            marker = data[i + 1]
            if marker == 0xFF:  # fill byte
                i += 1
                continue
            length = int.from_bytes(data[i + 2:i + 4], "big")
            i += 2 + length
            if marker == 0xDA:
                break
        end = data.find(b"\xff\xd9", i)
        if end < 0:
            return None
        if k in wanted:
            out[k] = data[pos:end + 2]
        pos, k = end + 2, k + 1
        while pos < len(data) and data[pos] != 0xFF:  # padding between images
            pos += 1
    return out if set(out) == wanted else None


def stills(rec: Recording, tracks: Tracks, count: int = 3) -> list[np.ndarray]:
    """A few annotated frames spread over the recording."""
    picks = set(np.linspace(0, len(tracks.frames) - 1, count + 2)[1:-1].astype(int).tolist())
    want = {int(tracks.frames[i]): i for i in picks}
    found = jpeg_frames(Path(rec.video), set(want)) if str(rec.video).endswith(".mjpeg") else None
    if found is not None:  # decode only the picked images, not the whole video
        images = {k: cv2.imdecode(np.frombuffer(found[k], np.uint8), cv2.IMREAD_COLOR) for k in sorted(want)}
        decoded = {k: img for k, img in images.items() if img is not None}
        if len(decoded) == len(want):
            return [draw(img, rec, tracks, want[k]) for k, img in decoded.items()]
    cap = cv2.VideoCapture(str(rec.video))
    out = []
    k = -1
    while want:  # grab() passes a frame without converting it; only the picked ones are retrieved
        if not cap.grab():
            break
        k += 1
        if k in want:
            ok, img = cap.retrieve()
            if not ok:
                break
            out.append(draw(img, rec, tracks, want.pop(k)))
    cap.release()
    return out
