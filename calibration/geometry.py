"""Geometry of the arena (cm): marker corners, poses, walls and footprints as segments, ray casts.

Walls and obstacles are met in the plane (they are taller than any beam goes in range). The
other robot is met as the simulator meets it when the recording names both robots' genotypes:
its 3-D parts, by the cone's 3-D rays from the sensor's height (`sim.beams`, the engine's own
ray tests). Without them it is its footprint outline, cast in the plane.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from calibration.errors import RecordingError
from calibration.recording import Obstacle, Recording, RobotSpec, SensorMount
from sim.config import ContestConfig

# The simulator's IR beam is a cone; in the plane its rays are the axis and the two edges.
IR_CONE_HALF_ANGLE_DEG = ContestConfig().ir_cone_half_angle_deg
IR_CONE_RAYS = ContestConfig().ir_cone_rays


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


@dataclass(frozen=True)
class Body:
    """A robot's 3-D body from its genotype: parts in its frame (m, `sim.beams.robot_parts`) and
    each sensor's mounting height (cm)."""

    boxes: np.ndarray
    cyl: np.ndarray
    sph: np.ndarray
    sensor_z_cm: dict[str, float]


_BODIES: dict[tuple[str, str], Body] = {}


def body(rec: Recording, name: str) -> Body | None:
    """The robot's body from the genotype its recording names (None when it names none)."""
    geno = rec.robots[name].genotype
    if geno is None:
        return None
    path = (Path(rec.path) / geno).resolve()
    key = (str(path), str(path.stat().st_mtime_ns) if path.exists() else "")
    if key not in _BODIES:
        from sim.beams import robot_parts
        from sim.errors import SimError
        from sim.genome import read_genome
        from sim.phenotype import phenotype

        try:
            ph = phenotype(read_genome(path))
        except (SimError, OSError) as exc:
            raise RecordingError(f"{Path(rec.path) / 'recording.json'}: field robots.{name}.genotype = "
                                 f"{geno!r}: {exc}") from None
        boxes, _, cyl, sph = robot_parts(ph)
        _BODIES[key] = Body(np.ascontiguousarray(boxes, float), np.ascontiguousarray(cyl, float).reshape(-1, 5),
                            np.ascontiguousarray(sph, float).reshape(-1, 4),
                            {sn.id: sn.position[2] for sn in ph.sensors})
    return _BODIES[key]


def _others(rec: Recording, robot: str, poses: dict[str, np.ndarray], k: int,
            skip: frozenset[str] = frozenset()) -> np.ndarray | None:
    """The other robots' footprint segments per row, repeated for k rays: (n * k, m, 4) (not
    those in `skip`, which are met as bodies)."""
    segs = [footprints_at(spec.footprint_cm, poses[o]) for o, spec in rec.robots.items()
            if o != robot and o in poses and o not in skip]
    if not segs:
        return None
    seg = np.concatenate(segs, axis=1)
    return np.repeat(seg, k, axis=0)


def _bodies(rec: Recording, robot: str, sensor: SensorMount,
            poses: dict[str, np.ndarray]) -> tuple[float, dict[str, Body]] | None:
    """The sensor's height and the other robots met as bodies, when the recording gives the
    sensing robot's body (with this sensor) and theirs."""
    own = body(rec, robot)
    if own is None or sensor.id not in own.sensor_z_cm:
        return None
    others = {o: b for o in rec.robots if o != robot and o in poses and (b := body(rec, o)) is not None}
    return (own.sensor_z_cm[sensor.id], others) if others else None


def cast_bodies(sensor: SensorMount, z_cm: float, own: np.ndarray, others: dict[str, tuple[Body, np.ndarray]],
                offsets: np.ndarray) -> np.ndarray:
    """Distance (cm, inf = missed) of each row's nearest ray to the other robots' parts: the
    sensor at (x, y, z) on the robot at poses `own` (n, 3), rays at [yaw, pitch] `offsets` from
    its direction, each other robot at its poses (n, 3). As the engine casts them."""
    from sim.beams import CM, cast_local

    n = len(own)
    c, s = np.cos(own[:, 2]), np.sin(own[:, 2])
    px, py = sensor.pos_cm
    ox, oy = own[:, 0] + c * px - s * py, own[:, 1] + s * px + c * py
    yaw = own[:, 2:3] + math.radians(sensor.yaw_deg) + offsets[None, :, 0]  # (n, R)
    pitch = np.broadcast_to(offsets[None, :, 1], yaw.shape)
    best = np.full(n, np.inf)
    for b, pose in others.values():
        ok = np.isfinite(pose).all(axis=1) & np.isfinite(own).all(axis=1)
        cq, sq = np.cos(pose[:, 2:3]), np.sin(pose[:, 2:3])
        rx, ry = (ox - pose[:, 0])[:, None], (oy - pose[:, 1])[:, None]
        dx, dy = np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw)
        lx = np.broadcast_to(cq * rx + sq * ry, yaw.shape)  # the sensor in the other robot's frame
        ly = np.broadcast_to(-sq * rx + cq * ry, yaw.shape)
        org = np.stack([lx, ly, np.full(yaw.shape, z_cm)], -1) * CM
        vec = np.stack([cq * dx + sq * dy, -sq * dx + cq * dy, np.sin(pitch)], -1)
        d = cast_local(np.ascontiguousarray(org.reshape(-1, 3)), np.ascontiguousarray(vec.reshape(-1, 3)),
                       b.boxes, b.cyl, b.sph).reshape(yaw.shape).min(axis=1) / CM
        best = np.where(ok, np.minimum(best, d), best)
    return best


def beam_distances(
    rec: Recording,
    robot: str,
    sensor: SensorMount,
    poses: dict[str, np.ndarray],
    half_angle_deg: float = IR_CONE_HALF_ANGLE_DEG,
) -> np.ndarray:
    """IR beam distance (cm, inf = nothing) at each row of `poses[robot]` (n, 3): the nearest of
    the cone's rays to a wall, an obstacle or another robot (posed at the same rows): its 3-D
    parts when the recording gives both bodies (`cast_bodies`), else its footprint."""
    from sim.beams import cone_offsets

    own = poses[robot]
    org, d = sensor_rays(sensor, own, half_angle_deg)
    n, k, _ = org.shape
    o, dd = org.reshape(-1, 2), d.reshape(-1, 2)
    out = raycast(o, dd, static_segments(rec))
    met = _bodies(rec, robot, sensor, poses)
    others = _others(rec, robot, poses, k, frozenset(met[1]) if met else frozenset())
    if others is not None:
        out = np.minimum(out, raycast(o, dd, others))
    out = out.reshape(n, k).min(axis=1)
    if met is not None:
        offsets = cone_offsets(half_angle_deg, IR_CONE_RAYS if half_angle_deg > 0 else 1)
        out = np.minimum(out, cast_bodies(sensor, met[0], own, {o: (b, poses[o]) for o, b in met[1].items()},
                                          offsets))
    return out


def beam_axis_hits(
    rec: Recording, robot: str, sensor: SensorMount, poses: dict[str, np.ndarray]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What the beam's axis meets at each row of `poses[robot]`: its distance (inf = nothing), the
    |cosine| of the angle of incidence there (NaN on another robot's 3-D parts, whose faces it
    does not track), and whether it is another robot (not a wall or an obstacle). The cone's
    nearest ray (`beam_distances`) says how far; this says at what angle."""
    org, d = sensor_rays(sensor, poses[robot], 0.0)
    p, u = org[:, 0, :], d[:, 0, :]
    dist, cos_i = raycast_hit(p, u, static_segments(rec))
    robot_hit = np.zeros(len(p), bool)
    met = _bodies(rec, robot, sensor, poses)
    others = _others(rec, robot, poses, 1, frozenset(met[1]) if met else frozenset())
    if others is not None:
        rd, rc = raycast_hit(p, u, others)
        robot_hit = rd < dist
        dist, cos_i = np.where(robot_hit, rd, dist), np.where(robot_hit, rc, cos_i)
    if met is not None:
        bd = cast_bodies(sensor, met[0], poses[robot], {o: (b, poses[o]) for o, b in met[1].items()},
                         np.zeros((1, 2)))
        hit = bd < dist
        robot_hit = robot_hit | hit
        dist, cos_i = np.where(hit, bd, dist), np.where(hit, np.nan, cos_i)
    return dist, cos_i, robot_hit


def brush_touching(rec: Recording, robot: str, sensor: SensorMount, poses: dict[str, np.ndarray]) -> np.ndarray:
    """Whether the brush wire reaches a wall, an obstacle or another robot at each row (its parts
    when the recording gives both bodies, else its footprint)."""
    return brush_reach(rec, robot, sensor, poses) <= sensor.length_cm


def brush_reach(rec: Recording, robot: str, sensor: SensorMount, poses: dict[str, np.ndarray]) -> np.ndarray:
    """How far along the brush wire, from its base, the first wall, obstacle or other robot is at
    each row (inf: nothing on the line): the wire touches where this is at most its length."""
    org, d = sensor_rays(sensor, poses[robot], 0.0)
    p, u = org[:, 0, :], d[:, 0, :]
    reach = raycast(p, u, static_segments(rec))
    met = _bodies(rec, robot, sensor, poses)
    others = _others(rec, robot, poses, 1, frozenset(met[1]) if met else frozenset())
    if others is not None:
        reach = np.minimum(reach, raycast(p, u, others))
    if met is not None:
        reach = np.minimum(reach, cast_bodies(sensor, met[0], poses[robot],
                                              {o: (b, poses[o]) for o, b in met[1].items()}, np.zeros((1, 2))))
    return reach
