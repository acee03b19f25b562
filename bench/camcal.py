"""Camera intrinsics from footage of a ChArUco board: views found, chosen, calibrated to convergence.

The source is a video file, a device index, a URL or a folder of images. Every frame examined is
searched for the board's ChArUco corners (partial views count: each corner carries its id). Views
with enough corners are binned by where the board is in the image, how large and how tilted it
looks, and the sharpest view of each bin is kept, so that a long take of the same pose does not
outweigh the corners of the image. The calibration is then run to convergence: OpenCV's
Levenberg-Marquardt stops early when distortion is strong and it starts from none, so it is
restarted from its own result until the RMS no longer falls. Views whose reprojection error is
far above the others' (a misdetection, a blurred frame) are dropped and the calibration rerun.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from bench.errors import CliError
from bench.printables import BoardSpec

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
MIN_CORNERS = 8  # per view
MIN_VIEWS = 8
MIN_COVERAGE = 0.5  # of the GRID cells holding a corner of some chosen view
GRID = (8, 6)
MAX_VIEWS = 60
MAX_EXAMINED = 600  # frames of a video examined (spread evenly over it)
LIVE_FRAMES = 900  # frames read from a live camera or stream (30 s at 30 fps)


@dataclass
class View:
    frame: int
    obj: np.ndarray  # (n, 3) board points, mm
    img: np.ndarray  # (n, 2) pixels
    ids: np.ndarray
    sharpness: float


def _frames(source: str, max_frames: int | None) -> tuple[list[tuple[int, np.ndarray]], str]:
    """(frame index, grey image) pairs to examine, and what the source was."""
    p = Path(source)
    if p.is_dir():
        files = sorted(f for f in p.iterdir() if f.suffix.lower() in IMAGE_SUFFIXES)
        if not files:
            raise CliError(f"{source}: no images ({', '.join(IMAGE_SUFFIXES)}) in this folder")
        out = []
        for k, f in enumerate(files):
            img = cv2.imread(str(f), cv2.IMREAD_GRAYSCALE)
            if img is None:
                raise CliError(f"{f}: not an image OpenCV can read")
            out.append((k, img))
        return out, "folder"
    from bench.capture import CaptureError, open_source

    is_file = p.is_file()
    if not is_file and not source.isdigit() and "://" not in source:
        raise CliError(f"{source}: no such file, folder, device index or URL")
    try:
        cam = open_source(source)
    except CaptureError as exc:
        raise CliError(str(exc)) from None
    frames: list[tuple[int, np.ndarray]] = []
    try:
        if is_file:
            total = int(cv2.VideoCapture(source).get(cv2.CAP_PROP_FRAME_COUNT)) or 0
            step = max(1, math.ceil(total / MAX_EXAMINED)) if total > 0 else 1
        else:
            step = 1
        limit = max_frames or (10**9 if is_file else LIVE_FRAMES)
        bar = None
        if not is_file:  # a live camera: the user is moving the board and wants to see it go
            from bench.progress import Bar

            print(f"camera {source}: reading {limit} frames; move the board through the whole picture",
                  file=sys.stderr)
            bar = Bar("calibration footage")
        k = 0
        while k < limit:
            if bar is not None and k % 15 == 0:
                bar(k, limit)
            fr = cam.read()
            if fr is None:
                break
            if k % step == 0:
                data = fr.data
                img = (cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE) if isinstance(data, bytes)
                       else cv2.cvtColor(data, cv2.COLOR_BGR2GRAY))
                if img is not None:
                    frames.append((k, img))
            k += 1
    finally:
        cam.close()
    if not frames:
        raise CliError(f"{source}: no frames could be read")
    return frames, "video" if is_file else "camera"


def find_views(frames: list[tuple[int, np.ndarray]], spec: BoardSpec) -> tuple[list[View], tuple[int, int]]:
    """Every frame's board corners (views with at least MIN_CORNERS), and the image size."""
    board = spec.board()
    params = cv2.aruco.CharucoParameters()
    params.minMarkers = 1  # a corner between one seen marker and the board's edge still counts
    det = cv2.aruco.CharucoDetector(board, params)
    views = []
    size = (frames[0][1].shape[1], frames[0][1].shape[0])
    for k, img in frames:
        if (img.shape[1], img.shape[0]) != size:
            raise CliError(f"frame {k}: {img.shape[1]}x{img.shape[0]} px, the first was {size[0]}x{size[1]}")
        cc, ci, _, _ = det.detectBoard(img)
        if ci is None or len(ci) < MIN_CORNERS:
            continue
        obj, pts = board.matchImagePoints(cc, ci)  # type: ignore[call-overload]
        pts = pts.reshape(-1, 2)
        x0, y0 = np.floor(pts.min(axis=0)).astype(int)
        x1, y1 = np.ceil(pts.max(axis=0)).astype(int)
        roi = img[max(y0, 0):max(y1, y0 + 1), max(x0, 0):max(x1, x0 + 1)]
        sharp = float(cv2.Laplacian(roi, cv2.CV_64F).var()) if roi.size > 16 else 0.0
        views.append(View(k, obj.reshape(-1, 3).astype(np.float32), pts.astype(np.float32), ci.ravel(), sharp))
    return views, size


def _bin(v: View, size: tuple[int, int]) -> tuple[int, ...]:
    """Where the board is (a 4x3 grid), how big it looks (3 steps) and how it is foreshortened
    (the homography's perspective terms, 3 steps each way)."""
    w, h = size
    c = v.img.mean(axis=0)
    span = float(np.ptp(v.img, axis=0).max()) / max(w, h)
    H, _ = cv2.findHomography(v.obj[:, :2], v.img)
    if H is None:
        return (-1,)
    persp = H[2, :2] * max(float(np.ptp(v.obj[:, 0])), 1.0)  # perspective across the seen part of the board
    q = [int(np.clip(np.round(p / 0.15), -1, 1)) for p in persp]
    return (int(c[0] * 4 // w), int(c[1] * 3 // h), min(int(span * 3), 2), *q)


def choose_views(views: list[View], size: tuple[int, int], max_views: int = MAX_VIEWS) -> list[View]:
    """The sharpest view of each bin, then more of the sharpest in turn up to `max_views`."""
    bins: dict[tuple[int, ...], list[View]] = {}
    for v in views:
        bins.setdefault(_bin(v, size), []).append(v)
    ranked = [sorted(b, key=lambda v: -v.sharpness) for b in bins.values()]
    chosen: list[View] = []
    depth = 0
    while len(chosen) < max_views and any(len(b) > depth for b in ranked):
        for b in ranked:
            if len(b) > depth and len(chosen) < max_views:
                chosen.append(b[depth])
        depth += 1
    return chosen


def coverage(views: list[View], size: tuple[int, int]) -> float:
    """The fraction of the image's GRID cells that hold a corner of some view."""
    w, h = size
    cells = set()
    for v in views:
        for x, y in v.img:
            cells.add((min(int(x * GRID[0] / w), GRID[0] - 1), min(int(y * GRID[1] / h), GRID[1] - 1)))
    return len(cells) / (GRID[0] * GRID[1])


def _calibrate(views: list[View], size: tuple[int, int]) -> tuple[float, np.ndarray, np.ndarray, list[float], int]:
    """calibrateCamera restarted from its own result until the RMS stops falling: RMS, K, dist,
    per-view RMS and the number of passes."""
    obj = [v.obj for v in views]
    img = [v.img for v in views]
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-12)
    rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(obj, img, size, None, None, criteria=crit)
    passes = 1
    for _ in range(30):
        rms2, K2, dist2, rv2, tv2 = cv2.calibrateCamera(obj, img, size, K, dist, flags=cv2.CALIB_USE_INTRINSIC_GUESS,
                                                       criteria=crit)
        passes += 1
        done = rms - rms2 < 1e-6 * max(rms, 1e-9)
        if rms2 <= rms:
            rms, K, dist, rvecs, tvecs = rms2, K2, dist2, rv2, tv2
        if done:
            break
    per = []
    for v, r, t in zip(views, rvecs, tvecs):
        px, _ = cv2.projectPoints(v.obj, r, t, K, dist)
        per.append(float(np.sqrt(np.mean(np.sum((px.reshape(-1, 2) - v.img) ** 2, axis=1)))))
    return float(rms), K, dist.ravel(), per, passes


def calibrate_views(views: list[View], size: tuple[int, int], source: str) -> dict[str, Any]:
    """Calibrate from chosen views with outlier rejection; refuses too few views or coverage."""
    cov = coverage(views, size)
    if len(views) < MIN_VIEWS:
        raise CliError(f"{source}: {len(views)} usable views of the board (needs {MIN_VIEWS} with "
                       f"{MIN_CORNERS}+ corners each): film the board whole and closer, from more positions")
    if cov < MIN_COVERAGE:
        raise CliError(f"{source}: the board's corners covered {cov:.0%} of the image (needs {MIN_COVERAGE:.0%}): "
                       f"move the board through the corners and edges of the picture")
    dropped = 0
    while True:
        rms, K, dist, per, passes = _calibrate(views, size)
        med = float(np.median(per))
        bad = [k for k, e in enumerate(per) if e > max(3.0 * med, 1.0)]
        if not bad or len(views) - len(bad) < MIN_VIEWS:
            break
        views = [v for k, v in enumerate(views) if k not in bad]
        dropped += len(bad)
    if not np.all(np.isfinite(K)) or not np.all(np.isfinite(dist)) or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise CliError(f"{source}: the calibration did not converge (K = {K.tolist()})")
    return {
        "K": [[float(v) for v in row] for row in K],
        "dist": [float(v) for v in dist[:5]] + [0.0] * max(0, 5 - len(dist)),
        "rms_px": float(rms),
        "image_size": [int(size[0]), int(size[1])],
        "coverage": round(cov, 4),
        "views": len(views),
        "views_dropped": dropped,
        "passes": passes,
        "corners": int(sum(len(v.ids) for v in views)),
    }


def calibrate_source(source: str, spec: BoardSpec, max_frames: int | None = None) -> dict[str, Any]:
    """The `[camera]` figures from footage of the board `spec` describes."""
    spec.check()
    frames, _ = _frames(source, max_frames)
    views, size = find_views(frames, spec)
    if not views:
        raise CliError(f"{source}: the board ({spec.args()}) was not found in any of {len(frames)} frames: "
                       f"check the board's parameters and that it is in view")
    chosen = choose_views(views, size)
    result = calibrate_views(chosen, size, source)
    result["frames_examined"] = len(frames)
    result["frames_with_board"] = len(views)
    return result


def camera_toml(cam: dict[str, Any]) -> str:
    """The `[camera]` table as lab.toml writes it (K, dist, rms_px, image_size, coverage, views)."""

    def num(v: float) -> str:
        return repr(float(v))

    return "\n".join([
        "[camera]",
        "K = [" + ", ".join("[" + ", ".join(num(v) for v in r) + "]" for r in cam["K"]) + "]",
        "dist = [" + ", ".join(num(v) for v in cam["dist"]) + "]  # k1 k2 p1 p2 k3",
        f"rms_px = {cam['rms_px']:.4f}",
        f"image_size = [{cam['image_size'][0]}, {cam['image_size'][1]}]",
        f"coverage = {cam['coverage']:.4f}",
        f"views = {cam['views']}",
    ]) + "\n"
