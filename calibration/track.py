"""Tracking robots in a recording's video: ArUco detection (full frame now and then, otherwise in
windows around each robot marker's predicted position), the camera pose from the floor
markers, marker corners back-projected onto the marker plane, then the unicycle smoother."""

from __future__ import annotations

import math
from collections.abc import Callable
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

TRACK_COLUMNS = ("robot", "frame", "t", "detected", "used", "x_cm", "y_cm", "yaw_deg", "speed_cm_s", "turn_deg_s",
                 "sd_x_cm", "sd_y_cm", "sd_yaw_deg", "sd_speed_cm_s", "sd_turn_deg_s")


@dataclass(frozen=True, kw_only=True)
class TrackConfig:
    """Detection schedule: a full-frame pass every `full_every` frames (and whenever a robot was
    lost), floor-marker sightings kept from at most `camera_frames` full passes, the search window
    `window` times the marker's size in pixels around the prediction."""

    full_every: int = 30
    camera_frames: int = 40
    window: float = 1.6
    filter: FilterConfig = field(default_factory=FilterConfig)


def _detector(dictionary: str) -> cv2.aruco.ArucoDetector:
    params = cv2.aruco.DetectorParameters()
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
    window_passes: int = 0
    decoded: int = 0
    untimed: int = 0


class _Predictor:
    """Constant-velocity prediction of a marker's pixel centre from its last two sightings."""

    def __init__(self) -> None:
        self.hist: list[tuple[int, np.ndarray, float]] = []

    def add(self, k: int, corners: np.ndarray) -> None:
        side = float(np.mean(np.linalg.norm(corners - np.roll(corners, 1, axis=0), axis=1)))
        self.hist = (self.hist + [(k, corners.mean(axis=0), side)])[-2:]

    def window(self, k: int, scale: float) -> tuple[np.ndarray, float] | None:
        if not self.hist:
            return None
        k1, c1, s1 = self.hist[-1]
        if k - k1 > 10:
            return None
        vel = np.zeros(2)
        if len(self.hist) == 2:
            k0, c0, _ = self.hist[0]
            vel = (c1 - c0) / max(k1 - k0, 1)
        gap = k - k1
        return c1 + vel * gap, scale * s1 + float(np.linalg.norm(vel)) * gap + 4.0


def detect_video(rec: Recording, cfg: TrackConfig, progress: Callable[[int, int], None] | None = None) -> Detections:
    """Run the detector over every timestamped frame of the recording's video."""
    cap = cv2.VideoCapture(str(rec.video))
    if not cap.isOpened():
        raise RecordingError(f"{rec.video}: OpenCV cannot open the video (camera.video)")
    total = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) or len(rec.frame_index)
    times = rec.frame_times()
    det = _detector(rec.dictionary)
    ids = {r.marker_id: name for name, r in rec.robots.items()}
    arena_ids = {m.id for m in rec.arena_markers}
    out = Detections(corners={n: [] for n in rec.robots})
    pred = {n: _Predictor() for n in rec.robots}
    last_full = -10 ** 9
    k = -1
    while True:
        ok, img = cap.read()
        if not ok:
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
        if k - last_full >= cfg.full_every or any(w is None for w in windows.values()):
            last_full = k
            out.full_passes += 1
            gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
            corners, mids, _ = det.detectMarkers(gray)
            sight = {}
            for c, i in zip(corners, [] if mids is None else mids.ravel(), strict=True):
                if int(i) in ids:
                    found[ids[int(i)]].append(c.reshape(4, 2).astype(float))
                elif int(i) in arena_ids:
                    sight[int(i)] = c.reshape(4, 2).astype(float)
            if sight and len(out.sightings) < cfg.camera_frames:
                out.sightings.append(sight)
        else:
            h, w = img.shape[:2]
            for name, win in windows.items():
                assert win is not None
                (cx, cy), r = win
                x0, y0 = max(int(cx - r), 0), max(int(cy - r), 0)
                x1, y1 = min(int(cx + r) + 1, w), min(int(cy + r) + 1, h)
                if x1 - x0 < 8 or y1 - y0 < 8:
                    continue
                out.window_passes += 1
                gray = cv2.cvtColor(img[y0:y1, x0:x1], cv2.COLOR_BGR2GRAY)
                corners, mids, _ = det.detectMarkers(gray)
                for c, i in zip(corners, [] if mids is None else mids.ravel(), strict=True):
                    if ids.get(int(i)) == name:
                        found[name].append(c.reshape(4, 2).astype(float) + [x0, y0])
        out.frames.append(k)
        out.t.append(times[k])
        for name in rec.robots:
            cands = found[name]
            choice = None
            if cands:
                win = windows[name]
                if win is not None and len(cands) > 1:
                    choice = min(cands, key=lambda c: float(np.linalg.norm(c.mean(axis=0) - win[0])))
                else:
                    choice = cands[0]
                pred[name].add(k, choice)
            out.corners[name].append(choice)
    cap.release()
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


def track_recording(rec: Recording, cfg: TrackConfig | None = None,
                    progress: Callable[[int, int], None] | None = None) -> Tracks:
    """Detect, place the camera, measure and smooth every robot of the recording."""
    cfg = cfg or TrackConfig()
    det = detect_video(rec, cfg, progress)
    if not det.frames:
        raise RecordingError(f"{rec.video}: no timestamped frame could be decoded (camera.frames)")
    cam, report = estimate_camera(rec.K, rec.dist, rec.arena_markers, det.sightings, str(rec.path / "recording.json"))
    z = measure(rec, cam, det)
    t = np.array(det.t)
    smoothed = {}
    stats: dict[str, Any] = {"frames_decoded": det.decoded, "frames_untimed": det.untimed,
                             "frames_missing": int(len(rec.frame_index) - len(det.frames)),
                             "full_passes": det.full_passes, "window_passes": det.window_passes, "robots": {}}
    for name, spec in rec.robots.items():
        # measurement noise from the camera geometry: ~0.25 px corner noise on the marker plane
        px_cm = cam.cm_per_px(spec.marker_height_cm)
        fc = FilterConfig(pos_sd_cm=max(0.25 * px_cm, 0.02), yaw_sd_rad=max(0.25 * px_cm / spec.marker_size_cm * 2, 1e-3),
                          accel_sd=cfg.filter.accel_sd, turn_accel_sd=cfg.filter.turn_accel_sd,
                          gate_chi2=cfg.filter.gate_chi2)
        s = smooth(t, z[name], fc)
        smoothed[name] = s
        stats["robots"][name] = {"detected": int(np.isfinite(z[name][:, 0]).sum()), "used": int(s.used.sum()),
                                 "gated": s.gated, "frames": len(t)}
    return Tracks(cam, report, np.array(det.frames), t, z, smoothed, stats)


def tracks_csv(tracks: Tracks) -> str:
    lines = [",".join(TRACK_COLUMNS)]
    for name, s in tracks.smoothed.items():
        sd = np.sqrt(np.maximum(np.diagonal(s.P, axis1=1, axis2=2), 0))
        det = np.isfinite(tracks.measured[name][:, 0])
        for i, k in enumerate(tracks.frames):
            x = s.x[i]
            lines.append(",".join([name, str(int(k)), f"{tracks.t[i]:.6f}", str(int(det[i])), str(int(s.used[i])),
                                   f"{x[0]:.4f}", f"{x[1]:.4f}", f"{math.degrees(x[2]):.4f}", f"{x[3]:.4f}",
                                   f"{math.degrees(x[4]):.4f}", f"{sd[i, 0]:.4f}", f"{sd[i, 1]:.4f}",
                                   f"{math.degrees(sd[i, 2]):.4f}", f"{sd[i, 3]:.4f}", f"{math.degrees(sd[i, 4]):.4f}"]))
    return "\n".join(lines) + "\n"


def write_tracks(tracks: Tracks, path: str | Path) -> None:
    write_atomic(path, tracks_csv(tracks).encode())
