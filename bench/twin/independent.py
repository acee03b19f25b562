"""A reality the fits were not built from: motion and sensing with none of the simulator's or the
fits' code (`twin up --reality-model independent`).

The twin's default world moves its robots with the simulator's own MuJoCo model and senses
with the engine's beams or `calibration.geometry`; a calibration tested there meets its own
assumptions. This world is written apart from both and differs from their model on purpose:

- **Motors.** After the profile's dead time each wheel's speed ramps towards its set-point
  at a limited acceleration (`accel_cm_s2`; not a first-order lag); the set-point is the
  profile's speed times a battery factor that droops over the run (`droop_per_min`), minus a
  random slip redrawn every 0.5 s (`slip`); the castor drags the robot to one side while it
  drives (`castor_deg_s_per_cm_s`, a turn proportional to speed).
- **Body.** A robot is the convex hull of its outline (`body` "outline", the default), or a
  disc of the outline's largest radius (`body` "disc", the body of this world's runs before
  the outline was); walls and the other robot stop it (it slides along them). Pressed into a
  wall, it keeps `wall_slide` of its motion along the wall: 1, the default, slides without
  friction; 0 holds it where it met the wall, as tyres that grip sideways would. The hull is
  this module's own geometry (monotone-chain hull, separating axes), not the simulator's
  rounded collision prism.
- **IR.** One ray along the sensor's axis; what it meets reflects by the cosine of the angle
  of incidence and by its material (walls 1.0, robots `robot_reflectance`); the reading is the
  profile's response at that distance, scaled by the reflectance and with noise, and 0 below
  the reading at the profile's range (a cut-off, so a slanted wall is seen less far). A
  facing robot's emitter adds cross-talk (`crosstalk`, raw units at 20 cm); the threshold
  acts on the returned signal, the noise on the reported value. Samples are held
  for the profile's `ir.refresh_s` and shown after its `ir.delay_s` (else held 0 s and shown
  after `ir.latency_s`).
- **Brushes.** The wire's tip inside a wall or the other robot closes the switch after the
  profile's latency, with misses and false contacts, and bounces for `bounce_s` after each
  change.
- **Hall.** Moved less than 1 cm in the last second (the sensor's meaning on the board).

A reality profile may change this world's own numbers (the fields of `IndependentPhysics`) in
`unmodelled.independent`, e.g. `{"droop_per_min": 0.0, "robot_reflectance": 1.0}`: what the
envelope does not model, so the engine world ignores it (`physics_of`).
"""

from __future__ import annotations

import math
import threading
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from bench.twin.timeline import PoseLog, command_at, delayed
from calibration.recording import Obstacle, RobotSpec
from sim.envelope import Envelope, EnvelopeError, typed_timing

SUBSTEP_S = 0.002


@dataclass(frozen=True, kw_only=True)
class IndependentPhysics:
    """What this world adds to a reality profile (units in the names)."""

    accel_cm_s2: float = 150.0
    droop_per_min: float = 0.02
    slip: float = 0.03
    castor_deg_s_per_cm_s: float = 0.15
    robot_reflectance: float = 0.6
    crosstalk: float = 25.0
    ir_noise_sd: float = 4.0
    bounce_s: float = 0.015
    body: str = "outline"  # or "disc"
    wall_slide: float = 1.0  # share of its motion along a wall that a robot pressed into it keeps


# what each of IndependentPhysics's numbers may be: (lowest, highest), both allowed
PHYSICS_RANGE = {"accel_cm_s2": (1.0, 10000.0), "droop_per_min": (0.0, 0.5), "slip": (0.0, 0.9),
                 "castor_deg_s_per_cm_s": (-10.0, 10.0), "robot_reflectance": (0.0, 4.0),
                 "crosstalk": (0.0, 255.0), "ir_noise_sd": (0.0, 100.0), "bounce_s": (0.0, 1.0),
                 "wall_slide": (0.0, 1.0)}
BODIES = ("outline", "disc")  # what IndependentPhysics.body may be


def physics_of(reality: Envelope, source: str = "reality profile") -> IndependentPhysics:
    """This world's physics for a profile: the defaults with its `unmodelled.independent` numbers.

    Raises EnvelopeError naming the source, the field and the value for anything else there."""
    doc = reality.unmodelled.get("independent", {})
    where = "unmodelled.independent"
    if not isinstance(doc, dict):
        raise EnvelopeError(f"{source}: field {where} = {doc!r}: must be an object of the independent "
                            f"world's numbers ({', '.join(PHYSICS_RANGE)})")
    given: dict[str, Any] = {}
    for key, value in doc.items():
        if key == "body":
            if value not in BODIES:
                raise EnvelopeError(f"{source}: field {where}.body = {value!r}: must be one of {', '.join(BODIES)}")
            given[key] = value
            continue
        if key not in PHYSICS_RANGE:
            known = ", ".join([*PHYSICS_RANGE, "body"])
            raise EnvelopeError(f"{source}: field {where}.{key}: unknown (known: {known})")
        lo, hi = PHYSICS_RANGE[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise EnvelopeError(f"{source}: field {where}.{key} = {value!r}: must be a finite number")
        if not lo <= value <= hi:
            raise EnvelopeError(f"{source}: field {where}.{key} = {value!r}: must lie within [{lo:g}, {hi:g}]")
        given[key] = float(value)
    return IndependentPhysics(**given)


@dataclass
class IndependentRobot:
    spec: RobotSpec
    pose: np.ndarray  # x, y (cm), yaw (rad)
    motors: Callable[[], tuple[str, str]] | None = None


def _radius(spec: RobotSpec) -> float:
    return max(math.hypot(x, y) for x, y in spec.footprint_cm)


def convex_hull(points: Sequence[tuple[float, float]]) -> np.ndarray:
    """The convex hull of points, counter-clockwise, without repeated or collinear points
    (Andrew's monotone chain)."""
    pts = sorted(set((float(x), float(y)) for x, y in points))
    if len(pts) < 3:
        raise ValueError(f"a body needs 3 points not on one line, got {pts}")

    def cross(o: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    chain: list[list[tuple[float, float]]] = [[], []]
    for half, seq in zip(chain, (pts, pts[::-1]), strict=True):
        for q in seq:
            while len(half) >= 2 and cross(half[-2], half[-1], q) <= 1e-12:
                half.pop()
            half.append(q)
    hull = chain[0][:-1] + chain[1][:-1]
    if len(hull) < 3:
        raise ValueError(f"a body needs 3 points not on one line, got {pts}")
    return np.array(hull)


def placed(poly: np.ndarray, pose: Sequence[float]) -> np.ndarray:
    """A body's polygon (robot frame) at a pose (x, y, yaw rad), in the arena's frame."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return np.column_stack((pose[0] + c * poly[:, 0] - s * poly[:, 1], pose[1] + s * poly[:, 0] + c * poly[:, 1]))


def _next(poly: np.ndarray) -> np.ndarray:
    """Each corner's successor around the polygon."""
    return np.concatenate((poly[1:], poly[:1]))


def push_out(a: np.ndarray, b: np.ndarray) -> np.ndarray | None:
    """The shortest move of convex polygon a (counter-clockwise, arena frame) that takes it out of
    convex polygon b, or None if they do not overlap (the separating axis theorem over both
    polygons' edge normals)."""
    edges = np.concatenate((_next(a) - a, _next(b) - b))
    normals = np.column_stack((edges[:, 1], -edges[:, 0])) / np.hypot(edges[:, 0], edges[:, 1])[:, None]
    pa, pb = a @ normals.T, b @ normals.T  # (corners, axes)
    amin, amax, bmin, bmax = pa.min(0), pa.max(0), pb.min(0), pb.max(0)
    depth = np.minimum(amax - bmin, bmax - amin)
    if depth.min() <= 0:
        return None
    k = int(depth.argmin())
    away = -1.0 if amin[k] + amax[k] < bmin[k] + bmax[k] else 1.0  # a lies on the low side of b: move it lower
    return away * depth[k] * normals[k]


def ray_polygon(ox: float, oy: float, dx: float, dy: float, poly: np.ndarray) -> tuple[float, float]:
    """Distance along a ray (unit direction) to a convex polygon's boundary, seen from outside, and
    cos(incidence) there; (inf, 0) if it misses."""
    best = (math.inf, 0.0)
    for (ax, ay), (bx, by) in zip(poly.tolist(), _next(poly).tolist(), strict=True):
        ex, ey = bx - ax, by - ay
        den = dx * ey - dy * ex
        if abs(den) < 1e-12:
            continue
        s = ((ax - ox) * ey - (ay - oy) * ex) / den  # along the ray
        u = ((ax - ox) * dy - (ay - oy) * dx) / den  # along the edge, 0..1
        if 0 <= s < best[0] and 0 <= u <= 1:
            best = (s, abs(dx * ey - dy * ex) / math.hypot(ex, ey))
    return best


def inside(px: float, py: float, poly: np.ndarray) -> bool:
    """Whether a point lies inside a convex counter-clockwise polygon."""
    nxt = _next(poly)
    cross = (nxt[:, 0] - poly[:, 0]) * (py - poly[:, 1]) - (nxt[:, 1] - poly[:, 1]) * (px - poly[:, 0])
    return bool((cross > 0).all())


class IndependentWorld(PoseLog):
    """Thread-safe like the twin's world: `step(t)` from the world thread, the rest from anywhere."""

    def __init__(self, reality: Envelope, robots: list[IndependentRobot], arena_cm: tuple[float, float],
                 obstacles: tuple[Obstacle, ...] = (), seed: int = 0, physics: IndependentPhysics | None = None):
        reality = typed_timing(reality)  # older profiles' unmodelled timing keys
        self.env, self.arena_cm, self.obstacles = reality, arena_cm, obstacles
        self.phys = physics or physics_of(reality)
        self.robots = {r.spec.name: r for r in robots}
        self.rng = np.random.default_rng(seed)
        self.lock = threading.Lock()
        self.t: float | None = None
        self.t0: float | None = None
        self.ir_delay, self.refresh = reality.ir_timing()
        names = list(self.robots)
        self.radius = {n: _radius(self.robots[n].spec) for n in names}
        self.hull = {n: convex_hull(self.robots[n].spec.footprint_cm) for n in names}
        self.disc = self.phys.body == "disc"
        self.wheel = {n: [0.0, 0.0] for n in names}
        self.cmd_hist: dict[str, deque[tuple[float, str, str]]] = {n: deque(maxlen=4000) for n in names}
        self.pose_hist: dict[str, deque[tuple[float, np.ndarray]]] = {n: deque(maxlen=4000) for n in names}
        self.slip_now = {n: (0.0, 0.0) for n in names}
        self.slip_next = dict.fromkeys(names, 0.0)
        self.ir_next = {n: self.rng.uniform(0, max(self.refresh, 1e-3), 4) for n in names}
        self.ir_samples: dict[str, deque[tuple[float, np.ndarray]]] = {n: deque(maxlen=400) for n in names}
        self.ir_held = {n: np.zeros(4, np.int64) for n in names}
        self.touch_hist: dict[str, deque[tuple[float, np.ndarray]]] = {n: deque(maxlen=400) for n in names}
        self.switch = {n: np.zeros(4, np.int64) for n in names}
        self.bounce_until = {n: np.zeros(4) for n in names}
        self.prev_real = {n: np.zeros(4, np.int64) for n in names}
        self.latest = {n: ((0, 0, 0, 0), (0, 0, 0, 0), 0) for n in names}
        resp = reality.ir_response
        self.resp_d = np.array([r.distance_cm for r in resp])
        self.resp_v = np.array([r.estimate for r in resp])
        self.cutoff = max(self._response(reality.ir_max_range_cm.estimate), 1.0)  # nothing reads below it

    # --- the interface the twin uses ---------------------------------------------------------
    def place(self, poses: dict[str, tuple[float, float, float]]) -> None:
        with self.lock:
            for n, (x, y, yaw) in poses.items():
                self.robots[n].pose = np.array([x, y, math.radians(yaw)])
                self.pose_hist[n].clear()
                self.wheel[n] = [0.0, 0.0]

    # --- motion ------------------------------------------------------------------------------
    def _command(self, name: str, t: float) -> tuple[str, str]:
        return command_at(self.cmd_hist[name], t - self.env.actuation_latency_s.estimate)

    def _move(self, name: str, dt: float, t: float) -> None:
        r = self.robots[name]
        ph = self.phys
        cl, cr = self._command(name, t)
        assert self.t0 is not None
        battery = 1.0 - ph.droop_per_min * (t - self.t0) / 60.0
        if t >= self.slip_next[name]:
            self.slip_now[name] = (float(self.rng.uniform(0, ph.slip)), float(self.rng.uniform(0, ph.slip)))
            self.slip_next[name] = t + 0.5
        target = (self.env.speed("left", cl) * battery * (1 - self.slip_now[name][0]),
                  self.env.speed("right", cr) * battery * (1 - self.slip_now[name][1]))
        wv = self.wheel[name]
        for k in range(2):
            step = ph.accel_cm_s2 * dt
            wv[k] += max(-step, min(step, target[k] - wv[k]))
        v = (wv[0] + wv[1]) / 2
        w = (wv[1] - wv[0]) / r.spec.wheel_base_cm + math.radians(ph.castor_deg_s_per_cm_s) * abs(v)
        x, y, th = r.pose
        if abs(w) > 1e-9:
            nx = x + v / w * (math.sin(th + w * dt) - math.sin(th))
            ny = y - v / w * (math.cos(th + w * dt) - math.cos(th))
        else:
            nx, ny = x + v * math.cos(th) * dt, y + v * math.sin(th) * dt
        nth = (th + w * dt + math.pi) % (2 * math.pi) - math.pi
        if self.disc:
            nx, ny = self._disc_stop(name, nx, ny, x, y)
        else:
            nx, ny = self._hull_stop(name, nx, ny, nth, x, y)
        r.pose = np.array([nx, ny, nth])

    def _disc_stop(self, name: str, nx: float, ny: float, x: float, y: float) -> tuple[float, float]:
        rad = self.radius[name]
        W, H = self.arena_cm
        keep = self.phys.wall_slide
        if keep < 1.0:  # a wall it presses into holds back its motion along that wall
            at_x, at_y = not rad <= nx <= W - rad, not rad <= ny <= H - rad
            ny = y + keep * (ny - y) if at_x else ny
            nx = x + keep * (nx - x) if at_y else nx
        nx, ny = min(max(nx, rad), W - rad), min(max(ny, rad), H - rad)  # walls stop it; it slides along
        for other, o in self.robots.items():  # and so does the other robot
            if other == name:
                continue
            d = math.hypot(nx - o.pose[0], ny - o.pose[1])
            gap = rad + self.radius[other]
            if 1e-9 < d < gap:
                nx, ny = o.pose[0] + (nx - o.pose[0]) * gap / d, o.pose[1] + (ny - o.pose[1]) * gap / d
        return nx, ny

    def _hull_stop(self, name: str, nx: float, ny: float, nth: float, x: float, y: float) -> tuple[float, float]:
        """Where walls and the other robot leave a hull body that moved (or turned) from (x, y) to
        (nx, ny, nth): moved back out of each, the shortest way, so it slides along them (along a
        wall it keeps `wall_slide` of that motion)."""
        W, H = self.arena_cm
        rad = self.radius[name]  # the hull lies within it: nothing beyond it can touch (no test needed)
        keep = self.phys.wall_slide

        def push(nx: float, ny: float) -> tuple[float, float]:
            """The shift (x, y) that takes the hull at (nx, ny, nth) back inside the walls."""
            poly = placed(self.hull[name], (nx, ny, nth))
            lo, hi = poly.min(0), poly.max(0)
            return max(0.0, -lo[0]) - max(0.0, hi[0] - W), max(0.0, -lo[1]) - max(0.0, hi[1] - H)

        for i in range(3):
            if min(nx, ny, W - nx, H - ny) < rad:
                px, py = push(nx, ny)
                if keep < 1.0 and i == 0 and (px or py):  # a wall it presses into holds back its motion along it
                    ny = y + keep * (ny - y) if px else ny
                    nx = x + keep * (nx - x) if py else nx
                    px, py = push(nx, ny)
                nx += px
                ny += py
            moved = False
            for other, o in self.robots.items():
                if other == name or math.hypot(nx - o.pose[0], ny - o.pose[1]) >= rad + self.radius[other]:
                    continue
                out = push_out(placed(self.hull[name], (nx, ny, nth)), placed(self.hull[other], o.pose))
                if out is not None:
                    nx, ny, moved = nx + float(out[0]), ny + float(out[1]), True
            if not moved:
                break
        return nx, ny

    def step(self, t: float) -> None:
        """Advance the world to time t (s, monotonic clock)."""
        with self.lock:
            if self.t is None:
                self.t = self.t0 = t
                for n in self.robots:  # every IR sensor starts its refresh cycle at its own phase
                    self.ir_next[n] = t + self.ir_next[n]
            while self.t < t - 1e-9:
                dt = min(SUBSTEP_S, t - self.t)
                for n in self.robots:
                    self._move(n, dt, self.t)
                self.t += dt
            for name, r in self.robots.items():
                self.pose_hist[name].append((t, r.pose.copy()))
                words = r.motors() if r.motors is not None else ("stop", "stop")
                if not self.cmd_hist[name] or self.cmd_hist[name][-1][1:] != tuple(words):
                    self.cmd_hist[name].append((t, words[0], words[1]))
            for name in self.robots:
                self._sense(name, t)

    # --- sensing -----------------------------------------------------------------------------
    def _response(self, d: float) -> float:
        """The profile's response at distance d, carried on linearly past its last row (>= 0)."""
        if d <= self.resp_d[-1] or len(self.resp_d) < 2:
            return float(np.interp(d, self.resp_d, self.resp_v))
        slope = (self.resp_v[-1] - self.resp_v[-2]) / (self.resp_d[-1] - self.resp_d[-2])
        return max(0.0, float(self.resp_v[-1] + slope * (d - self.resp_d[-1])))

    def _ray(self, name: str, ox: float, oy: float, ang: float) -> tuple[float, float, float]:
        """Distance along a ray to what it meets first, cos(incidence) there, reflectance."""
        dx, dy = math.cos(ang), math.sin(ang)
        W, H = self.arena_cm
        best = (math.inf, 0.0, 0.0)
        walls = (
            ((W - ox) / dx if dx > 1e-12 else math.inf, abs(dx)),  # x = W, normal along x
            (-ox / dx if dx < -1e-12 else math.inf, abs(dx)),  # x = 0
            ((H - oy) / dy if dy > 1e-12 else math.inf, abs(dy)),  # y = H
            (-oy / dy if dy < -1e-12 else math.inf, abs(dy)),  # y = 0
        )
        for s, cos_i in walls:
            if 0 <= s < best[0]:
                best = (s, cos_i, 1.0)
        for other, o in self.robots.items():
            if other == name:
                continue
            if not self.disc:
                cx, cy = o.pose[0] - ox, o.pose[1] - oy
                if abs(cx * dy - cy * dx) > self.radius[other] or cx * dx + cy * dy < -self.radius[other]:
                    continue  # the ray passes beside or behind the circle the hull lies in
                s_hit, cos_hit = ray_polygon(ox, oy, dx, dy, placed(self.hull[other], o.pose))
                if s_hit < best[0]:
                    best = (s_hit, cos_hit, self.phys.robot_reflectance)
                continue
            cx, cy, rad = o.pose[0] - ox, o.pose[1] - oy, self.radius[other]
            b = cx * dx + cy * dy
            disc = b * b - (cx * cx + cy * cy - rad * rad)
            if disc >= 0:
                s = b - math.sqrt(disc)
                if 0 <= s < best[0]:
                    hx, hy = dx * s - cx, dy * s - cy  # the disc's normal at the hit, radius long
                    best = (s, abs(hx * dx + hy * dy) / rad, self.phys.robot_reflectance)
        return best

    def _sense(self, name: str, t: float) -> None:
        r = self.robots[name]
        env, ph = self.env, self.phys
        x, y, th = r.pose
        c, s = math.cos(th), math.sin(th)
        due = [m for m in r.spec.sensors_of("ir") if t >= self.ir_next[name][m.channel]]
        if due:
            vals = self.ir_held[name].copy()
            for m in due:
                ox, oy = x + c * m.pos_cm[0] - s * m.pos_cm[1], y + s * m.pos_cm[0] + c * m.pos_cm[1]
                ang = th + math.radians(m.yaw_deg)
                d, cos_i, refl = self._ray(name, ox, oy, ang)
                raw = self._response(d) * cos_i * refl if math.isfinite(d) else 0.0
                for other, o in self.robots.items():  # a facing robot's emitter
                    if other == name:
                        continue
                    vx, vy = o.pose[0] - ox, o.pose[1] - oy
                    dist = math.hypot(vx, vy)
                    if dist > 1e-6:
                        facing = math.cos(math.atan2(vy, vx) - ang)
                        back = -(vx * math.cos(o.pose[2]) + vy * math.sin(o.pose[2])) / dist
                        if facing > 0.9 and back > 0.9:
                            raw += ph.crosstalk * (20.0 / max(dist, 20.0)) ** 2
                # the detector thresholds the returned signal; the reading it reports is noisy
                noisy = raw + self.rng.normal(0, ph.ir_noise_sd)
                vals[m.channel] = 0 if raw < self.cutoff else int(min(255, max(1, round(noisy))))
                nxt = self.ir_next[name][m.channel] + self.refresh
                self.ir_next[name][m.channel] = nxt if nxt > t else t + max(self.refresh, 1e-3)
            self.ir_held[name] = vals
            self.ir_samples[name].append((t, vals))
        ir = delayed(self.ir_samples[name], t - self.ir_delay, np.zeros(4, np.int64))
        touch = np.zeros(4, np.int64)
        W, H = self.arena_cm
        for m in r.spec.sensors_of("brush"):
            bx, by = x + c * m.pos_cm[0] - s * m.pos_cm[1], y + s * m.pos_cm[0] + c * m.pos_cm[1]
            ang = th + math.radians(m.yaw_deg)
            tx, ty = bx + m.length_cm * math.cos(ang), by + m.length_cm * math.sin(ang)
            hit = not (0 <= tx <= W and 0 <= ty <= H)
            for other, o in self.robots.items():
                if other == name:
                    continue
                near = math.hypot(tx - o.pose[0], ty - o.pose[1]) < self.radius[other]  # in the disc, or else
                hit = hit or (near and (self.disc or inside(tx, ty, placed(self.hull[other], o.pose))))  # off the hull
            touch[m.channel] = int(hit)
        self.touch_hist[name].append((t, touch))
        real = delayed(self.touch_hist[name], t - env.brush_latency_s.estimate, np.zeros(4, np.int64))
        sw = self.switch[name]
        for ch in range(4):
            if real[ch] != self.prev_real[name][ch]:  # the contact just made or broke: it bounces
                self.bounce_until[name][ch] = t + ph.bounce_s
                self.prev_real[name][ch] = real[ch]
            if t < self.bounce_until[name][ch]:
                sw[ch] = int(self.rng.random() < 0.5)
                continue
            u = self.rng.random()
            sw[ch] = int(u >= env.brush_p_miss.estimate) if real[ch] else int(u < env.brush_p_false.estimate)
        mounted = {m.channel for m in r.spec.sensors_of("brush")}
        brush = tuple(int(sw[ch]) if ch in mounted else 0 for ch in range(4))
        hist = self.pose_hist[name]
        hall = 0
        if hist and t - hist[0][0] >= 1.0:
            ref = next((p for ht, p in hist if ht >= t - 1.0), r.pose)
            hall = int(math.hypot(*(r.pose[:2] - ref[:2])) < 1.0)
        self.latest[name] = (tuple(int(v) for v in ir), brush, hall)  # type: ignore[assignment]
