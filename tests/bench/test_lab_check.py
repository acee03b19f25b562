"""`gapbench lab check` on the twin's live camera.

Truth: the twin's world is built as its lab file says (the marker layout, the camera that looks
at it), so the check must pass on that file; a lab file changed in one known way (one floor
marker placed 25 cm from where it really is, a robot whose marker is not in the arena, a
calibration made at another image size) must fail or warn on exactly that check.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from bench.twin.client import TwinProcess


@pytest.fixture(scope="module")
def twin(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    lab = tmp_path_factory.mktemp("labcheck") / "lab.toml"
    with TwinProcess(reality="thesis-like", robots={"pred": None, "prey": None}, lab_out=lab) as tw:
        yield tw


def check(twin: TwinProcess, lab: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "bench.cli", "lab", "check", "--camera", twin.camera, "--lab",
                           str(lab), "--seconds", "3", *extra], capture_output=True, text=True, timeout=120)


def status(out: str, name: str) -> str:
    m = re.search(rf"^(pass|warn|fail)\s+{re.escape(name)}:", out, re.M)
    assert m, out
    return m.group(1)


def test_the_twin_as_its_lab_file_says_is_ready(twin: TwinProcess, tmp_path: Path) -> None:
    """Every floor marker seen, the pose fits within a pixel, both robots seen, frame timing
    passes; one verdict line (the last), exit 0, and an HTML report with its picture."""
    r = check(twin, twin.lab, "--report", str(tmp_path / "rep"))
    assert r.returncode == 0, r.stdout + r.stderr
    for name in ("floor markers", "marker layout", "camera pose", "robot pred", "robot prey", "frame timing",
                 "latency"):
        assert status(r.stdout, name) == "pass", (name, r.stdout)
    assert r.stdout.strip().splitlines()[-1].startswith("READY")
    page = (tmp_path / "rep" / "report.html").read_text()
    assert "Lab check" in page and "coverage.jpg" in page
    assert (tmp_path / "rep" / "coverage.jpg").stat().st_size > 10_000


def test_a_misplaced_marker_and_a_wrong_image_size_fail(twin: TwinProcess, tmp_path: Path) -> None:
    """Floor marker 1 written 25 cm off, marker 2 written smaller than it is printed, and a
    calibration image size the camera does not give: the layout check names exactly those two
    markers (with the true offset and size), intrinsics fail, NOT READY, exit 1."""
    text = twin.lab.read_text()
    lab = tmp_path / "lab.toml"
    m = re.search(r"\{ id = 1, center_cm = \[([-\d.]+), ([-\d.]+)\]", text)
    assert m
    moved = text.replace(m.group(0), f"{{ id = 1, center_cm = [{float(m.group(1)) + 25.0}, {m.group(2)}]")
    m2 = re.search(r"(\{ id = 2, center_cm = \[[-\d.]+, [-\d.]+\], size_cm = )([-\d.]+)", moved)
    assert m2
    true_size = float(m2.group(2))
    moved = moved.replace(m2.group(0), m2.group(1) + str(true_size * 0.8))  # the file says 80 % of the print
    moved = moved.replace("[camera]\n", "[camera]\nimage_size = [640, 480]\nrms_px = 0.2\n", 1)
    lab.write_text(moved)
    r = check(twin, lab)
    assert r.returncode == 1
    assert status(r.stdout, "camera pose") in ("fail", "warn")
    assert status(r.stdout, "marker layout") == "fail"
    layout = next(ln for ln in r.stdout.splitlines() if "marker layout" in ln)
    assert "id 1 is at" in layout and layout.count(" is at ") == 1, layout  # the moved one, and only it
    assert re.search(r"2[3-7]\.\d cm off", layout), layout
    size = re.search(r"id 2 measures ([\d.]+) cm", layout)
    assert size and abs(float(size.group(1)) - true_size) < 0.05 * true_size, layout
    assert layout.count(" measures ") == 1, layout
    assert status(r.stdout, "intrinsics") == "fail" and "640x480" in r.stdout
    assert r.stdout.strip().splitlines()[-1].startswith("NOT READY")


def test_a_robot_out_of_view_warns_and_bad_arguments_are_one_line(twin: TwinProcess, tmp_path: Path) -> None:
    text = twin.lab.read_text() + "\n[robots.ghost]\nmarker_id = 33\nmarker_size_cm = 10\n"
    lab = tmp_path / "lab.toml"
    lab.write_text(text)
    r = check(twin, lab)
    assert status(r.stdout, "robot ghost") == "warn" and "not in view" in r.stdout
    r = check(twin, lab, "--arena", "wide")
    assert r.returncode != 0 and len(r.stderr.strip().splitlines()) == 1 and "--arena" in r.stderr
    r = check(twin, tmp_path / "missing.toml")
    assert r.returncode != 0 and len(r.stderr.strip().splitlines()) == 1 and "missing.toml" in r.stderr


def test_on_the_lens_camera_the_pose_and_coverage_match_the_lens(tmp_path: Path) -> None:
    """The twin's lens camera (bench/twin/lens.py: its own ray casting through the distorting
    lens, sharing no rendering code with the pose fit): the camera height the check reports is
    the lens's own (LensSpec.height_cm) within 2 %, and the floor coverage it reports is the
    fraction of a 5 cm arena grid that the lens's true pose and intrinsics put inside the image,
    within 1 point. Truth: the LensSpec the twin renders with."""
    import cv2
    import numpy as np

    from bench.twin.lens import LensCamera, LensSpec

    lab = tmp_path / "lab.toml"
    with TwinProcess(reality="thesis-like", robots={"pred": None}, lab_out=lab,
                     extra_args=("--camera-model", "lens")) as tw:
        r = check(tw, lab)
    spec = LensSpec()
    m = re.search(r"camera (\d+) cm above the floor", r.stdout)
    assert m, r.stdout
    assert abs(float(m.group(1)) - spec.height_cm) <= 0.02 * spec.height_cm
    cover = re.search(r"([\d.]+)% of the 325 x 280 cm arena in view on the floor", r.stdout)
    assert cover, r.stdout
    lens = LensCamera(spec, (325.0, 280.0), (), {}, "DICT_4X4_50")
    X, Y = np.meshgrid(np.arange(0, 325.1, 5.0), np.arange(0, 280.1, 5.0))
    pts = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], axis=1)
    px, _ = cv2.projectPoints(pts, cv2.Rodrigues(lens.R)[0], -lens.R @ lens.C, spec.K, np.array(spec.dist))
    px = px.reshape(-1, 2)
    edge = 8
    inside = ((px[:, 0] >= edge) & (px[:, 0] <= spec.width - edge) & (px[:, 1] >= edge)
              & (px[:, 1] <= spec.height - edge)).mean()
    assert abs(float(cover.group(1)) - 100 * inside) <= 1.0, (cover.group(1), inside)
