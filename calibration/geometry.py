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
    return to_world(
        np.array([o.center_cm[0], o.center_cm[1], math.radians(o.yaw_deg)]),
        np.array([[-w, -h], [w, -h], [w, h], [-w, h]]),
    )


def static_segments(rec: Recording) -> np.ndarray:
    """The arena's inner walls and every obstacle's outline as segments (m, 4)."""
    w, h = rec.arena_cm
    walls = polygon_segments(np.array([[0, 0], [w, 0], [w, h], [0, h]], dtype=float))
    parts = [walls] + [polygon_segments(obstacle_polygon(o)) for o in rec.obstacles]
    return np.concatenate(parts, axis=0)


def _ray_params(org: np.ndarray, d: np.ndarray, seg: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distance along each ray (n) to each segment (m): (n, m), inf where it misses; and the cross
    product of ray and segment (n, m) and the segment vectors ((1 or n), m, 2)."""
    a = seg[..., 0:2] if seg.ndim == 3 else seg[None, :, 0:2]
    e = (seg[..., 2:4] if seg.ndim == 3 else seg[None, :, 2:4]) - a
    o = org[:, None, :]
    dd = d[:, None, :]
    den = dd[..., 0] * e[..., 1] - dd[..., 1] * e[..., 0]
    ao = a - o
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (ao[..., 0] * e[..., 1] - ao[..., 1] * e[..., 0]) / den
        u = (ao[..., 0] * dd[..., 1] - ao[..., 1] * dd[..., 0]) / den
    ok = (np.abs(den) > 1e-12) & (t >= 0) & (u >= 0) & (u <= 1)
    return np.where(ok, t, np.inf), den, e


def raycast(org: np.ndarray, d: np.ndarray, seg: np.ndarray) -> np.ndarray:
    """Distance along unit rays (n, 2) from origins (n, 2) to the nearest segment; inf if none.

    `seg` is (m, 4) shared by every ray, or (n, m, 4) one set per ray (x0, y0, x1, y1).
    """
    if seg.shape[-2] == 0:
        return np.full(len(org), np.inf)
    return _ray_params(org, d, seg)[0].min(axis=1)


def raycast_hit(org: np.ndarray, d: np.ndarray, seg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Like `raycast`, and the |cosine| of the angle of incidence on the segment each ray meets
    (the angle between the ray and the segment's normal; NaN where it meets none)."""
    n = len(org)
    if seg.shape[-2] == 0:
        return np.full(n, np.inf), np.full(n, np.nan)
    t, den, e = _ray_params(org, d, seg)
    rows = np.arange(n)
    j = np.argmin(t, axis=1)
    dist = t[rows, j]
    ej = e[rows, j] if e.shape[0] == n else e[0, j]
    # |ray x segment| / |segment| = |sin| of the angle between them = |cos| of the incidence
    cos_i = np.abs(den[rows, j]) / np.maximum(np.hypot(ej[:, 0], ej[:, 1]), 1e-12)
    return dist, np.where(np.isfinite(dist), cos_i, np.nan)


def footprints_at(spec_fp: tuple[tuple[float, float], ...], poses: np.ndarray) -> np.ndarray:
    """A footprint polygon placed at each pose (n, 3) -> its segments (n, k, 4); NaN poses give
    segments far away (nothing is hit)."""
    fp = np.asarray(spec_fp, dtype=float)
    p = np.where(np.isfinite(poses), poses, np.array([1e9, 1e9, 0.0]))
    c, s = np.cos(p[:, 2])[:, None], np.sin(p[:, 2])[:, None]
    wx = p[:, 0:1] + c * fp[None, :, 0] - s * fp[None, :, 1]
    wy = p[:, 1:2] + s * fp[None, :, 0] + c * fp[None, :, 1]
    pts = np.stack([wx, wy], axis=-1)
    return np.concatenate([pts, np.roll(pts, -1, axis=1)], axis=-1)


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


def _others(rec: Recording, robot: str, poses: dict[str, np.ndarray], k: int) -> np.ndarray | None:
    """The other robots' footprint segments per row, repeated for k rays: (n * k, m, 4)."""
    segs = [footprints_at(spec.footprint_cm, poses[o]) for o, spec in rec.robots.items() if o != robot and o in poses]
    if not segs:
        return None
    seg = np.concatenate(segs, axis=1)
    return np.repeat(seg, k, axis=0)


def beam_distances(
    rec: Recording,
    robot: str,
    sensor: SensorMount,
    poses: dict[str, np.ndarray],
    half_angle_deg: float = IR_CONE_HALF_ANGLE_DEG,
) -> np.ndarray:
    """IR beam distance (cm, inf = nothing) at each row of `poses[robot]` (n, 3): the nearest of
    the cone's rays to a wall, an obstacle or another robot's footprint (posed at the same rows)."""
    own = poses[robot]
    org, d = sensor_rays(sensor, own, half_angle_deg)
    n, k, _ = org.shape
    o, dd = org.reshape(-1, 2), d.reshape(-1, 2)
    out = raycast(o, dd, static_segments(rec))
    others = _others(rec, robot, poses, k)
    if others is not None:
        out = np.minimum(out, raycast(o, dd, others))
    return out.reshape(n, k).min(axis=1)


def beam_axis_hits(
    rec: Recording, robot: str, sensor: SensorMount, poses: dict[str, np.ndarray]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What the beam's axis meets at each row of `poses[robot]`: its distance (inf = nothing), the
    |cosine| of the angle of incidence there, and whether it is another robot (not a wall or an
    obstacle). The cone's nearest ray (`beam_distances`) says how far; this says at what angle."""
    org, d = sensor_rays(sensor, poses[robot], 0.0)
    p, u = org[:, 0, :], d[:, 0, :]
    dist, cos_i = raycast_hit(p, u, static_segments(rec))
    robot_hit = np.zeros(len(p), bool)
    others = _others(rec, robot, poses, 1)
    if others is not None:
        rd, rc = raycast_hit(p, u, others)
        robot_hit = rd < dist
        dist, cos_i = np.where(robot_hit, rd, dist), np.where(robot_hit, rc, cos_i)
    return dist, cos_i, robot_hit


def brush_touching(rec: Recording, robot: str, sensor: SensorMount, poses: dict[str, np.ndarray]) -> np.ndarray:
    """Whether the brush wire reaches a wall, an obstacle or another robot's footprint at each row."""
    org, d = sensor_rays(sensor, poses[robot], 0.0)
    p, u = org[:, 0, :], d[:, 0, :]
    reach = raycast(p, u, static_segments(rec))
    others = _others(rec, robot, poses, 1)
    if others is not None:
        reach = np.minimum(reach, raycast(p, u, others))
    return reach <= sensor.length_cm
