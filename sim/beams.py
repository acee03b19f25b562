"""The beams' geometry, shared by the simulator and calibration (no MuJoCo here).

An IR beam is a cone of rays around the sensor's axis (`cone_offsets`); the other robot is met
as its 3-D parts (`robot_parts`: the chassis boxes, the bricks, the sensor bases, the wheels as
cylinders and the dolly as a sphere), by exact ray tests (`cast_local`). The contest engine
(`sim.world.kernels.cast_parts`) and calibration's beams (`calibration.geometry`) both use
these, so a reading's distance to the other robot means the same to both.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sim import chassis as ch
from sim.phenotype import Phenotype

CM = 0.01  # metres per centimetre


def cone_offsets(half_angle_deg: float, rays: int) -> np.ndarray:
    """(rays, 2) [yaw, pitch] offsets (rad) of an IR beam's rays from its axis: the axis; with 5,
    the cone's edge left, right, up and down; with 9, also the four diagonals."""
    a = math.radians(half_angle_deg)
    out = [(0.0, 0.0)]
    if rays >= 5:
        out += [(a, 0.0), (-a, 0.0), (0.0, a), (0.0, -a)]
    if rays == 9:
        d = a / math.sqrt(2)
        out += [(d, d), (d, -d), (-d, d), (-d, -d)]
    return np.array(out)


def robot_parts(ph: Phenotype) -> tuple[np.ndarray, list[str], np.ndarray, np.ndarray]:
    """The robot's parts in its own frame, metres: boxes (n, 6) as (x0, x1, y0, y1, z0, z1) with
    each box's part name ("brick" for bricks and sensor bases), the wheels as cylinders along y
    (2, 5) (centre, radius, half width) and the dolly as a sphere (1, 4) (centre, radius)."""
    boxes, names, cyl, sph = [], [], [], []
    for name, ((x0, y0, z0), (x1, y1, z1)) in ph.chassis_parts:
        centre = [(x0 + x1) / 2 * CM, (y0 + y1) / 2 * CM, (z0 + z1) / 2 * CM]
        if name.startswith("wheel"):
            cyl.append(centre + [ch.WHEEL_RADIUS_CM * CM, ch.WHEEL_WIDTH_CM / 2 * CM])
        elif name == "dolly":
            sph.append(centre + [ch.DOLLY_RADIUS_CM * CM])
        else:
            boxes.append([x0, x1, y0, y1, z0, z1])
            names.append(name)
    for (x0, y0, z0), (x1, y1, z1) in [b.box for b in ph.unique_bricks] + [sn.base_box for sn in ph.sensors]:
        boxes.append([x0, x1, y0, y1, z0, z1])
        names.append("brick")
    return np.array(boxes) * CM, names, np.array(cyl), np.array(sph)


@njit(cache=True)
def _ray_box(ox, oy, oz, dx, dy, dz, b):  # pragma: no cover - compiled
    """Distance along a ray to an axis-aligned box b = (x0, x1, y0, y1, z0, z1), inf if missed;
    the exit point when the ray starts inside."""
    t0, t1 = -np.inf, np.inf
    for o, d, lo, hi in ((ox, dx, b[0], b[1]), (oy, dy, b[2], b[3]), (oz, dz, b[4], b[5])):
        if abs(d) < 1e-15:
            if o < lo or o > hi:
                return np.inf
        else:
            a, c = (lo - o) / d, (hi - o) / d
            if a > c:
                a, c = c, a
            t0, t1 = max(t0, a), min(t1, c)
            if t0 > t1:
                return np.inf
    if t1 < 0:
        return np.inf
    return t0 if t0 >= 0 else t1


@njit(cache=True)
def _ray_cylinder_y(ox, oy, oz, dx, dy, dz, cx, cy, cz, rad, hl):  # pragma: no cover - compiled
    """Distance along a ray to a solid cylinder with its axis along y (centre, radius, half length)."""
    px, py, pz = ox - cx, oy - cy, oz - cz
    best = np.inf
    a = dx * dx + dz * dz
    if a > 1e-15:  # the side
        b = px * dx + pz * dz
        c = px * px + pz * pz - rad * rad
        disc = b * b - a * c
        if disc >= 0:
            sq = math.sqrt(disc)
            for t in ((-b - sq) / a, (-b + sq) / a):
                if t >= 0 and abs(py + t * dy) <= hl:
                    best = min(best, t)
                    break
    if abs(dy) > 1e-15:  # the caps
        for cap in (-hl, hl):
            t = (cap - py) / dy
            if t >= 0:
                qx, qz = px + t * dx, pz + t * dz
                if qx * qx + qz * qz <= rad * rad:
                    best = min(best, t)
    return best


@njit(cache=True)
def _ray_sphere(ox, oy, oz, dx, dy, dz, cx, cy, cz, rad):  # pragma: no cover - compiled
    px, py, pz = ox - cx, oy - cy, oz - cz
    b = px * dx + py * dy + pz * dz
    c = px * px + py * py + pz * pz - rad * rad
    disc = b * b - c
    if disc < 0:
        return np.inf
    sq = math.sqrt(disc)
    t = -b - sq
    if t < 0:
        t = -b + sq
    return t if t >= 0 else np.inf


@njit(cache=True)
def cast_local(org, vec, boxes, cyl, sph):  # pragma: no cover - compiled
    """Distance (m, inf = missed) along each ray (n, 3 origins and unit directions, in the robot's
    own frame, m) to the nearest of its parts."""
    out = np.full(org.shape[0], np.inf)
    for i in range(org.shape[0]):
        ox, oy, oz = org[i, 0], org[i, 1], org[i, 2]
        dx, dy, dz = vec[i, 0], vec[i, 1], vec[i, 2]
        best = np.inf
        for q in range(boxes.shape[0]):
            best = min(best, _ray_box(ox, oy, oz, dx, dy, dz, boxes[q]))
        for q in range(cyl.shape[0]):
            c = cyl[q]
            best = min(best, _ray_cylinder_y(ox, oy, oz, dx, dy, dz, c[0], c[1], c[2], c[3], c[4]))
        for q in range(sph.shape[0]):
            c = sph[q]
            best = min(best, _ray_sphere(ox, oy, oz, dx, dy, dz, c[0], c[1], c[2], c[3]))
        out[i] = best
    return out
