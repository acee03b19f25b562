"""Tracking robots in a recording's video: ArUco detection (full frame now and then, otherwise in
windows around each robot marker's predicted position), the camera pose from the floor
markers, marker corners back-projected onto the marker plane, then the unicycle smoother."""

from __future__ import annotations

import contextlib
import math
import os
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from calibration.camera import Camera, estimate_camera
from calibration.errors import RecordingError
from calibration.filter import FilterConfig, Smoothed, smooth
from calibration.geometry import marker_pose, robot_from_marker
from calibration.recording import Recording
from sim.files import write_atomic

TRACK_COLUMNS = (
    "robot",
    "frame",
    "t",
    "detected",
    "used",
    "x_cm",
    "y_cm",
    "yaw_deg",
    "speed_cm_s",
    "turn_deg_s",
    "sd_x_cm",
    "sd_y_cm",
    "sd_yaw_deg",
    "sd_speed_cm_s",
    "sd_turn_deg_s",
)


@dataclass(frozen=True, kw_only=True)
class TrackConfig:
    """Detection schedule: a full-frame pass every `full_every` frames, and while a robot is lost
    (no window: unseen for 10 frames) every frame for its first `lost_patience` frames, then
    every `lost_retry` frames (a robot carried out of view costs little); floor-marker sightings
    from the first `camera_frames` full passes, and a search window reaching `window` marker sides
    (plus the predicted motion) from the predicted centre (0.71 sides reach the corners of a
    marker at any rotation). A
    window that misses its marker is searched again `widen` times as large, then the whole
    frame is, in the same frame, so one bad prediction costs no detection."""

    full_every: int = 300
    camera_frames: int = 8
    lost_retry: int = 5
    lost_patience: int = 60
    window: float = 1.2
    widen: float = 2.5
    luma: bool = False  # read the luma plane instead of converted frames (GrayFrames)
    filter: FilterConfig = field(default_factory=FilterConfig)


def _detector(dictionary: str, threshold_window: int | None = None) -> cv2.aruco.ArucoDetector:
    """The ArUco detector; `threshold_window` fixes a single adaptive-threshold window (px) instead
    of the default scan of three (three times cheaper; used in the small search windows)."""
    params = cv2.aruco.DetectorParameters()
    if threshold_window is not None:
        params.adaptiveThreshWinSizeMin = params.adaptiveThreshWinSizeMax = threshold_window
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    # sub-pixel corners over a window of one marker module (measured best on synthetic markers of
    # 18-40 px: 0.1-0.2 px corner error, 0.25-0.4 deg orientation sd)
    params.cornerRefinementWinSize = 5
    params.relativeCornerRefinmentWinSize = 1.0
    return cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary)), params)


@dataclass
class Detections:
    """Raw robot marker corners per frame, floor-marker sightings, and counters."""

    frames: list[int] = field(default_factory=list)
    t: list[float] = field(default_factory=list)
    corners: dict[str, list[np.ndarray | None]] = field(default_factory=dict)
    sightings: list[dict[int, np.ndarray]] = field(default_factory=list)
    full_passes: int = 0
    recovered_passes: int = 0  # full passes made because a window missed its marker
    window_passes: int = 0
    decoded: int = 0
    untimed: int = 0


class _Predictor:
    """Constant-velocity prediction of a marker's pixel centre from its last two sightings."""

    def __init__(self) -> None:
        self.k0 = self.k1 = -1
        self.c0 = self.c1 = (0.0, 0.0)
        self.side = 0.0

    def add(self, k: int, corners: np.ndarray) -> None:
        self.k0, self.c0 = self.k1, self.c1
        cx, cy = corners.sum(axis=0) / 4
        self.k1, self.c1 = k, (float(cx), float(cy))
        d = corners[2] - corners[0]  # the diagonal: side * sqrt(2)
        self.side = float(np.hypot(d[0], d[1])) / 1.4142

    def window(self, k: int, scale: float) -> tuple[tuple[float, float], float] | None:
        """(predicted centre, half-size) of the search window in frame k, None when lost."""
        if self.k1 < 0 or k - self.k1 > 10:
            return None
        vx = vy = 0.0
        if self.k0 >= 0:
            n = max(self.k1 - self.k0, 1)
            vx, vy = (self.c1[0] - self.c0[0]) / n, (self.c1[1] - self.c0[1]) / n
        gap = k - self.k1
        motion = (abs(vx) + abs(vy)) * gap
        return (self.c1[0] + vx * gap, self.c1[1] + vy * gap), scale * self.side + 1.5 * motion + 3.0


# Planar YUV pixel formats whose raw frame (CAP_PROP_CONVERT_RGB off) starts with the luma plane.
_PLANAR_YUV = {"I420", "IYUV", "YV12", "J420", "Y42B", "I422", "J422", "444P", "Y444", "NV12", "NV21"}


def _fourcc(value: float) -> str:
    v = int(value)
    return "".join(chr((v >> (8 * i)) & 255) for i in range(4)) if v > 0 else ""


@contextlib.contextmanager
def _stderr_silenced() -> Iterator[None]:
    sys.stderr.flush()
    saved = os.dup(2)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


class GrayFrames:
    """Grey frames of a video: BGR frames as `VideoCapture.read` gives them, converted to grey.

    With `luma`, planar YUV video (mp4v, H.264, MJPEG, ...) is read without the colour
    conversion and its luma plane used as the grey image (0.4 ms/frame cheaper at 1280x720);
    its values differ from the converted frame's by a few levels, which flips markers that
    barely decode (dark, low-contrast ones: 10 % of them in a test with uneven light), so it is
    off by default.
    """

    def __init__(self, path: str | Path, luma: bool = False):
        self.path = str(path)
        cap = cv2.VideoCapture(self.path)
        if not cap.isOpened():
            raise RecordingError(f"{path}: OpenCV cannot open the video (camera.video)")
        count = cap.get(cv2.CAP_PROP_FRAME_COUNT)  # unknown (negative) for a Motion-JPEG stream
        self.total = int(count) if 0 < count < 1e9 else 0
        w, h = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        self.luma = False
        self._pending: np.ndarray | None = None
        self._quiet = 3
        fourcc = _fourcc(cap.get(cv2.CAP_PROP_CODEC_PIXEL_FORMAT))
        # video-range luma (16..235, every format but JPEG's J-formats) is stretched to 0..255, as
        # the BGR conversion would: ArUco's adaptive threshold has a fixed offset, so compressed
        # contrast loses dark, low-contrast markers
        self.stretch = not fourcc.startswith("J")
        if luma and fourcc in _PLANAR_YUV and cap.set(cv2.CAP_PROP_CONVERT_RGB, 0):
            # OpenCV's FFmpeg plugin warns that it hands the raw planes over as 8UC1, which is what
            # is wanted here; its log level cannot be set at run time, so the first reads run with
            # the process's stderr briefly pointed at /dev/null
            with _stderr_silenced():
                ok, first = cap.read()
            if ok and first.ndim == 2 and first.shape == (h, w):
                self.luma, self._pending = True, self._range(first)
            else:
                cap.release()
                cap = cv2.VideoCapture(self.path)
        self.cap = cap

    def read(self) -> np.ndarray | None:
        """The next frame, grey (H, W) uint8, or None at the end."""
        if self._pending is not None:
            img, self._pending = self._pending, None
            return img
        if self.luma and self._quiet > 0:  # the raw-planes warning comes with the first frames
            self._quiet -= 1
            with _stderr_silenced():
                ok, img = self.cap.read()
        else:
            ok, img = self.cap.read()
        if not ok:
            return None
        return self._range(img) if self.luma else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)

    def _range(self, luma: np.ndarray) -> np.ndarray:
        return cv2.convertScaleAbs(luma, alpha=255 / 219, beta=-16 * 255 / 219) if self.stretch else luma

    def close(self) -> None:
        self.cap.release()


def _search_window(
    img: np.ndarray,
    win: tuple[tuple[float, float], float],
    name: str,
    ids: dict[int, str],
    detectors: tuple[cv2.aruco.ArucoDetector, ...],
    found: dict[str, list[np.ndarray]],
    out: Detections,
) -> bool:
    """Look for robot `name`'s marker in a square window (centre, half-size) of the image; the
    detectors are tried in turn (the cheap one first). Whether it was found."""
    h, w = img.shape[:2]
    (cx, cy), r = win
    x0, y0 = max(int(cx - r), 0), max(int(cy - r), 0)
    x1, y1 = min(int(cx + r) + 1, w), min(int(cy + r) + 1, h)
    if x1 - x0 < 8 or y1 - y0 < 8:
        return False
    out.window_passes += 1
    gray = img[y0:y1, x0:x1]
    for d in detectors:
        corners, mids, _ = d.detectMarkers(gray)
        for c, i in zip(corners, [] if mids is None else mids.ravel(), strict=True):
            if ids.get(int(i)) == name:
                found[name].append(c.reshape(4, 2).astype(float) + [x0, y0])
        if found[name]:
            return True
    return False


def detect_video(rec: Recording, cfg: TrackConfig, progress: Callable[[int, int], None] | None = None) -> Detections:
    """Run the detector over every timestamped frame of the recording's video."""
    frames = GrayFrames(rec.video, luma=cfg.luma)
    total = frames.total or len(rec.frame_index)
    times = rec.frame_times()
    det = _detector(rec.dictionary)
    fast = _detector(rec.dictionary, 7)
    ids = {r.marker_id: name for name, r in rec.robots.items()}
    arena_ids = {m.id for m in rec.arena_markers}
    out = Detections(corners={n: [] for n in rec.robots})
    pred = {n: _Predictor() for n in rec.robots}
    lost_at: dict[str, int | None] = {n: None for n in rec.robots}  # frame since which each is lost
    last_full = -(10**9)
    k = -1
    while True:
        img = frames.read()
        if img is None:
            break
        k += 1
        out.decoded += 1
        if progress and (k % 10 == 0):
            progress(k, total)
        if k not in times:
            out.untimed += 1
            continue
        found: dict[str, list[np.ndarray]] = {n: [] for n in rec.robots}
        windows = {n: pred[n].window(k, cfg.window) for n in rec.robots}
        for n, win in windows.items():
            if win is not None:
                lost_at[n] = None
            elif lost_at[n] is None:
                lost_at[n] = k
        lost = [k - at for at in lost_at.values() if at is not None]
        retry = 1 if lost and min(lost) < cfg.lost_patience else cfg.lost_retry
        if (
            len(out.sightings) < cfg.camera_frames
            or k - last_full >= cfg.full_every
            or (lost and k - last_full >= retry)
        ):
            last_full = k
            out.full_passes += 1
            corners, mids, _ = det.detectMarkers(img)
            sight = {}
            for c, i in zip(corners, [] if mids is None else mids.ravel(), strict=True):
                if int(i) in ids:
                    found[ids[int(i)]].append(c.reshape(4, 2).astype(float))
                elif int(i) in arena_ids:
                    sight[int(i)] = c.reshape(4, 2).astype(float)
            if sight and len(out.sightings) < cfg.camera_frames:
                out.sightings.append(sight)
        else:
            missed = []
            for name, win in windows.items():
                if win is None:
                    continue
                if not _search_window(img, win, name, ids, (fast, det), found, out):
                    # recover in this frame: a wider window, then the whole frame
                    centre, half = win
                    if not _search_window(img, (centre, half * cfg.widen), name, ids, (fast, det), found, out):
                        missed.append(name)
            if missed:
                out.full_passes += 1
                out.recovered_passes += 1
                corners, mids, _ = det.detectMarkers(img)
                for c, i in zip(corners, [] if mids is None else mids.ravel(), strict=True):
                    if ids.get(int(i)) in missed:
                        found[ids[int(i)]].append(c.reshape(4, 2).astype(float))
        out.frames.append(k)
        out.t.append(times[k])
        for name in rec.robots:
            cands = found[name]
            choice = None
            if cands:
                win = windows[name]
                if win is not None and len(cands) > 1:
                    choice = min(cands, key=lambda c: float(np.hypot(*(c.mean(axis=0) - win[0]))))
                else:
                    choice = cands[0]
                pred[name].add(k, choice)
            out.corners[name].append(choice)
    frames.close()
    if progress:
        progress(total, total)
    return out


@dataclass
class Tracks:
    """Smoothed tracks of every robot, the camera, and what the tracker counted."""

    camera: Camera
    camera_report: dict[str, Any]
    frames: np.ndarray
    t: np.ndarray
    measured: dict[str, np.ndarray]  # (n, 3) x, y, yaw rad from the marker (NaN = not detected)
    smoothed: dict[str, Smoothed]
    stats: dict[str, Any]

    def at(self, robot: str, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Interpolated state (x, y, yaw rad, v, w) and sd at times t."""
        return self.smoothed[robot].at(t)


def measure(rec: Recording, cam: Camera, det: Detections) -> dict[str, np.ndarray]:
    """Robot poses from the raw marker corners (NaN rows where the marker was not seen)."""
    out = {}
    for name, spec in rec.robots.items():
        z = np.full((len(det.frames), 3), np.nan)
        rows = [i for i, c in enumerate(det.corners[name]) if c is not None]
        if rows:
            px = np.concatenate([det.corners[name][i] for i in rows])
            plane = cam.on_plane(px, spec.marker_height_cm).reshape(-1, 4, 2)
            c, ang = marker_pose(plane)
            z[rows] = robot_from_marker(spec, c, ang)
        out[name] = z
    return out


def track_recording(
    rec: Recording, cfg: TrackConfig | None = None, progress: Callable[[int, int], None] | None = None
) -> Tracks:
    """Detect, place the camera, measure and smooth every robot of the recording."""
    cfg = cfg or TrackConfig()
    det = detect_video(rec, cfg, progress)
    if not det.frames:
        raise RecordingError(f"{rec.video}: no timestamped frame could be decoded (camera.frames)")
    cam, report = estimate_camera(rec.K, rec.dist, rec.arena_markers, det.sightings, str(rec.path / "recording.json"))
    z = measure(rec, cam, det)
    t = np.array(det.t)
    smoothed = {}
    stats: dict[str, Any] = {
        "frames_decoded": det.decoded,
        "frames_untimed": det.untimed,
        "frames_missing": int(len(rec.frame_index) - len(det.frames)),
        "full_passes": det.full_passes,
        "window_passes": det.window_passes,
        "robots": {},
    }
    for name, spec in rec.robots.items():
        # measurement noise from the camera geometry: ~0.25 px corner noise on the marker plane
        px_cm = cam.cm_per_px(spec.marker_height_cm)
        fc = FilterConfig(
            pos_sd_cm=max(0.25 * px_cm, 0.02),
            yaw_sd_rad=max(0.25 * px_cm / spec.marker_size_cm * 2, 1e-3),
            accel_sd=cfg.filter.accel_sd,
            turn_accel_sd=cfg.filter.turn_accel_sd,
            gate_chi2=cfg.filter.gate_chi2,
        )
        s = smooth(t, z[name], fc)
        smoothed[name] = s
        stats["robots"][name] = {
            "detected": int(np.isfinite(z[name][:, 0]).sum()),
            "used": int(s.used.sum()),
            "gated": s.gated,
            "bursts": s.bursts,
            "implausible": s.implausible,
            "frames": len(t),
        }
    return Tracks(cam, report, np.array(det.frames), t, z, smoothed, stats)


def tracks_csv(tracks: Tracks) -> str:
    lines = [",".join(TRACK_COLUMNS)]
    for name, s in tracks.smoothed.items():
        sd = np.sqrt(np.maximum(np.diagonal(s.P, axis1=1, axis2=2), 0))
        det = np.isfinite(tracks.measured[name][:, 0])
        for i, k in enumerate(tracks.frames):
            x = s.x[i]
            lines.append(
                ",".join(
                    [
                        name,
                        str(int(k)),
                        f"{tracks.t[i]:.6f}",
                        str(int(det[i])),
                        str(int(s.used[i])),
                        f"{x[0]:.4f}",
                        f"{x[1]:.4f}",
                        f"{math.degrees(x[2]):.4f}",
                        f"{x[3]:.4f}",
                        f"{math.degrees(x[4]):.4f}",
                        f"{sd[i, 0]:.4f}",
                        f"{sd[i, 1]:.4f}",
                        f"{math.degrees(sd[i, 2]):.4f}",
                        f"{sd[i, 3]:.4f}",
                        f"{math.degrees(sd[i, 4]):.4f}",
                    ]
                )
            )
    return "\n".join(lines) + "\n"


def write_tracks(tracks: Tracks, path: str | Path) -> None:
    write_atomic(path, tracks_csv(tracks).encode())
