"""A camera the tracker was not built from: a real lens, exposure blur, uneven light.

The twin's default camera is `calibration.synth`'s renderer, which projects with the same
pinhole model and marker geometry the tracker inverts. This one shares none of that code: it
renders by casting every pixel's ray through a distorting lens (radial k1 k2 k3, tangential p1
p2; OpenCV's iterative `undistortPoints` gives each pixel's ray) onto the floor plane and onto each
robot's marker plane, and reads what is there: the printed floor markers, or a robot's plate
with its marker. A frame averages renders over the exposure (motion blur), is lit unevenly
(vignetting and a gradient across the arena) and gets sensor noise. It is monochrome, as many
lab cameras are.

The marker convention is the recording spec's (a marker's x-axis points to the top edge of
its image, `size_cm` is the side of its black square), worked out here from the printed image,
not taken from `calibration.geometry`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from calibration.recording import ArenaMarker, RobotSpec

FLOOR_GREY = 185
PLATE_GREY = 70  # the robot's top plate around its marker's white quiet zone
QUIET = 1.5  # the white square a robot marker is printed on, in marker sides
PLATE = 2.4  # the robot's top plate, in marker sides


@dataclass(frozen=True, kw_only=True)
class LensSpec:
    """Intrinsics (px), distortion (OpenCV's k1 k2 p1 p2 k3), pose (height above the arena centre in
    cm, tilt about the image x and y axes and turn about the vertical in degrees), exposure (s) with
    the renders averaged over it, light falling by `vignette` at the corners and by `gradient` from
    one side of the image to the other, and sensor noise (grey levels)."""

    width: int = 1280
    height: int = 720
    fx: float = 760.0
    fy: float = 756.0
    cx: float = 652.0
    cy: float = 353.0
    dist: tuple[float, float, float, float, float] = (-0.30, 0.11, 0.0008, -0.0005, -0.018)
    height_cm: float = 300.0
    tilt_deg: tuple[float, float] = (3.0, -2.0)
    turn_deg: float = 1.5
    exposure_s: float = 0.012
    blur_samples: int = 3
    vignette: float = 0.35
    gradient: float = 0.3
    noise_sd: float = 2.5

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


def _rot(axis: int, deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    i, j = [(1, 2), (0, 2), (0, 1)][axis]
    r = np.eye(3)
    r[i, i] = r[j, j] = c
    r[i, j], r[j, i] = -s, s
    return r


def marker_image(dictionary: str, marker_id: int, side_px: int) -> np.ndarray:
    """The marker as printed: its black square `side_px` wide (OpenCV's image of it)."""
    d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary))
    return cv2.aruco.generateImageMarker(d, marker_id, side_px)


class LensCamera:
    """Renders the arena as seen through `spec` for given robot poses (x, y cm, yaw rad)."""

    def __init__(
        self,
        spec: LensSpec,
        arena_cm: tuple[float, float],
        arena_markers: tuple[ArenaMarker, ...],
        robots: dict[str, RobotSpec],
        dictionary: str,
        seed: int = 0,
    ):
        self.spec, self.arena_cm, self.robots = spec, arena_cm, robots
        w, h = spec.width, spec.height
        # world -> camera: looking straight down (image x along +x, image y along -y), then tilted
        down = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
        self.R = _rot(0, spec.tilt_deg[0]) @ _rot(1, spec.tilt_deg[1]) @ _rot(2, spec.turn_deg) @ down
        self.C = np.array([arena_cm[0] / 2, arena_cm[1] / 2, spec.height_cm])
        uv = np.stack(np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64)), -1)
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-9)
        norm = cv2.undistortPoints(uv.reshape(-1, 1, 2), spec.K, np.array(spec.dist), None, None, None, crit)
        rays_cam = np.concatenate([norm.reshape(-1, 2), np.ones((w * h, 1))], axis=1)
        self.rays = (rays_cam @ self.R).reshape(h, w, 3)  # R^T applied to each row
        self.floor = self._floor(arena_markers, dictionary)
        self.planes = {n: self._plane(r.marker_height_cm) for n, r in robots.items()}
        self.textures = {n: self._robot_texture(dictionary, r.marker_id, r.marker_size_cm) for n, r in robots.items()}
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        r2 = ((xx - w / 2) ** 2 + (yy - h / 2) ** 2) / ((w / 2) ** 2 + (h / 2) ** 2)
        self.light = ((1 - spec.vignette * r2) * (1 - spec.gradient / 2 + spec.gradient * xx / w)).astype(np.float32)
        rng = np.random.default_rng(seed)
        self.noise = [rng.normal(0, spec.noise_sd, (h, w)).astype(np.float32) for _ in range(4)]
        self.count = 0

    def _plane(self, z_cm: float) -> tuple[np.ndarray, np.ndarray]:
        """Where each pixel's ray meets the horizontal plane at height z (arena cm)."""
        s = (z_cm - self.C[2]) / self.rays[..., 2]
        return (self.C[0] + s * self.rays[..., 0]).astype(np.float32), (self.C[1] + s * self.rays[..., 1]).astype(
            np.float32
        )

    def _texture(self, img: np.ndarray, side_cm: float) -> np.ndarray:
        """A texture blurred to about the camera's sampling of it: each camera pixel samples the
        texture once, so a sharp texture would alias (edges and corners off by up to a pixel)."""
        cam_px_per_cm = self.spec.fx / self.spec.height_cm
        tex_px_per_cm = img.shape[0] / side_cm
        return cv2.GaussianBlur(img, (0, 0), max(0.5 * tex_px_per_cm / cam_px_per_cm, 0.3)).astype(np.float32)

    def _box(self, centre: tuple[float, float], half: float, z_cm: float) -> tuple[int, int, int, int] | None:
        """The pixel rows and columns (r0, r1, c0, c1) that can see a square of half-side `half`
        around `centre` at height z: its corners projected through the lens, with a margin."""
        r = half * 1.45
        pts = np.array([[centre[0] + a, centre[1] + b, z_cm] for a in (-r, r) for b in (-r, r)])
        rvec, _ = cv2.Rodrigues(self.R)
        px, _ = cv2.projectPoints(pts, rvec, -self.R @ self.C, self.spec.K, np.array(self.spec.dist))
        px = px.reshape(-1, 2)
        m = 4
        c0, r0 = np.floor(px.min(axis=0)).astype(int) - m
        c1, r1 = np.ceil(px.max(axis=0)).astype(int) + m
        h, w = self.spec.height, self.spec.width
        r0, c0, r1, c1 = max(r0, 0), max(c0, 0), min(r1, h), min(c1, w)
        return None if r1 <= r0 or c1 <= c0 else (int(r0), int(r1), int(c0), int(c1))

    def _paint(self, out: np.ndarray, at: tuple[int, int, int, int], X: np.ndarray, Y: np.ndarray,
               centre: tuple[float, float], yaw: float, half: float, tex: np.ndarray, z_cm: float) -> None:
        """Paint a square texture (2 * half cm wide, its top edge facing `yaw` rad, seen from above)
        centred at `centre` on the plane at height z whose points the pixels see at (X, Y) cm.
        `out` holds the image rows and columns `at` = (r0, r1, c0, c1)."""
        box = self._box(centre, half, z_cm)
        if box is None:
            return
        r0, r1 = max(box[0], at[0]), min(box[1], at[1])
        c0, c1 = max(box[2], at[2]), min(box[3], at[3])
        if r1 <= r0 or c1 <= c0:
            return
        dx, dy = X[r0:r1, c0:c1] - centre[0], Y[r0:r1, c0:c1] - centre[1]
        c, s = math.cos(yaw), math.sin(yaw)
        lx, ly = c * dx + s * dy, -s * dx + c * dy  # in the square's frame (x to its top edge)
        n = tex.shape[0]
        # image row 0 is the top edge (+x); image column 0 is the left (+y, seen from above);
        # texture pixel j covers [j, j + 1) of n, its centre at j + 0.5
        u = ((half - ly) / (2 * half) * n - 0.5).astype(np.float32)
        v = ((half - lx) / (2 * half) * n - 0.5).astype(np.float32)
        patch = cv2.remap(tex, u, v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        inside = (np.abs(lx) <= half) & (np.abs(ly) <= half)
        region = out[r0 - at[0] : r1 - at[0], c0 - at[2] : c1 - at[2]]
        region[inside] = patch[inside]

    def _floor(self, markers: tuple[ArenaMarker, ...], dictionary: str) -> np.ndarray:
        """The floor as the camera sees it: grey inside the arena, darker outside, with the floor
        markers printed on white squares."""
        X, Y = self._plane(0.0)
        aw, ah = self.arena_cm
        inside = (X >= 0) & (aw >= X) & (Y >= 0) & (ah >= Y)
        floor = np.where(inside, float(FLOOR_GREY), 90.0).astype(np.float32)
        for m in markers:
            side_px = 120
            img = marker_image(dictionary, m.id, side_px)
            pad = side_px // 4
            quiet = cv2.copyMakeBorder(img, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=255)
            half = m.size_cm / 2 * quiet.shape[0] / side_px
            self._paint(floor, (0, floor.shape[0], 0, floor.shape[1]), X, Y, m.center_cm, math.radians(m.yaw_deg),
                        half, self._texture(quiet, 2 * half), 0.0)
        return floor

    def _robot_texture(self, dictionary: str, marker_id: int, marker_size_cm: float, side_px: int = 96) -> np.ndarray:
        """A robot's top: its marker on a white square on a darker plate (PLATE sides wide)."""
        n = int(round(side_px * PLATE))
        tex = np.full((n, n), PLATE_GREY, np.uint8)
        q = int(round(side_px * QUIET))
        a = (n - q) // 2
        tex[a : a + q, a : a + q] = 255
        b = (n - side_px) // 2
        tex[b : b + side_px, b : b + side_px] = marker_image(dictionary, marker_id, side_px)
        return self._texture(tex, marker_size_cm * n / side_px)

    def _marker(self, name: str, pose: np.ndarray) -> tuple[tuple[float, float], float, float]:
        """Robot `name`'s plate at pose (x, y cm, yaw rad): centre (the robot's position plus the
        marker offset turned by its yaw), yaw of the marker's top edge, and half-side (cm)."""
        spec = self.robots[name]
        c, s = math.cos(pose[2]), math.sin(pose[2])
        ox, oy = spec.marker_offset_cm
        centre = (pose[0] + c * ox - s * oy, pose[1] + s * ox + c * oy)
        half = spec.marker_size_cm / 2 * PLATE
        return centre, pose[2] + math.radians(spec.marker_yaw_deg), half

    def render(self, poses_over_exposure: list[dict[str, np.ndarray]]) -> np.ndarray:
        """One BGR frame (grey in all channels): each robot averaged over its poses during the
        exposure (only the pixels that can see a robot are rendered more than once)."""
        img = self.floor.copy()
        for name, spec in self.robots.items():
            poses = [p[name] for p in poses_over_exposure if name in p]
            marks = [self._marker(name, pose) for pose in poses]
            boxes = [b for m in marks if (b := self._box(m[0], m[2], spec.marker_height_cm)) is not None]
            if not boxes:
                continue
            at = (min(b[0] for b in boxes), max(b[1] for b in boxes), min(b[2] for b in boxes),
                  max(b[3] for b in boxes))
            X, Y = self.planes[name]
            acc = np.zeros((at[1] - at[0], at[3] - at[2]), np.float32)
            for centre, yaw, half in marks:
                buf = img[at[0] : at[1], at[2] : at[3]].copy()
                self._paint(buf, at, X, Y, centre, yaw, half, self.textures[name], spec.marker_height_cm)
                acc += buf
            img[at[0] : at[1], at[2] : at[3]] = acc / len(marks)
        img *= self.light
        img += self.noise[self.count % len(self.noise)]
        self.count += 1
        return cv2.cvtColor(np.clip(img, 0, 255).astype(np.uint8), cv2.COLOR_GRAY2BGR)
