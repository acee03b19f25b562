"""Synthetic footage of a ChArUco board through a known lens: the truth for `camera calibrate`.

An independent oracle: it shares no code with `bench.camcal`. Each pixel's ray comes from
inverting the lens model here (radial k1 k2 k3 and tangential p1 p2 in OpenCV's convention,
inverted by fixed-point iteration in numpy), meets the board's plane at its pose, and reads the
board as OpenCV draws it (`CharucoBoard.generateImage`, the reference picture of the pattern).
Frames are rendered at twice the resolution and averaged down (anti-aliasing), with sensor noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class Lens:
    width: int = 1280
    height: int = 720
    fx: float = 900.0
    fy: float = 896.0
    cx: float = 648.0
    cy: float = 352.0
    dist: tuple[float, float, float, float, float] = (-0.35, 0.13, 0.0007, -0.0004, -0.025)


def _undistort(xd: np.ndarray, yd: np.ndarray, dist: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Normalised distorted coordinates -> undistorted, by iterating x = (xd - dx(x)) / radial(x)."""
    k1, k2, p1, p2, k3 = dist
    x, y = xd.copy(), yd.copy()
    for _ in range(60):
        r2 = x * x + y * y
        rad = 1 + k1 * r2 + k2 * r2 * r2 + k3 * r2 ** 3
        dx = 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        dy = p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        x, y = (xd - dx) / rad, (yd - dy) / rad
    return x, y


def _rot(rx: float, ry: float, rz: float) -> np.ndarray:
    cx, sx, cy, sy, cz, sz = (math.cos(rx), math.sin(rx), math.cos(ry), math.sin(ry), math.cos(rz), math.sin(rz))
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


class BoardFilm:
    """Renders the board (squares, square_mm, marker_mm, dictionary) through `lens` at poses."""

    def __init__(self, lens: Lens, squares: tuple[int, int], square_mm: float, marker_mm: float, dictionary: str):
        self.lens = lens
        d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary))
        board = cv2.aruco.CharucoBoard(squares, square_mm, marker_mm, d)
        self.px_per_mm = 8.0
        self.size_mm = (squares[0] * square_mm, squares[1] * square_mm)
        tex = board.generateImage((int(self.size_mm[0] * self.px_per_mm), int(self.size_mm[1] * self.px_per_mm)),
                                  marginSize=0, borderBits=1)
        self.tex = cv2.GaussianBlur(tex, (0, 0), 1.2).astype(np.float32)
        s = 2  # supersampling
        u, v = np.meshgrid((np.arange(lens.width * s) + 0.5) / s - 0.5, (np.arange(lens.height * s) + 0.5) / s - 0.5)
        xn, yn = _undistort((u - lens.cx) / lens.fx, (v - lens.cy) / lens.fy, lens.dist)
        self.rays = np.stack([xn, yn, np.ones_like(xn)], axis=-1)
        self.s = s

    def pose(self, centre_px: tuple[float, float], distance_mm: float, tilt: tuple[float, float],
             spin: float) -> tuple[np.ndarray, np.ndarray]:
        """R, t (board -> camera) placing the board's centre on the ray through `centre_px` (an
        undistorted pixel) at `distance_mm`, tilted (rad) about x and y and turned by `spin`."""
        lens = self.lens
        ray = np.array([(centre_px[0] - lens.cx) / lens.fx, (centre_px[1] - lens.cy) / lens.fy, 1.0])
        R = _rot(tilt[0], tilt[1], spin)
        centre = ray / np.linalg.norm(ray) * distance_mm
        t = centre - R @ np.array([self.size_mm[0] / 2, self.size_mm[1] / 2, 0.0])
        return R, t

    def render(self, R: np.ndarray, t: np.ndarray, rng: np.random.Generator, noise: float = 2.0) -> np.ndarray:
        """A grey frame: background 110, the board where its plane is in front of the camera."""
        H = np.column_stack([R[:, 0], R[:, 1], t])  # board (x, y, 1) mm -> camera ray
        bxyw = self.rays @ np.linalg.inv(H).T
        w = bxyw[..., 2]
        bx, by = bxyw[..., 0] / w, bxyw[..., 1] / w
        mx = (bx * self.px_per_mm - 0.5).astype(np.float32)
        my = (by * self.px_per_mm - 0.5).astype(np.float32)
        img = cv2.remap(self.tex, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=110.0)
        img[w <= 0] = 110.0
        img = 30 + img * 0.8  # print contrast under room light
        img = cv2.resize(img, (self.lens.width, self.lens.height), interpolation=cv2.INTER_AREA)
        img += rng.normal(0, noise, img.shape).astype(np.float32)
        return np.clip(img, 0, 255).astype(np.uint8)


def film(lens: Lens, n: int, seed: int = 0, partial: float = 0.25,
         board: tuple[tuple[int, int], float, float, str] = ((7, 5), 40.0, 30.0, "DICT_5X5_100")) -> list[np.ndarray]:
    """`n` frames of the board in varied poses over the whole image; about `partial` of them with
    the board partly outside the frame."""
    rng = np.random.default_rng(seed)
    f = BoardFilm(lens, *board)
    frames = []
    for k in range(n):
        out = rng.random() < partial
        margin = -0.05 if out else 0.22
        cx = lens.width * rng.uniform(margin, 1 - margin)
        cy = lens.height * rng.uniform(margin, 1 - margin)
        dist = rng.uniform(380, 650)
        tilt = (rng.uniform(-0.75, 0.75), rng.uniform(-0.75, 0.75))
        R, t = f.pose((cx, cy), dist, tilt, rng.uniform(-0.6, 0.6) + (math.pi / 2 if k % 5 == 0 else 0.0))
        frames.append(f.render(R, t, rng))
    return frames
