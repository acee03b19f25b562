"""The overhead camera: pinhole model with OpenCV distortion, its pose from floor markers, back-projection."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from calibration.errors import RecordingError
from calibration.geometry import marker_corners
from calibration.recording import ArenaMarker


@dataclass
class Camera:
    """Intrinsics K, distortion, and the arena->camera transform (rvec, tvec; arena in cm, z up)."""

    K: np.ndarray
    dist: np.ndarray
    rvec: np.ndarray
    tvec: np.ndarray

    @property
    def R(self) -> np.ndarray:
        return cv2.Rodrigues(self.rvec)[0]

    @property
    def center(self) -> np.ndarray:
        """Camera centre in the arena frame (cm)."""
        return -self.R.T @ self.tvec.ravel()

    def project(self, pts: np.ndarray) -> np.ndarray:
        """Arena points (n, 3) -> pixels (n, 2)."""
        px, _ = cv2.projectPoints(
            np.asarray(pts, dtype=np.float64).reshape(-1, 1, 3), self.rvec, self.tvec, self.K, self.dist
        )
        return px.reshape(-1, 2)

    def on_plane(self, px: np.ndarray, z: float) -> np.ndarray:
        """Pixels (n, 2) -> the arena points (n, 2) where their rays meet the plane at height z (cm)."""
        norm = cv2.undistortPoints(np.asarray(px, dtype=np.float64).reshape(-1, 1, 2), self.K, self.dist)
        rays = np.concatenate([norm.reshape(-1, 2), np.ones((len(norm), 1))], axis=1) @ self.R  # R^T r, row-wise
        c = self.center
        s = (z - c[2]) / rays[:, 2]
        return c[None, :2] + s[:, None] * rays[:, :2]

    def cm_per_px(self, z: float = 0.0) -> float:
        """Approximate size of one pixel on the plane at height z, at the image centre."""
        return float((self.center[2] - z) / self.K[0, 0])


def look_at(K: np.ndarray, eye: np.ndarray, target: np.ndarray, up_hint: np.ndarray) -> Camera:
    """A camera at `eye` looking at `target`; `up_hint` is the arena direction that is up in the image."""
    fwd = np.asarray(target, float) - np.asarray(eye, float)
    fwd /= np.linalg.norm(fwd)
    down = -np.asarray(up_hint, float)
    right = np.cross(down, fwd)
    right /= np.linalg.norm(right)
    down = np.cross(fwd, right)
    R = np.stack([right, down, fwd])  # rows: camera x (right), y (down), z (forward) in the arena frame
    rvec = cv2.Rodrigues(R)[0]
    tvec = -R @ np.asarray(eye, float)
    return Camera(np.asarray(K, float), np.zeros(5), rvec.ravel(), tvec.ravel())


def arena_object_points(markers: tuple[ArenaMarker, ...]) -> dict[int, np.ndarray]:
    """Marker id -> its 4 corners (4, 3) on the floor (z = 0), in OpenCV's corner order."""
    out = {}
    for m in markers:
        c = marker_corners(m.center_cm, m.size_cm, m.yaw_deg)
        out[m.id] = np.concatenate([c, np.zeros((4, 1))], axis=1)
    return out


def estimate_camera(
    K: np.ndarray,
    dist: np.ndarray,
    markers: tuple[ArenaMarker, ...],
    sightings: list[dict[int, np.ndarray]],
    source: str = "recording",
) -> tuple[Camera, dict[str, Any]]:
    """The camera pose from floor-marker sightings in many frames (a static camera): an initial
    solvePnP on the frame with most markers, refined (Levenberg-Marquardt) over all sightings.

    Returns the camera and a report: RMS / max reprojection error (px) overall and per marker,
    frames and markers used.

    Raises:
        RecordingError: fewer than 2 floor markers were ever seen together.
    """
    obj = arena_object_points(markers)
    usable = [{i: c for i, c in s.items() if i in obj} for s in sightings]
    usable = [s for s in usable if s]
    best = max(usable, key=len, default={})
    if len(best) < 2:  # two markers' 8 coplanar corners fix the pose; one is too fragile
        raise RecordingError(
            f"{source}: field markers.arena: fewer than 2 floor markers seen in any one frame "
            f"(best frame: {len(best)}); cannot place the camera"
        )

    def stack(frames: list[dict[int, np.ndarray]]) -> tuple[np.ndarray, np.ndarray, list[int]]:
        o, p, ids = [], [], []
        for s in frames:
            for i, c in s.items():
                o.append(obj[i])
                p.append(c.reshape(4, 2))
                ids += [i] * 4
        return np.concatenate(o).astype(np.float64), np.concatenate(p).astype(np.float64), ids

    o0, p0, _ = stack([best])
    ok, rvec, tvec = cv2.solvePnP(o0, p0, K, dist, flags=cv2.SOLVEPNP_SQPNP)
    if not ok:
        raise RecordingError(f"{source}: field markers.arena: solvePnP failed on the floor markers")
    o, p, ids = stack(usable)
    rvec, tvec = cv2.solvePnPRefineLM(o, p, K, dist, rvec, tvec)
    # drop gross outliers (misdetections) once and refine again
    cam = Camera(K, dist, rvec.ravel(), tvec.ravel())
    err = np.linalg.norm(cam.project(o) - p, axis=1)
    keep = err < max(3.0, 5 * float(np.median(err)))
    if keep.sum() >= 8 and not keep.all():
        rvec, tvec = cv2.solvePnPRefineLM(o[keep], p[keep], K, dist, rvec, tvec)
        cam = Camera(K, dist, rvec.ravel(), tvec.ravel())
        err = np.linalg.norm(cam.project(o) - p, axis=1)
    idarr = np.array(ids)
    per = {int(i): round(float(np.sqrt(np.mean(err[idarr == i] ** 2))), 4) for i in sorted(set(ids))}
    report = {
        "frames": len(usable),
        "points": int(len(p)),
        "outliers": int((~keep).sum()),
        "rms_px": round(float(np.sqrt(np.mean(err[keep] ** 2))), 4),
        "max_px": round(float(err.max()), 4),
        "per_marker_rms_px": per,
        "center_cm": [round(float(v), 3) for v in cam.center],
        "markers_seen": sorted(per),
        "markers_never_seen": sorted(set(obj) - set(per)),
    }
    return cam, report
