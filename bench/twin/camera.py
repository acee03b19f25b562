"""The twin's overhead camera: the synthetic renderer in real time, served as MJPEG over HTTP.

Endpoints (localhost): `/stream.mjpg` (multipart JPEG, what OpenCV opens like an IP camera),
`/frame.jpg` (the newest frame), `/state` (JSON: time, every robot's true pose and every board's
clock origin), and `/place?pred=x,y,yaw&prey=x,y,yaw` (put robots somewhere, as a person would
between trials).

The camera has a fixed pipeline latency, as a real one does: a frame shows the world at its
exposure time and is published exactly `latency_s` later (later still only if rendering took
longer). Each part of the stream carries `X-Frame` (a counter: gaps are frames the reader
missed), `X-Timestamp` (the host monotonic time it was published) and `X-Exposure` (the world
time it shows): the truth against which a recorder's timestamps are measured.
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any
from urllib.parse import parse_qs, urlparse

import cv2
import numpy as np

from bench.twin.independent import IndependentWorld
from bench.twin.lens import LensCamera, LensSpec
from bench.twin.world import TwinWorld
from calibration.synth import (
    SynthCamera,
    SynthRobot,
    SynthScene,
    arena_markers,
    marker_texture,
    render_background,
    render_frame,
    scene_camera,
)

BOUNDARY = "gapbenchframe"
LIGHT_AT_CM = (-12.5, 0.0)  # the robots' lamp (light1), in the robot's frame: on the tail, clear of the marker
LIGHT_RADIUS_CM = 1.2
LAMP_OFF, LAMP_ON = 35.0, 255.0  # grey levels of the lamp's disc
COUNTER_BITS = 24
COUNTER_BLOCK_PX = 8


def draw_counter(img: np.ndarray, n: int) -> None:
    """Write `n` into the image's top-left corner as 24 black/white 8x8 blocks (least bit first),
    so a reader that only sees decoded images (OpenCV on the stream) can tell which frame it got."""
    b = COUNTER_BLOCK_PX
    for i in range(COUNTER_BITS):
        img[b : 2 * b, b * (i + 1) : b * (i + 2)] = 255 if (n >> i) & 1 else 0


def read_counter(img: np.ndarray) -> int:
    """The counter `draw_counter` wrote (from the middle of each block, grey or colour)."""
    b = COUNTER_BLOCK_PX
    grey = img if img.ndim == 2 else img.mean(axis=2)
    bits = [grey[b + b // 2, b * (i + 1) + b // 2] > 127 for i in range(COUNTER_BITS)]
    return sum(1 << i for i, bit in enumerate(bits) if bit)


class TwinCamera:
    """Renders the world at `fps` into JPEG frames; `latency_s` = unmodelled camera_latency_s."""

    def __init__(self, world: TwinWorld | IndependentWorld, camera: SynthCamera, dictionary: str = "DICT_4X4_50",
                 quality: int = 90, stamp_frames: bool = False, lens: LensSpec | None = None):
        self.world = world
        self.scene = SynthScene(
            reality=world.env,
            robots=tuple(SynthRobot(spec=r.spec, schedule=[], start=(0, 0, 0)) for r in world.robots.values()),
            arena_cm=world.arena_cm,
            obstacles=world.obstacles,
            camera=camera,
            dictionary=dictionary,
        )
        self.cam = scene_camera(self.scene)
        self.bg = render_background(self.scene, self.cam)
        self.textures = {n: marker_texture(dictionary, r.spec.marker_id) for n, r in world.robots.items()}
        rng = np.random.default_rng(5)
        self.noise = [np.clip(rng.normal(0, camera.noise_sd, self.bg.shape), 0, 255).astype(np.uint8) for _ in range(4)]
        self.latency = camera.latency_s  # the pipeline's: exposure -> publish
        self.hidden_latency = float(world.env.unmodelled.get("camera_latency_s", 0.0))  # shown older still
        self.quality = quality
        self.cond = threading.Condition()
        self.jpeg: bytes = b""
        self.count = 0
        self.published_t = 0.0
        self.exposure_t = 0.0
        self.stamp_frames = stamp_frames  # draw each frame's X-Frame number into it (draw_counter)
        self.rendered = 0
        # the independent lens camera (bench.twin.lens) instead of the synthetic renderer
        self.lens = None if lens is None else LensCamera(
            lens, world.arena_cm, arena_markers(world.arena_cm), {n: r.spec for n, r in world.robots.items()},
            dictionary,
        )
        self.stop = threading.Event()
        # each robot's lights at a host time (a string of 8 '0'/'1', light1 first); start_twin sets it
        self.lights: dict[str, Callable[[float], str]] = {}

    def render(self, t: float) -> np.ndarray:
        if self.lens is not None:  # the exposure ends at t; the frame shows its middle
            spec = self.lens.spec
            n = max(spec.blur_samples, 1)
            at = [t - self.hidden_latency - spec.exposure_s * (1 - k / max(n - 1, 1)) for k in range(n)]
            img = self.lens.render([self.world.poses_at(a) for a in at])
        else:
            at = [t - self.hidden_latency]
            img = render_frame(self.bg, self.scene, self.cam, self.world.poses_at(at[0]), self.textures, set(), {})
            if self.scene.camera.blur_sigma > 0:
                img = cv2.GaussianBlur(img, (0, 0), self.scene.camera.blur_sigma)
            img = cv2.add(img, self.noise[self.count % len(self.noise)])
        self._lamps(img, at)
        return img

    def _project(self, pts: np.ndarray) -> np.ndarray:
        """Arena points (n, 3) to pixels through this camera (the lens camera's own model if any)."""
        if self.lens is None:
            return self.cam.project(pts)
        lens = self.lens
        rvec, _ = cv2.Rodrigues(lens.R)
        px, _ = cv2.projectPoints(pts.reshape(-1, 1, 3), rvec, -lens.R @ lens.C, lens.spec.K, np.array(lens.spec.dist))
        return px.reshape(-1, 2)

    def _lamps(self, img: np.ndarray, at: list[float]) -> None:
        """Each robot's lamp (light1) as a disc on its tail, lit for the part of the exposure `at`
        (host times sampled over it) that its board had the light on."""
        if not self.lights:
            return
        poses = self.world.poses_at(at[len(at) // 2])
        for name, lights_at in self.lights.items():
            pose = poses.get(name)
            if pose is None:
                continue
            lit = sum(lights_at(a)[0] == "1" for a in at) / len(at)
            c, s_ = math.cos(pose[2]), math.sin(pose[2])
            x = pose[0] + c * LIGHT_AT_CM[0] - s_ * LIGHT_AT_CM[1]
            y = pose[1] + s_ * LIGHT_AT_CM[0] + c * LIGHT_AT_CM[1]
            z = self.world.robots[name].spec.marker_height_cm
            px = self._project(np.array([[x, y, z], [x + LIGHT_RADIUS_CM, y, z]]))
            r = float(np.hypot(*(px[1] - px[0])))
            level = LAMP_OFF + lit * (LAMP_ON - LAMP_OFF)
            centre = (int(round(px[0][0] * 16)), int(round(px[0][1] * 16)))
            cv2.circle(img, centre, int(round(r * 16)), (level, level, level), -1, cv2.LINE_AA, shift=4)

    def _publish(self, exposure: float, jpeg: bytes) -> None:
        with self.cond:
            self.jpeg = jpeg
            self.count += 1
            self.exposure_t = exposure
            self.published_t = time.monotonic()
            self.cond.notify_all()

    def run(self) -> None:
        period = 1.0 / self.scene.camera.fps
        nxt = time.monotonic()
        pipeline: deque[tuple[float, float, bytes]] = deque()  # (publish at, exposure, jpeg)
        while not self.stop.is_set():
            now = time.monotonic()
            while pipeline and pipeline[0][0] <= now:
                _, exposure, jpeg = pipeline.popleft()
                self._publish(exposure, jpeg)
            wake = min(nxt, pipeline[0][0]) if pipeline else nxt
            if now < wake:
                time.sleep(wake - now)
                continue
            if now < nxt:
                continue
            nxt += period
            if nxt < now:  # fell behind: skip exposures rather than queue them
                nxt = now + period
            img = self.render(now)
            self.rendered += 1  # frames are published in order, so this is its X-Frame number
            if self.stamp_frames:
                draw_counter(img, self.rendered)
            ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, self.quality])
            if ok:
                shown = now - self.hidden_latency - (self.lens.spec.exposure_s / 2 if self.lens is not None else 0.0)
                pipeline.append((now + self.latency, shown, buf.tobytes()))

    def next_frame(self, after: int, timeout: float = 2.0) -> tuple[int, bytes, float, float]:
        """(counter, JPEG, publish time, exposure time) of the first frame after `after`."""
        with self.cond:
            self.cond.wait_for(lambda: self.count > after or self.stop.is_set(), timeout)
            return self.count, self.jpeg, self.published_t, self.exposure_t


def _parse_pose(text: str) -> tuple[float, float, float]:
    x, y, yaw = (float(v) for v in text.split(","))
    if not all(math.isfinite(v) for v in (x, y, yaw)):
        raise ValueError(text)
    return x, y, yaw


def make_server(
    camera: TwinCamera,
    host: str = "127.0.0.1",
    port: int = 0,
    extra: dict[str, bytes] | None = None,
    board_t0: Callable[[], dict[str, float]] | dict[str, float] | None = None,
    board_state: Callable[[], dict[str, dict[str, Any]]] | None = None,
) -> ThreadingHTTPServer:
    """The HTTP server (not started); `board_t0` gives each board's clock origin (host monotonic s)
    for `/state`, or a function giving them as they are known at the time asked."""
    files = extra or {}

    class Handler(BaseHTTPRequestHandler):
        def log_message(self, *args: Any) -> None:  # quiet
            return

        def _send(self, code: int, body: bytes, ctype: str) -> None:
            self.send_response(code)
            self.send_header("Content-Type", ctype)
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        def do_GET(self) -> None:  # noqa: N802 - http.server's name
            url = urlparse(self.path)
            if url.path == "/stream.mjpg":
                self.send_response(200)
                self.send_header("Content-Type", f"multipart/x-mixed-replace; boundary={BOUNDARY}")
                self.send_header("Cache-Control", "no-cache")
                self.end_headers()
                seen = camera.count
                try:
                    while not camera.stop.is_set():
                        seen, jpeg, published, exposure = camera.next_frame(seen)
                        if not jpeg:
                            continue
                        self.wfile.write(
                            f"--{BOUNDARY}\r\nContent-Type: image/jpeg\r\nContent-Length: {len(jpeg)}\r\n"
                            f"X-Frame: {seen}\r\nX-Timestamp: {published:.6f}\r\nX-Exposure: {exposure:.6f}\r\n\r\n"
                            .encode()
                            + jpeg
                            + b"\r\n"
                        )
                        self.wfile.flush()
                except (BrokenPipeError, ConnectionResetError):
                    return
            elif url.path == "/frame.jpg":
                _, jpeg, _, _ = camera.next_frame(camera.count - 1)
                self._send(200, jpeg, "image/jpeg")
            elif url.path == "/state":
                poses = camera.world.poses()
                doc = {
                    "t": time.monotonic(),
                    "robots": {n: [float(p[0]), float(p[1]), math.degrees(float(p[2]))] for n, p in poses.items()},
                    "board_t0": (board_t0() if callable(board_t0) else board_t0) or {},
                    # what each board does now (program state and the motor words in effect), seen
                    # without a host line, so a watchdog's silence is not broken by looking
                    "boards": board_state() if board_state is not None else {},
                }
                self._send(200, json.dumps(doc).encode(), "application/json")
            elif url.path == "/place":
                q = parse_qs(url.query)
                try:
                    placed = {n: _parse_pose(v[0]) for n, v in q.items()}
                    unknown = set(placed) - set(camera.world.robots)
                    if unknown:
                        raise ValueError(f"unknown robot {sorted(unknown)[0]}")
                except ValueError as exc:
                    self._send(400, f"bad pose: {exc}\n".encode(), "text/plain")
                    return
                camera.world.place(placed)
                self._send(200, b"placed\n", "text/plain")
            elif url.path.lstrip("/") in files:
                self._send(200, files[url.path.lstrip("/")], "text/plain")
            else:
                self._send(404, b"not found\n", "text/plain")

    server = ThreadingHTTPServer((host, port), Handler)
    server.daemon_threads = True
    return server
