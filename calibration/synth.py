"""Synthetic recordings with known truth: scripted differential-drive robots, sample-and-hold IR,
switch brushes, a telemetry link that loses lines, and an overhead pinhole camera that films
ArUco markers on the floor and on the robots (tilted, noisy, blurred, dropping frames)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from calibration.camera import Camera, look_at
from calibration.geometry import (
    beam_distances,
    brush_touching,
    marker_corners,
    marker_from_robot,
    obstacle_polygon,
    point_in_polygon,
    to_world,
)
from calibration.protocols import PROTOCOLS, Schedule, command_at, duration
from calibration.recording import (
    ArenaMarker,
    Obstacle,
    Recording,
    RobotSpec,
    SensorMount,
    Telemetry,
)
from calibration.recording_writer import RecordingWriter, recording_meta, telemetry_row
from sim.envelope import COMMANDS, Envelope, response_bounds, typed_timing, wheel_step

MARKER_MODULES = 6  # a 4x4 marker with its 1-module black border
QUIET_MODULES = 2  # white margin printed around it


@dataclass(frozen=True, kw_only=True)
class SynthCamera:
    """The synthetic camera: image size, focal length (px), height above the arena centre (cm),
    tilt (deg), frame rate and imperfections."""

    width: int = 1280
    height: int = 720
    focal_px: float = 700.0
    height_cm: float = 300.0
    tilt_deg: tuple[float, float] = (4.0, -2.5)
    fps: float = 30.0
    jitter_s: float = 0.002
    p_skip: float = 0.02  # the camera skips a frame (a gap in time)
    p_row_lost: float = 0.005  # a frame's row is missing from frames.csv
    noise_sd: float = 3.0
    blur_sigma: float = 0.7
    latency_s: float = 0.0  # the image shows the world this long before its timestamp


@dataclass(frozen=True, kw_only=True)
class SynthRobot:
    """A robot of a synthetic recording: its description, command schedule and start pose."""

    spec: RobotSpec
    schedule: Schedule
    start: tuple[float, float, float]  # x, y (cm), yaw (deg)
    p_occluded: float = 0.01  # per frame: marker hidden (e.g. a hand), in bursts of ~5 frames
    p_ghost: float = 0.003  # per frame: a copy of the marker appears elsewhere (a misdetection bait)


@dataclass(frozen=True, kw_only=True)
class SynthLink:
    """The board and serial link: control tick, telemetry period, delays and losses."""

    tick_s: float = 0.1
    telemetry_s: float = 0.05
    delay_s: tuple[float, float] = (0.002, 0.008)
    p_lost: float = 0.02
    clock_offset_s: float = 1234.5  # host clock minus board clock


@dataclass(frozen=True, kw_only=True)
class SynthScene:
    """Everything a synthetic recording is made of. `reality` gives the truth (the estimates of an
    envelope: wheel speeds, latencies, IR response band and range, brush errors), with the
    wheels' lag (`actuation_time_constant_s`) and sample-and-hold IR (`ir.delay_s`,
    `ir.refresh_s`) when it gives them."""

    reality: Envelope
    robots: tuple[SynthRobot, ...]
    arena_cm: tuple[float, float] = (325.0, 280.0)
    obstacles: tuple[Obstacle, ...] = ()
    camera: SynthCamera = field(default_factory=SynthCamera)
    link: SynthLink = field(default_factory=SynthLink)
    kind: str = "calibration"
    protocol: str = "custom"
    dictionary: str = "DICT_4X4_50"
    seed: int = 0
    duration_s: float | None = None

    @property
    def length_s(self) -> float:
        return self.duration_s if self.duration_s is not None else max(duration(r.schedule) for r in self.robots)


def default_robot(name: str = "pred", marker_id: int = 10) -> RobotSpec:
    """A chassis-sized robot with two IR sensors and two brushes on each side of the front."""
    footprint = (
        (9.0, 7.0),
        (-8.0, 7.0),
        (-8.0, 1.0),
        (-17.0, 1.0),
        (-17.0, -1.0),
        (-8.0, -1.0),
        (-8.0, -7.0),
        (9.0, -7.0),
    )
    sensors = (
        SensorMount("IR1", "ir", (8.0, 3.0), 0.0),
        SensorMount("IR2", "ir", (6.0, 6.0), 60.0),
        SensorMount("IR3", "ir", (8.0, -3.0), 0.0),
        SensorMount("IR4", "ir", (6.0, -6.0), -60.0),
        SensorMount("Brush1", "brush", (8.0, 5.0), 30.0, 20.0),
        SensorMount("Brush3", "brush", (8.0, -5.0), -30.0, 20.0),
    )
    return RobotSpec(
        name=name,
        marker_id=marker_id,
        marker_size_cm=10.0,
        marker_offset_cm=(-2.0, 0.0),
        marker_yaw_deg=0.0,
        marker_height_cm=12.0,
        wheel_base_cm=11.0,
        footprint_cm=footprint,
        sensors=sensors,
    )


def arena_markers(arena_cm: tuple[float, float], size_cm: float = 12.0) -> tuple[ArenaMarker, ...]:
    """Six floor markers: the four corners and the middles of the long sides."""
    w, h = arena_cm
    m = 18.0
    spots = [(m, m), (w - m, m), (w - m, h - m), (m, h - m), (w / 2, m), (w / 2, h - m)]
    return tuple(ArenaMarker(i, p, size_cm, 90.0 if i % 2 == 0 else 0.0) for i, p in enumerate(spots))


def protocol_scene(
    reality: Envelope,
    protocol: str,
    *,
    robots: tuple[str, ...] = ("pred",),
    seed: int = 0,
    camera: SynthCamera | None = None,
    arena_cm: tuple[float, float] = (325.0, 280.0),
) -> SynthScene:
    """A calibration scene: each robot runs `protocol`, placed as the protocol asks."""
    from calibration.protocols import FACING, PLACEMENT_CM, ROBOT_GAP_CM

    w, h = arena_cm
    schedule = PROTOCOLS[protocol]()
    out = []
    for k, name in enumerate(robots):
        gap = PLACEMENT_CM[protocol]
        y = h * (k + 1) / (len(robots) + 1)
        start = (w / 2 - 20.0 * k, y, 0.0) if gap is None else (w - gap, y, 0.0)
        if protocol in FACING:  # in pairs, each pair facing each other across the arena's middle
            pair, second = divmod(k, 2)
            pairs = (len(robots) + 1) // 2
            start = (w / 2 + ROBOT_GAP_CM * (second - 0.5), h * (pair + 1) / (pairs + 1), 180.0 if second else 0.0)
        out.append(SynthRobot(spec=default_robot(name, 10 + k), schedule=schedule, start=start))
    return SynthScene(
        reality=reality,
        robots=tuple(out),
        arena_cm=arena_cm,
        protocol=protocol,
        seed=seed,
        camera=camera or SynthCamera(),
    )


# --- motion ----------------------------------------------------------------------------------------
def simulate_motion(scene: SynthScene, dt: float = 1 / 600) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Board-clock times (n,) and each robot's true poses (n, 3: x, y cm, yaw rad).

    Wheels follow the command issued `actuation_latency_s` earlier (with an optional first-order
    lag and acceleration limit); a step that would push the footprint into a wall or an obstacle is not taken.
    """
    env = typed_timing(scene.reality)
    lat = env.actuation_latency_s.estimate
    tau = env.lag_s
    accel = env.accel_cm_s2
    tick = scene.link.tick_s
    n = int(math.ceil(scene.length_s / dt)) + 1
    t = np.arange(n) * dt
    w, h = scene.arena_cm
    obst = [obstacle_polygon(o) for o in scene.obstacles]
    out = {}
    for r in scene.robots:
        pose = np.array([r.start[0], r.start[1], math.radians(r.start[2])])
        fp = np.asarray(r.spec.footprint_cm)
        poses = np.empty((n, 3))
        vl = vr = 0.0
        b = r.spec.wheel_base_cm
        for i in range(n):
            poses[i] = pose
            issued = math.floor(max(t[i] - lat, -1.0) / tick + 1e-9) * tick  # programs act on their ticks
            cl, cr = command_at(r.schedule, issued)
            tl, tr = env.speed("left", cl), env.speed("right", cr)
            vl, vr = wheel_step(vl, tl, dt, tau, accel), wheel_step(vr, tr, dt, tau, accel)
            v, om = (vl + vr) / 2, (vr - vl) / b
            th = pose[2] + om * dt / 2
            nxt = pose + np.array([v * math.cos(th) * dt, v * math.sin(th) * dt, om * dt])
            pts = to_world(nxt, fp)
            inside = (pts[:, 0] > 0).all() and (pts[:, 0] < w).all() and (pts[:, 1] > 0).all() and (pts[:, 1] < h).all()
            if inside and not any(point_in_polygon(pts, p).any() for p in obst):
                pose = nxt
        out[r.spec.name] = poses
    return t, out


def _interp_poses(t: np.ndarray, poses: np.ndarray, at: np.ndarray) -> np.ndarray:
    yaw = np.unwrap(poses[:, 2])
    return np.stack([np.interp(at, t, poses[:, 0]), np.interp(at, t, poses[:, 1]), np.interp(at, t, yaw)], axis=1)


# --- sensing and telemetry ---------------------------------------------------------------------------
def _as_recording(scene: SynthScene) -> Recording:
    """A bare Recording for the geometry helpers (no files)."""
    return Recording(
        path=Path("."),
        kind=scene.kind,
        protocol=scene.protocol,
        arena_cm=scene.arena_cm,
        obstacles=scene.obstacles,
        video=Path("video.mp4"),
        K=np.eye(3),
        dist=np.zeros(5),
        dictionary=scene.dictionary,
        arena_markers=(),
        robots={r.spec.name: r.spec for r in scene.robots},
        frame_index=np.zeros(0, np.int64),
        frame_t=np.zeros(0),
        telemetry={},
    )


def simulate_telemetry(
    scene: SynthScene, t: np.ndarray, poses: dict[str, np.ndarray], rng: np.random.Generator
) -> list[tuple[float, str]]:
    """(host time, telemetry.csv row) for every line that arrives, in arrival order."""
    env = typed_timing(scene.reality)
    link = scene.link
    rec = _as_recording(scene)
    ir_lat, refresh = env.ir_timing()
    br_lat = env.brush_latency_s.estimate
    act = env.actuation_latency_s.estimate
    rows: list[tuple[float, str]] = []
    sample_t = np.arange(0.0, scene.length_s, link.telemetry_s) + 0.013
    for r in scene.robots:
        name = r.spec.name
        # IR: sampled every `refresh` (phase random per sensor), visible `ir_lat` later, held
        ir = np.zeros((len(sample_t), 4), np.int64)
        for s in r.spec.sensors_of("ir"):
            period = refresh if refresh > 0 else link.telemetry_s / 4
            phase = rng.uniform(0, period)
            st = np.arange(-period + phase, scene.length_s, period)
            at = {k: _interp_poses(t, p, np.clip(st, 0, t[-1])) for k, p in poses.items()}
            d = beam_distances(rec, name, s, at)
            lo, hi = response_bounds(env, np.where(np.isfinite(d), d, 0.0))
            val = np.rint(lo + rng.random(len(d)) * (hi - lo))
            val = np.where(d > env.ir_max_range_cm.estimate, 0, np.clip(val, 0, 255)).astype(np.int64)
            if refresh <= 0:  # a continuous sensor: sample at the reading time itself
                at = {k: _interp_poses(t, p, np.clip(sample_t - ir_lat, 0, t[-1])) for k, p in poses.items()}
                d = beam_distances(rec, name, s, at)
                lo, hi = response_bounds(env, np.where(np.isfinite(d), d, 0.0))
                val = np.rint(lo + rng.random(len(d)) * (hi - lo))
                ir[:, s.channel] = np.where(d > env.ir_max_range_cm.estimate, 0, np.clip(val, 0, 255))
                continue
            visible = st + ir_lat
            k = np.searchsorted(visible, sample_t, side="right") - 1
            ir[:, s.channel] = np.where(k >= 0, val[np.clip(k, 0, None)], 0)
        brush = np.zeros((len(sample_t), 4), np.int64)
        for s in r.spec.sensors_of("brush"):
            at = {k: _interp_poses(t, p, np.clip(sample_t - br_lat, 0, t[-1])) for k, p in poses.items()}
            touch = brush_touching(rec, name, s, at)
            u = rng.random(len(touch))
            brush[:, s.channel] = np.where(touch, u >= env.brush_p_miss.estimate, u < env.brush_p_false.estimate)
        for i, ts in enumerate(sample_t):
            seq = i  # lines are numbered as sent; lost ones leave gaps
            cl, cr = command_at(r.schedule, math.floor(ts / link.tick_s + 1e-9) * link.tick_s)
            # the Hall sensor: 1 when the wheels are commanded to move but the robot stands still
            moving = cl != "stop" or cr != "stop"
            j = int(np.searchsorted(t, ts))
            j0 = int(np.searchsorted(t, ts - 1.0))
            moved = float(np.hypot(*(poses[name][min(j, len(t) - 1), :2] - poses[name][j0, :2])))
            hall = int(moving and ts > act + 1.0 and moved < 1.0)
            if rng.random() >= link.p_lost:
                host = ts + link.clock_offset_s + rng.uniform(*link.delay_s)
                rows.append(
                    (
                        host,
                        telemetry_row(host, name, int(round(ts * 1000)), seq, ir[i], brush[i], hall, cl, cr),
                    )
                )
    rows.sort(key=lambda x: x[0])
    return rows


# --- rendering ---------------------------------------------------------------------------------------
def scene_camera(scene: SynthScene) -> Camera:
    c = scene.camera
    w, h = scene.arena_cm
    K = np.array([[c.focal_px, 0, c.width / 2 - 0.5], [0, c.focal_px, c.height / 2 - 0.5], [0, 0, 1]])
    ax, ay = (math.radians(v) for v in c.tilt_deg)
    eye = np.array([w / 2 + c.height_cm * math.tan(ay), h / 2 - c.height_cm * math.tan(ax), c.height_cm])
    target = np.array([w / 2, h / 2, 0.0])
    return look_at(K, eye, target, np.array([0.0, 1.0, 0.0]))


def marker_texture(dictionary: str, marker_id: int, module_px: int = 16) -> np.ndarray:
    """The marker with its white quiet zone, grey 3-channel image."""
    d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary))
    inner = cv2.aruco.generateImageMarker(d, marker_id, MARKER_MODULES * module_px)
    q = QUIET_MODULES * module_px
    img = cv2.copyMakeBorder(inner, q, q, q, q, cv2.BORDER_CONSTANT, value=255)
    return cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)


def _texture_corners(tex: np.ndarray) -> np.ndarray:
    s = tex.shape[0] - 0.5  # pixel centres are at integer coordinates: the edges lie half a pixel out
    return np.array([[-0.5, -0.5], [s, -0.5], [s, s], [-0.5, s]], dtype=np.float32)


def _paste(frame: np.ndarray, tex: np.ndarray, px: np.ndarray, supersample: int = 4) -> None:
    """Warp `tex` onto the image quadrilateral px (4, 2) (texture corner order TL, TR, BR, BL),
    rendered at `supersample` times the resolution and area-averaged down (a camera's pixels
    integrate light over their area; plain bilinear sampling would leave jagged edges)."""
    x0, y0 = np.floor(px.min(axis=0)).astype(int) - 2
    x1, y1 = np.ceil(px.max(axis=0)).astype(int) + 2
    x0, y0 = max(x0, 0), max(y0, 0)
    x1, y1 = min(x1, frame.shape[1]), min(y1, frame.shape[0])
    if x1 <= x0 or y1 <= y0:
        return
    ss = supersample
    # pixel centres: image pixel i covers [i - 0.5, i + 0.5]; supersampled pixel j of it sits at
    # i - 0.5 + (j + 0.5) / ss
    dst = ((px - [x0, y0]) + 0.5) * ss - 0.5
    H = cv2.getPerspectiveTransform(_texture_corners(tex), dst.astype(np.float32))
    size = ((x1 - x0) * ss, (y1 - y0) * ss)
    big = cv2.warpPerspective(tex, H, size, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    alpha = cv2.warpPerspective(
        np.full(tex.shape[:2], 255, np.uint8), H, size, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT
    )
    small = cv2.resize(big, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA).astype(np.float32)
    a = cv2.resize(alpha, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA).astype(np.float32)[..., None] / 255
    roi = frame[y0:y1, x0:x1].astype(np.float32)
    frame[y0:y1, x0:x1] = np.clip(roi * (1 - a) + small * a + 0.5, 0, 255).astype(np.uint8)


def render_background(scene: SynthScene, cam: Camera) -> np.ndarray:
    """The empty arena: a textured floor, the walls' footprint, obstacles and the floor markers."""
    c = scene.camera
    rng = np.random.default_rng(scene.seed + 7)
    img = np.full((c.height, c.width, 3), 150, np.uint8)
    ppc = 4.0  # floor plan pixels per cm
    w, h = scene.arena_cm
    margin = 40.0
    plan_w, plan_h = int((w + 2 * margin) * ppc), int((h + 2 * margin) * ppc)
    small = rng.normal(0, 1, (plan_h // 40 + 2, plan_w // 40 + 2))
    tone = cv2.resize(small, (plan_w, plan_h), interpolation=cv2.INTER_CUBIC)
    plan = cv2.cvtColor(np.clip(185 + 10 * tone, 0, 255).astype(np.uint8), cv2.COLOR_GRAY2BGR)

    def to_plan(p: np.ndarray) -> np.ndarray:  # arena cm -> plan pixel (y down)
        p = np.atleast_2d(p)
        return np.stack([(p[:, 0] + margin) * ppc, (h + margin - p[:, 1]) * ppc], axis=1)

    wall = to_plan(np.array([[-5.0, -5.0], [w + 5, -5], [w + 5, h + 5], [-5, h + 5]]))
    inner = to_plan(np.array([[0.0, 0.0], [w, 0], [w, h], [0, h]]))
    cv2.fillPoly(plan, [wall.astype(np.int32)], (70, 70, 80))
    cv2.fillPoly(plan, [inner.astype(np.int32)], (0, 0, 0))
    plan_floor = np.clip(185 + 10 * tone, 0, 255).astype(np.uint8)
    mask = np.zeros(plan.shape[:2], np.uint8)
    cv2.fillPoly(mask, [inner.astype(np.int32)], 255)
    plan[mask > 0] = cv2.cvtColor(plan_floor, cv2.COLOR_GRAY2BGR)[mask > 0]
    for o in scene.obstacles:
        cv2.fillPoly(plan, [to_plan(obstacle_polygon(o)).astype(np.int32)], (60, 90, 120))
    # the plan (z = 0) seen by the camera: homography plan pixel -> image pixel
    src = np.array([[0, 0], [w, 0], [w, h], [0, h]], dtype=float)
    dst = cam.project(np.concatenate([src, np.zeros((4, 1))], axis=1)).astype(np.float32)
    H = cv2.getPerspectiveTransform(to_plan(src).astype(np.float32), dst)
    cv2.warpPerspective(
        plan, H, (c.width, c.height), dst=img, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_TRANSPARENT
    )
    for m in arena_markers(scene.arena_cm):  # straight into the image, like the robots' markers
        full = m.size_cm * (MARKER_MODULES + 2 * QUIET_MODULES) / MARKER_MODULES
        corners = marker_corners(m.center_cm, full, m.yaw_deg)
        _paste(img, marker_texture(scene.dictionary, m.id), cam.project(np.concatenate([corners, np.zeros((4, 1))], 1)))
    return img


def render_frame(
    bg: np.ndarray,
    scene: SynthScene,
    cam: Camera,
    poses: dict[str, np.ndarray],
    textures: dict[str, np.ndarray],
    hidden: set[str],
    ghosts: dict[str, np.ndarray],
) -> np.ndarray:
    """One camera image: the background with each robot's body and marker at its pose."""
    frame = bg.copy()
    for r in scene.robots:
        name = r.spec.name
        pose = poses[name]
        body = to_world(pose, np.asarray(r.spec.footprint_cm))
        z = r.spec.marker_height_cm - 1.0
        px = cam.project(np.concatenate([body, np.full((len(body), 1), z)], axis=1))
        cv2.fillPoly(frame, [np.round(px * 16).astype(np.int32)], (40, 60, 140), lineType=cv2.LINE_AA, shift=4)
        if name in hidden:
            continue
        spots = [pose] + ([ghosts[name]] if name in ghosts else [])
        for p in spots:
            c, ang = marker_from_robot(r.spec, p)
            full = r.spec.marker_size_cm * (MARKER_MODULES + 2 * QUIET_MODULES) / MARKER_MODULES
            corners = marker_corners((float(c[0]), float(c[1])), full, math.degrees(ang))
            q = cam.project(np.concatenate([corners, np.full((4, 1), r.spec.marker_height_cm)], axis=1))
            _paste(frame, textures[name], q)
    return frame


def scene_meta(scene: SynthScene, cam: Camera, video: str = "video.mp4") -> dict[str, Any]:
    """recording.json for a scene (the truth's camera intrinsics; dist zero)."""
    return recording_meta(
        kind=scene.kind,
        protocol=scene.protocol,
        arena_cm=scene.arena_cm,
        obstacles=scene.obstacles,
        K=cam.K,
        dist=[0, 0, 0, 0, 0],
        video=video,
        dictionary=scene.dictionary,
        arena_markers=arena_markers(scene.arena_cm),
        robots={r.spec.name: r.spec for r in scene.robots},
    )


@dataclass
class SynthTruth:
    """What really happened in a synthetic recording (board clock + offset = host clock)."""

    t_host: np.ndarray
    poses: dict[str, np.ndarray]
    camera: Camera
    telemetry: dict[str, Telemetry] = field(default_factory=dict)

    def pose_at(self, robot: str, t_host: np.ndarray) -> np.ndarray:
        return _interp_poses(self.t_host, self.poses[robot], np.asarray(t_host))


def write_synthetic(
    scene: SynthScene, out: str | Path, progress: Callable[[int, int], None] | None = None
) -> SynthTruth:
    """Write a recording directory for `scene`; returns the truth.

    The video is written under a temporary name and renamed last, so an interrupted write never
    leaves a directory that looks complete.
    """
    root = Path(out)
    rng = np.random.default_rng(scene.seed)
    link = scene.link
    t, poses = simulate_motion(scene)
    rows = simulate_telemetry(scene, t, poses, rng)
    cam = scene_camera(scene)
    rec = RecordingWriter(root, scene_meta(scene, cam))
    for _, row in rows:
        rec.telemetry(row, row.split(",", 2)[1])
    c = scene.camera
    bg = render_background(scene, cam)
    textures = {r.spec.name: marker_texture(scene.dictionary, r.spec.marker_id) for r in scene.robots}
    noise = [rng.normal(0, c.noise_sd, bg.shape).astype(np.int16) for _ in range(4)] if c.noise_sd > 0 else []
    tmp = root / ".video.tmp.mp4"
    fourcc = cv2.VideoWriter_fourcc(*"mp4v")  # type: ignore[attr-defined]
    writer = cv2.VideoWriter(str(tmp), fourcc, c.fps, (c.width, c.height))
    if not writer.isOpened():
        raise RuntimeError("OpenCV cannot write mp4v video here")
    n = int(scene.length_s * c.fps)
    hidden_left = {r.spec.name: 0 for r in scene.robots}
    cam_latency = c.latency_s + float(scene.reality.unmodelled.get("camera_latency_s", 0.0))
    k = 0
    for i in range(n):
        if rng.random() < c.p_skip:
            continue
        ts = i / c.fps + rng.uniform(-c.jitter_s, c.jitter_s)
        world_t = max(0.0, ts - cam_latency)
        at = {nm: _interp_poses(t, p, np.array([world_t]))[0] for nm, p in poses.items()}
        hidden, ghosts = set(), {}
        for r in scene.robots:
            nm = r.spec.name
            if hidden_left[nm] == 0 and rng.random() < r.p_occluded:
                hidden_left[nm] = int(rng.integers(2, 9))
            if hidden_left[nm] > 0:
                hidden.add(nm)
                hidden_left[nm] -= 1
            if rng.random() < r.p_ghost:
                w, h = scene.arena_cm
                ghosts[nm] = np.array(
                    [rng.uniform(30, w - 30), rng.uniform(30, h - 30), rng.uniform(-math.pi, math.pi)]
                )
        img = render_frame(bg, scene, cam, at, textures, hidden, ghosts)
        if c.blur_sigma > 0:
            img = cv2.GaussianBlur(img, (0, 0), c.blur_sigma)
        if noise:
            img = np.clip(img.astype(np.int16) + noise[k % len(noise)], 0, 255).astype(np.uint8)
        writer.write(img)
        if rng.random() >= c.p_row_lost:
            rec.frame(k, ts + link.clock_offset_s)
        k += 1
        if progress:
            progress(i + 1, n)
    writer.release()
    rec.close()
    tmp.replace(root / "video.mp4")
    return SynthTruth(t_host=t + link.clock_offset_s, poses=poses, camera=cam)


def with_camera(scene: SynthScene, **changes: Any) -> SynthScene:
    return replace(scene, camera=replace(scene.camera, **changes))


__all__ = [
    "COMMANDS",
    "SynthCamera",
    "SynthLink",
    "SynthRobot",
    "SynthScene",
    "SynthTruth",
    "arena_markers",
    "default_robot",
    "protocol_scene",
    "write_synthetic",
]
