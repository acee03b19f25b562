"""Lab setup: the printed board and markers, and camera calibration from footage.

Truth: the PDFs are rasterised by PDFium (pypdfium2, an independent PDF renderer) at 300 dpi and
measured and decoded with OpenCV's ArUco detector; the calibration footage is rendered by
`tests/bench/board_video.py` (its own lens inversion and OpenCV's reference picture of the board)
with known intrinsics, so fx, fy, cx, cy and k1 are known exactly.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.bench.board_video import Lens, film

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)

pdfium = pytest.importorskip("pypdfium2", reason="pypdfium2 (a dev dependency) rasterises the PDFs")

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib  # type: ignore[no-redef]

DPI = 300
PX_PER_MM = DPI / 25.4
BOARD_ARGS = ["--squares", "7x5", "--square-mm", "40", "--marker-mm", "30", "--dictionary", "DICT_5X5_100"]

LAB = """# a lab file with comments that must survive
[camera]
K = [[700.0, 0.0, 639.5],
     [0.0, 700.0, 359.5],
     [0.0, 0.0, 1.0]]
dist = [0, 0, 0, 0, 0]
latency_s = 0.07  # measured last week
fps = 30

[markers]
dictionary = "DICT_4X4_50"
arena = [
  { id = 0, center_cm = [10, 10], size_cm = 12, yaw_deg = 90 },
  { id = 1, center_cm = [140, 10], size_cm = 12, yaw_deg = 90 },
  { id = 2, center_cm = [140, 110], size_cm = 12, yaw_deg = 180 },
  { id = 3, center_cm = [10, 110], size_cm = 12, yaw_deg = 0 },
]

[robots.pred]
marker_id = 10
marker_size_cm = 10

[robots.prey]
marker_id = 11
marker_size_cm = 30
"""


def gapbench(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "bench.cli", *args], capture_output=True, text=True, cwd=cwd,
                          timeout=600)


def raster(pdf: Path) -> list[np.ndarray]:
    doc = pdfium.PdfDocument(str(pdf))
    return [np.array(doc[i].render(scale=DPI / 72, grayscale=True).to_pil()) for i in range(len(doc))]


def page_text(pdf: Path) -> list[str]:
    doc = pdfium.PdfDocument(str(pdf))
    return [doc[i].get_textpage().get_text_range() for i in range(len(doc))]


def detect(img: np.ndarray, dictionary: str) -> dict[int, np.ndarray]:
    d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary))
    corners, ids, _ = cv2.aruco.ArucoDetector(d).detectMarkers(img)
    return {} if ids is None else {int(i): c.reshape(4, 2) for i, c in zip(ids.ravel(), corners)}


def side_mm(c: np.ndarray) -> float:
    return float(np.mean([np.linalg.norm(c[k] - c[(k + 1) % 4]) for k in range(4)])) / PX_PER_MM


def test_board_pdf_is_true_scale_and_decodes(tmp_path: Path) -> None:
    """The board printed at 300 dpi: every marker the 7x5 board holds is found, each 30 mm within
    1 %, and the ChArUco corners lie 40 mm apart within 1 %; the parameters are selectable text."""
    out = tmp_path / "board.pdf"
    r = gapbench("camera", "board", "--out", str(out), *BOARD_ARGS)
    assert r.returncode == 0, r.stderr
    (img,) = raster(out)
    d = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_5X5_100)
    board = cv2.aruco.CharucoBoard((7, 5), 40.0, 30.0, d)
    found = detect(img, "DICT_5X5_100")
    assert sorted(found) == sorted(int(i) for i in board.getIds().ravel())
    for c in found.values():
        assert side_mm(c) == pytest.approx(30.0, rel=0.01)
    cc, ci, _, _ = cv2.aruco.CharucoDetector(board).detectBoard(img)
    assert ci is not None and len(ci) == 24
    obj = board.getChessboardCorners()[ci.ravel()][:, :2]
    A = np.c_[obj, np.ones(len(obj))]
    sol = np.linalg.lstsq(A, cc.reshape(-1, 2), rcond=None)[0]
    scale = np.abs(np.diag(sol[:2])) / PX_PER_MM  # printed mm per board mm, each axis
    assert scale == pytest.approx([1.0, 1.0], rel=0.01)
    text = page_text(out)[0]
    assert "7x5" in text and "40 mm" in text and "DICT_5X5_100" in text


def test_markers_pdf_prints_every_marker_true_size(tmp_path: Path) -> None:
    """Every floor and robot marker of the lab file decodes to its id at its size within 1 %, with
    its id as selectable text; the 30 cm robot marker does not fit an A4 sheet and is split into
    tiles which, put edge to edge, give back the whole marker; the last page is the layout."""
    lab = tmp_path / "lab.toml"
    lab.write_text(LAB)
    out = tmp_path / "markers.pdf"
    r = gapbench("markers", "--lab", str(lab), "--out", str(out), "--paper", "a4")
    assert r.returncode == 0, r.stderr
    pages = raster(out)
    texts = page_text(out)
    assert "Arena layout" in texts[-1]
    sizes = {0: 120.0, 1: 120.0, 2: 120.0, 3: 120.0, 10: 100.0}
    seen: dict[int, float] = {}
    tiles = []
    for img, text in zip(pages[:-1], texts[:-1]):
        if "tile row" in text:
            tiles.append((img, text))
            continue
        for i, c in detect(img, "DICT_4X4_50").items():
            seen[i] = side_mm(c)
            assert f"id {i}" in text
    assert sorted(seen) == sorted(sizes)
    for i, s in seen.items():
        assert s == pytest.approx(sizes[i], rel=0.01), i
    # the tiles: the printable area of each sheet (see bench.printables), pasted edge to edge
    from bench.printables import MARGIN_MM

    h, w = pages[0].shape
    top, bottom = MARGIN_MM + 8, 297.0 - MARGIN_MM - 16
    x0, x1 = round(MARGIN_MM * PX_PER_MM), round((210.0 - MARGIN_MM) * PX_PER_MM)
    y0, y1 = round(top * PX_PER_MM), round(bottom * PX_PER_MM)
    grid = {}
    for img, text in tiles:
        words = text.split("tile row ")[1].split()
        grid[(int(words[0]), int(words[2]))] = img[y0:y1, x0:x1]
    assert len(grid) >= 2
    rows = max(k[0] for k in grid)
    cols = max(k[1] for k in grid)
    whole = np.vstack([np.hstack([grid[(r, c)] for c in range(1, cols + 1)]) for r in range(1, rows + 1)])
    found = detect(whole, "DICT_4X4_50")
    assert list(found) == [11]
    assert side_mm(found[11]) == pytest.approx(300.0, rel=0.01)


@pytest.fixture(scope="module")
def footage(tmp_path_factory: pytest.TempPathFactory) -> tuple[Lens, Path, Path]:
    """40 frames of the board through a lens with k1 = -0.35, as an MJPG video and as PNGs."""
    lens = Lens()
    frames = film(lens, 40, seed=3)
    d = tmp_path_factory.mktemp("footage")
    video = d / "board.avi"
    wr = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 15, (lens.width, lens.height), False)
    for f in frames:
        wr.write(f)
    wr.release()
    folder = d / "images"
    folder.mkdir()
    for k, f in enumerate(frames):
        cv2.imwrite(str(folder / f"view{k:03d}.png"), f)
    return lens, video, folder


def test_calibrate_recovers_known_intrinsics(footage: tuple[Lens, Path, Path], tmp_path: Path) -> None:
    """From the video: fx, fy, cx, cy within 1 %, k1 within 0.02, rms <= 1 px, dist of 5 numbers."""
    lens, video, _ = footage
    out = tmp_path / "CAMERA.toml"
    r = gapbench("camera", "calibrate", str(video), *BOARD_ARGS, "--out", str(out))
    assert r.returncode == 0, r.stderr
    cam = tomllib.loads(out.read_text())["camera"]
    K = cam["K"]
    assert K[0][0] == pytest.approx(lens.fx, rel=0.01)
    assert K[1][1] == pytest.approx(lens.fy, rel=0.01)
    assert K[0][2] == pytest.approx(lens.cx, rel=0.01)
    assert K[1][2] == pytest.approx(lens.cy, rel=0.01)
    assert len(cam["dist"]) == 5
    assert abs(cam["dist"][0] - lens.dist[0]) <= 0.02
    assert cam["rms_px"] <= 1.0
    assert cam["image_size"] == [lens.width, lens.height]
    assert cam["coverage"] >= 0.5


def test_the_calibration_is_a_fixed_point_of_opencvs_optimiser(footage: tuple[Lens, Path, Path]) -> None:
    """Converged, not stopped short: one more calibrateCamera pass started from the result
    lowers the RMS by less than one part in 10^5. Truth: OpenCV's own optimiser."""
    from bench.camcal import _calibrate, choose_views, find_views
    from bench.printables import BoardSpec

    _, _, folder = footage
    frames = [(k, cv2.imread(str(f), cv2.IMREAD_GRAYSCALE)) for k, f in enumerate(sorted(folder.iterdir()))]
    spec = BoardSpec(squares=(7, 5), square_mm=40.0, marker_mm=30.0, dictionary="DICT_5X5_100")
    views, size = find_views(frames, spec)
    chosen = choose_views(views, size)
    rms, K, dist, _, _ = _calibrate(chosen, size)
    again = cv2.calibrateCamera([v.obj for v in chosen], [v.img for v in chosen], size, K.copy(), dist.copy(),
                                flags=cv2.CALIB_USE_INTRINSIC_GUESS)[0]
    assert again >= rms * (1 - 1e-5)


def test_calibrate_updates_lab_file_in_place(footage: tuple[Lens, Path, Path], tmp_path: Path) -> None:
    """From a folder of images into an existing lab file: the [camera] K and dist are replaced,
    everything else (latency, fps, comments, the other tables) is kept as it was."""
    lens, _, folder = footage
    lab = tmp_path / "lab.toml"
    lab.write_text(LAB)
    before = tomllib.loads(LAB)
    r = gapbench("camera", "calibrate", str(folder), *BOARD_ARGS, "--lab", str(lab))
    assert r.returncode == 0, r.stderr
    text = lab.read_text()
    after = tomllib.loads(text)
    assert "# a lab file with comments that must survive" in text and "# measured last week" in text
    assert after["camera"]["latency_s"] == 0.07 and after["camera"]["fps"] == 30
    assert after["markers"] == before["markers"] and after["robots"] == before["robots"]
    assert after["camera"]["K"][0][0] == pytest.approx(lens.fx, rel=0.01)
    from bench.lab import read_lab

    assert read_lab(lab).K[0][0] == pytest.approx(lens.fx, rel=0.01)


def test_calibrate_refuses_thin_footage(footage: tuple[Lens, Path, Path], tmp_path: Path) -> None:
    """Too few usable views, and footage that never leaves the image's middle: one line each,
    non-zero, saying what is missing, and no --out file."""
    lens, _, folder = footage
    few = tmp_path / "few"
    few.mkdir()
    for f in sorted(folder.iterdir())[:3]:
        (few / f.name).write_bytes(f.read_bytes())
    out = tmp_path / "CAMERA.toml"
    r = gapbench("camera", "calibrate", str(few), *BOARD_ARGS, "--out", str(out))
    assert r.returncode != 0 and not out.exists()
    assert len(r.stderr.strip().splitlines()) == 1 and "usable views" in r.stderr
    # the board small and always in the middle: many views, little coverage
    from tests.bench.board_video import BoardFilm

    bf = BoardFilm(lens, (7, 5), 40.0, 30.0, "DICT_5X5_100")
    rng = np.random.default_rng(0)
    mid = tmp_path / "middle"
    mid.mkdir()
    for k in range(10):
        R, t = bf.pose((640 + 20 * math.cos(k), 360 + 20 * math.sin(k)), 900, (0.3 * math.sin(k), 0.3 * math.cos(k)),
                       0.1 * k)
        cv2.imwrite(str(mid / f"{k}.png"), bf.render(R, t, rng))
    r = gapbench("camera", "calibrate", str(mid), *BOARD_ARGS, "--out", str(out))
    assert r.returncode != 0 and not out.exists()
    assert len(r.stderr.strip().splitlines()) == 1 and "covered" in r.stderr
    r = gapbench("camera", "calibrate", str(folder), *BOARD_ARGS[:6], "--dictionary", "DICT_9X9", "--out", str(out))
    assert r.returncode != 0 and "--dictionary" in r.stderr and not out.exists()


def test_set_camera_keys_replaces_only_its_keys() -> None:
    """A multi-line K replaced, an unknown key and comments kept, the next table untouched, and a
    file without [camera] given one; truth: tomllib's reading of the result."""
    from bench.lab import set_camera_keys

    text = ("# top\n[camera]\nK = [\n  [1, 0, 2],\n  [0, 1, 3],\n  [0, 0, 1],\n]  # old\nmine = 'x [y]'\n"
            "\n[markers]\nk = 1\n")
    out = tomllib.loads(set_camera_keys(text, {"K": "[[5, 0, 6], [0, 5, 7], [0, 0, 1]]", "rms_px": "0.2"}))
    assert out["camera"] == {"K": [[5, 0, 6], [0, 5, 7], [0, 0, 1]], "rms_px": 0.2, "mine": "x [y]"}
    assert out["markers"] == {"k": 1}
    bare = set_camera_keys("[markers]\nk = 1\n", {"latency_s": "0.08"})
    assert tomllib.loads(bare) == {"camera": {"latency_s": 0.08}, "markers": {"k": 1}}
