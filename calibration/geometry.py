"""Plane geometry of the arena (cm): marker corners, poses, walls and footprints as segments, ray casts."""

from __future__ import annotations

import math

import numpy as np

from calibration.recording import Obstacle, Recording, RobotSpec, SensorMount

# The simulator's IR beam is a cone; in the plane its rays are the axis and the two edges.
IR_CONE_HALF_ANGLE_DEG = 10.0


def marker_corners(center: tuple[float, float], size: float, yaw_deg: float) -> np.ndarray:
    """A marker's 4 corners (4, 2) in the order OpenCV returns them (top-left, top-right,
    bottom-right, bottom-left of the marker image), seen from above.

    The marker's x-axis (centre -> middle of the top edge) points along `yaw_deg`; its right
    edge is 90 degrees clockwise from it.
    """
    a = math.radians(yaw_deg)
    up = np.array([math.cos(a), math.sin(a)]) * size / 2
    right = np.array([math.sin(a), -math.cos(a)]) * size / 2
    c = np.asarray(center, dtype=float)
    return np.array([c + up - right, c + up + right, c - up + right, c - up - right])


def marker_pose(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centre (..., 2) and x-axis angle (...,) in rad of markers from their corners (..., 4, 2)."""
    c = corners.mean(axis=-2)
    top = (corners[..., 0, :] + corners[..., 1, :]) / 2
    bottom = (corners[..., 2, :] + corners[..., 3, :]) / 2
    right = (corners[..., 1, :] + corners[..., 2, :]) / 2
    left = (corners[..., 0, :] + corners[..., 3, :]) / 2
    up = top - bottom
    rt = right - left
    # average the two axes (right is the x-axis turned -90 deg) for a less noisy angle
    ang = np.arctan2(up[..., 1] + rt[..., 0], up[..., 0] - rt[..., 1])
    return c, ang


def robot_from_marker(spec: RobotSpec, center: np.ndarray, marker_angle: np.ndarray) -> np.ndarray:
    """Robot poses (..., 3) = x, y (cm), yaw (rad) from marker centres and angles on the marker plane."""
    yaw = marker_angle - math.radians(spec.marker_yaw_deg)
    ox, oy = spec.marker_offset_cm
    x = center[..., 0] - (np.cos(yaw) * ox - np.sin(yaw) * oy)
    y = center[..., 1] - (np.sin(yaw) * ox + np.cos(yaw) * oy)
    return np.stack([x, y, wrap(yaw)], axis=-1)


def marker_from_robot(spec: RobotSpec, pose: np.ndarray) -> tuple[np.ndarray, float]:
    """The marker centre (2,) and x-axis angle (rad) of a robot at pose (x, y, yaw rad)."""
    x, y, yaw = pose
    ox, oy = spec.marker_offset_cm
    c = np.array([x + math.cos(yaw) * ox - math.sin(yaw) * oy, y + math.sin(yaw) * ox + math.cos(yaw) * oy])
    return c, yaw + math.radians(spec.marker_yaw_deg)


def wrap(a: np.ndarray | float) -> np.ndarray:
    """Angles wrapped to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def to_world(pose: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Robot-frame points (n, 2) -> arena frame for one pose (x, y, yaw rad)."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    p = np.asarray(pts, dtype=float)
    return np.stack([pose[0] + c * p[:, 0] - s * p[:, 1], pose[1] + s * p[:, 0] + c * p[:, 1]], axis=1)


def polygon_segments(poly: np.ndarray) -> np.ndarray:
    """Closed polygon (n, 2) -> segments (n, 4) as x0, y0, x1, y1."""
    return np.concatenate([poly, np.roll(poly, -1, axis=0)], axis=1)


def obstacle_polygon(o: Obstacle) -> np.ndarray:
    w, h = o.size_cm[0] / 2, o.size_cm[1] / 2
    return to_world(np.array([o.center_cm[0], o.center_cm[1], math.radians(o.yaw_deg)]),
                    np.array([[-w, -h], [w, -h], [w, h], [-w, h]]))


def static_segments(rec: Recording) -> np.ndarray:
    """The arena's inner walls and every obstacle's outline as segments (m, 4)."""
    w, h = rec.arena_cm
    walls = polygon_segments(np.array([[0, 0], [w, 0], [w, h], [0, h]], dtype=float))
    parts = [walls] + [polygon_segments(obstacle_polygon(o)) for o in rec.obstacles]
    return np.concatenate(parts, axis=0)


def raycast(org: np.ndarray, d: np.ndarray, seg: np.ndarray) -> np.ndarray:
    """Distance along unit rays (n, 2) from origins (n, 2) to the nearest segment (m, 4); inf if none."""
    if len(seg) == 0:
        return np.full(len(org), np.inf)
    a = seg[None, :, 0:2]
    e = seg[None, :, 2:4] - a
    o = org[:, None, :]
    dd = d[:, None, :]
    den = dd[..., 0] * e[..., 1] - dd[..., 1] * e[..., 0]
    ao = a - o
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (ao[..., 0] * e[..., 1] - ao[..., 1] * e[..., 0]) / den
        u = (ao[..., 0] * dd[..., 1] - ao[..., 1] * dd[..., 0]) / den
    ok = (np.abs(den) > 1e-12) & (t >= 0) & (u >= 0) & (u <= 1)
    return np.where(ok, t, np.inf).min(axis=1)


def segments_cross(p: np.ndarray, q: np.ndarray, seg: np.ndarray) -> np.ndarray:
    """Whether each segment p[i]-q[i] (n, 2) crosses any segment of seg (m, 4)."""
    n = len(p)
    if len(seg) == 0 or n == 0:
        return np.zeros(n, bool)
    d = q - p
    length = np.linalg.norm(d, axis=1)
    u = d / np.maximum(length, 1e-12)[:, None]
    return raycast(p, u, seg) <= length


def point_in_polygon(pt: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Even-odd test of points (n, 2) against one polygon (k, 2)."""
    x, y = pt[:, 0:1], pt[:, 1:2]
    x0, y0 = poly[None, :, 0], poly[None, :, 1]
    x1, y1 = np.roll(poly[:, 0], -1)[None], np.roll(poly[:, 1], -1)[None]
    with np.errstate(divide="ignore", invalid="ignore"):
        cross = ((y0 > y) != (y1 > y)) & (x < (x1 - x0) * (y - y0) / (y1 - y0) + x0)
    return cross.sum(axis=1) % 2 == 1


def sensor_rays(sensor: SensorMount, poses: np.ndarray, half_angle_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Origins and directions (n, k, 2) of a sensor's rays at robot poses (n, 3): the axis and,
    when `half_angle_deg` > 0, the two cone edges."""
    offs = [0.0] if half_angle_deg <= 0 else [0.0, -half_angle_deg, half_angle_deg]
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    px, py = sensor.pos_cm
    ox = poses[:, 0] + c * px - s * py
    oy = poses[:, 1] + s * px + c * py
    ang = poses[:, 2:3] + np.radians(sensor.yaw_deg + np.array(offs))[None, :]
    org = np.broadcast_to(np.stack([ox, oy], axis=1)[:, None, :], ang.shape + (2,))
    return org, np.stack([np.cos(ang), np.sin(ang)], axis=-1)


def beam_distances(rec: Recording, robot: str, sensor: SensorMount, poses: dict[str, np.ndarray],
                   half_angle_deg: float = IR_CONE_HALF_ANGLE_DEG) -> np.ndarray:
    """IR beam distance (cm, inf = nothing) at each row of `poses[robot]` (n, 3): the nearest of
    the cone's rays to a wall, an obstacle or another robot's footprint (posed at the same rows)."""
    own = poses[robot]
    static = static_segments(rec)
    org, d = sensor_rays(sensor, own, half_angle_deg)
    n, k, _ = org.shape
    out = raycast(org.reshape(-1, 2), d.reshape(-1, 2), static).reshape(n, k)
    for other, spec in rec.robots.items():
        if other == robot or other not in poses:
            continue
        fp = np.asarray(spec.footprint_cm)
        for i in range(n):
            if not np.isfinite(poses[other][i]).all():
                continue
            seg = polygon_segments(to_world(poses[other][i], fp))
            out[i] = np.minimum(out[i], raycast(org[i], d[i], seg))
    return out.min(axis=1)


def brush_touching(rec: Recording, robot: str, sensor: SensorMount, poses: dict[str, np.ndarray]) -> np.ndarray:
    """Whether the brush wire crosses a wall, an obstacle or another robot's footprint at each row."""
    own = poses[robot]
    org, d = sensor_rays(sensor, own, 0.0)
    p = org[:, 0, :]
    q = p + sensor.length_cm * d[:, 0, :]
    w, h = rec.arena_cm
    out = segments_cross(p, q, static_segments(rec))
    out |= (q[:, 0] <= 0) | (q[:, 0] >= w) | (q[:, 1] <= 0) | (q[:, 1] >= h)
    for other, spec in rec.robots.items():
        if other == robot or other not in poses:
            continue
        fp = np.asarray(spec.footprint_cm)
        for i in range(len(p)):
            if not np.isfinite(poses[other][i]).all():
                continue
            poly = to_world(poses[other][i], fp)
            out[i] |= bool(segments_cross(p[i:i + 1], q[i:i + 1], polygon_segments(poly))[0])
            out[i] |= bool(point_in_polygon(q[i:i + 1], poly)[0])
    return out
