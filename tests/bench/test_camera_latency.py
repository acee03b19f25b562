"""`gapbench camera latency` against the twin, whose camera latency is known.

Truth: the twin's camera stamps every part of its stream with the world time the frame shows
(`X-Exposure`, host monotonic); the grab time minus that stamp is the true world-to-grab latency,
measured without the light. The twin's set-up gives the same figure from its parts (pipeline
latency, a hidden latency the lab file does not know of, half the lens camera's exposure) up to
the stream's transport time. The light method shares none of this: it sees only the lamp in the
pictures and the board's reports of when it switched.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bench.latency import estimate
from bench.twin.client import TwinProcess

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib  # type: ignore[no-redef]

REALITIES = Path(__file__).resolve().parents[2] / "bench" / "realities"


def test_estimate_on_known_frames() -> None:
    """Analytic: frames every 40 ms (a 25 fps camera, the phase quantised by the 10 ms ticks),
    a true latency of 137 ms; the estimate is within 3 ms, the spread is near zero."""
    rng = np.random.default_rng(4)
    period, true = 0.040, 0.137
    frame_t = np.arange(0, 30, period) + 0.0123
    changes = np.cumsum(rng.choice([0.13, 0.17, 0.23, 0.29, 0.31], 80)) + 0.3
    on = np.arange(80) % 2 == 0
    shown = frame_t - true
    idx = np.searchsorted(changes, shown, side="right") - 1
    lit = np.where(idx >= 0, on[np.clip(idx, 0, None)], False)
    res = estimate(frame_t, lit, changes, on)
    assert abs(res["latency_s"] - true) < 0.003
    assert res["latency_sd_s"] < 0.005
    assert res["ci95_s"][0] - 0.003 <= true <= res["ci95_s"][1] + 0.003


@pytest.mark.parametrize("model", ["synth", "lens"])
def test_latency_of_the_twin_camera_within_10_ms(tmp_path: Path, model: str) -> None:
    """Both twin cameras, a pipeline latency of 90 ms and 40 ms more the lab file does not know
    of: the measured latency is within 10 ms of the truth, or within twice the spread the command
    reports where that is wider (a host with no idle core delays the lamp's frames unevenly), and
    the truth is inside the command's interval (5 ms either side); the lab file is updated in place."""
    doc = json.loads((REALITIES / "thesis-like.json").read_text())
    doc["unmodelled"]["camera_latency_s"] = 0.04
    reality = tmp_path / "reality.json"
    reality.write_text(json.dumps(doc))
    lab = tmp_path / "lab.toml"
    with TwinProcess(reality=str(reality), robots={"pred": None, "prey": None}, lab_out=lab,
                     extra_args=("--camera-latency", "0.09", "--camera-model", model)) as twin:
        out = tmp_path / "latency.json"
        r = subprocess.run([sys.executable, "-m", "bench.cli", "camera", "latency", "--camera", twin.camera,
                            "--lab", str(lab), "--port", twin.ports["pred"], "--seconds", "12", "--json", str(out),
                            "--quiet"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    res = json.loads(out.read_text())
    stamped = res["camera_stamped_latency_s"]
    parts = 0.09 + 0.04 + (0.006 if model == "lens" else 0.0)  # the lens camera shows mid-exposure (12 ms)
    assert parts <= stamped < parts + 0.02  # what the twin's stamps say agrees with how it is built
    assert abs(res["latency_s"] - stamped) <= max(0.010, 2 * res["latency_sd_s"]), res
    assert res["ci95_s"][0] - 0.005 <= stamped <= res["ci95_s"][1] + 0.005, res
    assert res["changes"] >= 20
    cam = tomllib.loads(lab.read_text())["camera"]
    assert cam["latency_s"] == pytest.approx(res["latency_s"], abs=1e-5)
    assert cam["latency_sd_s"] == pytest.approx(res["latency_sd_s"], abs=1e-5)


def test_no_lamp_in_view_is_a_one_line_error(tmp_path: Path) -> None:
    """A camera that never shows the lamp (a video file of a still scene): one line, non-zero,
    and the lab file untouched."""
    import cv2

    video = tmp_path / "still.avi"
    wr = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 30, (320, 240))
    for _ in range(120):
        wr.write(np.full((240, 320, 3), 120, np.uint8))
    wr.release()
    lab = tmp_path / "lab.toml"
    with TwinProcess(reality="thesis-like", robots={"pred": None}, lab_out=lab) as twin:
        before = lab.read_text()
        r = subprocess.run([sys.executable, "-m", "bench.cli", "camera", "latency", "--camera", str(video),
                            "--lab", str(lab), "--port", twin.ports["pred"], "--seconds", "3"],
                           capture_output=True, text=True, timeout=120)
    assert r.returncode != 0
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "no blinking light" in r.stderr or "too few frames" in r.stderr
    assert lab.read_text() == before
