"""A trial on a busy host records truthfully (the short version of benchmarks/trial_load.py).

Truth: the twin's own record of each frame's publish time and counter (MJPEG part headers, kept
in frames_source.csv) and each board's clock origin (`/state`), compared by
bench.twin.truth; two CPU-bound processes load both cores for the whole trial. The bounds are
looser than the benchmark's goals (a shared CI machine), but far inside what a recorder that
decodes and re-encodes every frame in its grab loop achieved under the same load (12 fps of 30,
frames 0.46 s late).
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

from bench.twin.client import TwinProcess
from bench.twin.truth import recording_truth
from tests.conftest import gapbench_cmd
from tests.load import busy_cores


def test_a_trial_with_both_cores_busy_keeps_its_frames_and_its_clock(tmp_path: Path) -> None:
    rec = tmp_path / "rec"
    with busy_cores(2, seconds=120), TwinProcess(
        reality="thesis-like", robots={"pred": None, "prey": None}, lab_out=tmp_path / "lab.toml"
    ) as twin:
        r = subprocess.run(
            gapbench_cmd() + ["trial", "--robot", f"pred={twin.ports['pred']}", "--robot", f"prey={twin.ports['prey']}",
                              "--camera", twin.camera, "--lab", str(twin.lab), "--script", "motor-steps",
                              "--duration", "10", "--out", str(rec), "--quiet"],
            capture_output=True, text=True, timeout=120,
        )
        board_t0 = twin.state()["board_t0"]
    assert r.returncode == 0, r.stderr
    meta = json.loads((rec / "recording.json").read_text())
    timing = meta["trial"]["timing"]
    assert meta["camera"]["latency_s"] == 0.07 and meta["camera"]["video"] == "video.mjpeg"
    assert meta["camera"]["source_stamps"] == "frames_source.csv"
    assert timing["camera"]["dropped"] == 0 and timing["camera"]["grabbed"] == timing["camera"]["written"]
    assert set(timing["clocks"]) == {"pred", "prey"} and all(c["pings"] >= 30 for c in timing["clocks"].values())
    truth = recording_truth(rec, board_t0)
    assert truth["frames_served"] >= 250
    assert truth["recorded_fraction"] >= 0.9, truth
    assert truth["grab_minus_publish_s"]["p95"] < 0.04, truth
    for name in ("pred", "prey"):
        tel = truth["telemetry"][name]
        assert tel["lines"] >= 150
        assert tel["placed_error_s"]["p95"] < 0.005, truth  # by board clock: within 5 ms whatever the load
