"""Timing in recordings: camera latency subtracted, board clocks used, poor timing refused.

Truth: synthetic recordings whose camera shows the world a known 0.1 s before each frame's
timestamp (calibration.synth's `latency_s`), so a reader that ignores the latency fits the
actuation latency 0.1 s too long, analytically; the gate figures are written by hand.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from bench.capture import CaptureStats
from calibration.calibrate import calibrate
from calibration.errors import PoorTimingError, RecordingError
from calibration.recording import read_recording
from calibration.synth import SynthCamera, protocol_scene, write_synthetic
from calibration.timing import check_timing, timing_problems, window_gaps
from tests.calibration.synthetic import truth
from tests.conftest import gapbench_cmd

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)

CAMERA_LATENCY_S = 0.1


@pytest.fixture(scope="module")
def late_camera(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One robot's motor-steps, filmed by a camera 0.1 s late (small frames: quick to track)."""
    root = tmp_path_factory.mktemp("late") / "rec"
    cam = SynthCamera(width=640, height=360, focal_px=350.0, latency_s=CAMERA_LATENCY_S)
    write_synthetic(protocol_scene(truth(), "motor-steps", robots=("pred",), seed=3, camera=cam), root)
    return root


def with_meta(src: Path, dst: Path, edit) -> Path:  # type: ignore[no-untyped-def]
    shutil.copytree(src, dst)
    meta = json.loads((dst / "recording.json").read_text())
    edit(meta)
    (dst / "recording.json").write_text(json.dumps(meta))
    return dst


def set_latency(meta: dict) -> None:  # type: ignore[type-arg]
    meta["camera"]["latency_s"] = CAMERA_LATENCY_S
    meta["camera"]["latency_sd_s"] = 0.004


def test_frame_times_are_shifted_back_by_the_camera_latency(late_camera: Path, tmp_path: Path) -> None:
    plain = read_recording(late_camera)
    shifted = read_recording(with_meta(late_camera, tmp_path / "r", set_latency))
    assert shifted.camera_latency_s == CAMERA_LATENCY_S and shifted.camera_latency_sd_s == 0.004
    np.testing.assert_allclose(plain.frame_t - shifted.frame_t, CAMERA_LATENCY_S, atol=1e-9)


def test_calibration_subtracts_the_camera_latency(late_camera: Path, tmp_path: Path) -> None:
    true_dead = truth().actuation_latency_s.estimate
    ignored = calibrate([str(late_camera)], allow_prior=True).envelope.actuation_latency_s.estimate
    shifted = with_meta(late_camera, tmp_path / "r", set_latency)
    used = calibrate([str(shifted)], allow_prior=True).envelope.actuation_latency_s.estimate
    assert abs(ignored - (true_dead + CAMERA_LATENCY_S)) < 0.02  # the camera's lateness taken for the robot's
    assert abs(used - true_dead) < 0.02


@pytest.mark.parametrize(
    ("value", "reason"), [(-0.01, "between 0 and 2"), (3.0, "between 0 and 2"), ("late", "finite number")]
)
def test_a_bad_camera_latency_names_the_field(late_camera: Path, tmp_path: Path, value, reason: str) -> None:  # type: ignore[no-untyped-def]
    def edit(m: dict) -> None:  # type: ignore[type-arg]
        m["camera"]["latency_s"] = value

    with pytest.raises(RecordingError, match=rf"camera.latency_s.*{reason}"):
        read_recording(with_meta(late_camera, tmp_path / "r", edit))


def test_the_trials_board_clock_places_telemetry(late_camera: Path, tmp_path: Path) -> None:
    """Without a clock the offset is the arrivals' lower envelope (late by the fastest line's
    transit); a recorded clock is used as it is."""
    plain = read_recording(late_camera)
    env = plain.board_clock("pred")
    assert env.method == "arrivals"

    def edit(m: dict) -> None:  # type: ignore[type-arg]
        m["trial"] = {"clocks": {"pred": {"offset_s": 1234.5, "drift_ppm": 0.0, "sd_s": 0.0005, "pings": 20}}}

    rec = read_recording(with_meta(late_camera, tmp_path / "r", edit))
    clock = rec.board_clock("pred")
    assert clock.method == "pings" and float(clock.to_host(1000.0)) == pytest.approx(1235.5)
    # synth's link delays every line by 2-25 ms: the envelope is late by at least the shortest delay
    assert env.offset_s - 1234.5 > 0.0015

    def bad(m: dict) -> None:  # type: ignore[type-arg]
        m["trial"] = {"clocks": {"nobody": {"offset_s": 1.0}}}

    with pytest.raises(RecordingError, match=r"trial.clocks.nobody"):
        read_recording(with_meta(late_camera, tmp_path / "b", bad))


GOOD = {
    "camera": {"nominal_fps": 30.0, "fps": 29.8, "grabbed": 1800, "written": 1800, "dropped": 0, "max_gap_s": 0.15,
               "intervals": 1799, "long_gaps": 3},
    "telemetry": {"pred": {"lines": 1200, "lost": 3, "loss": 0.0025}},
    "clocks": {"pred": {"sd_s": 0.0008, "pings": 140}},
}


def test_each_gate_names_its_figure() -> None:
    assert timing_problems(GOOD) == []
    cases = [
        (("camera", "fps"), 12.4, "camera fps 12.4 is below 90% of its nominal 30.0"),
        (("camera", "max_gap_s"), 0.62, "camera max frame gap 620 ms exceeds 6 frame periods (200 ms)"),
        (("camera", "long_gaps"), 30, "camera had 30 frame gaps over 3 frame periods in 1799 intervals"),
        (("camera", "dropped"), 200, "camera dropped 200 of 1800 grabbed frames"),
        (("telemetry", "pred"), {"lines": 1000, "lost": 100, "loss": 0.0909}, "robot pred: telemetry loss 9.1%"),
        (("clocks", "pred"), {"sd_s": 0.02, "pings": 3}, "robot pred: board clock uncertainty 20.0 ms"),
        (("clocks", "pred"), {"pings": 0}, "robot pred: no clock ping answered"),
    ]
    for (section, key), value, expected in cases:
        timing = json.loads(json.dumps(GOOD))
        timing[section][key] = value
        problems = timing_problems(timing)
        assert len(problems) == 1 and problems[0].startswith(expected), (key, problems)


def test_a_slow_camera_that_lost_nothing_passes_the_rate_gate() -> None:
    """A camera that served only 26 frames a second (a loaded renderer, a dim room's long
    exposures) but whose counter shows every one recorded: its frames keep their true times, so
    the rate alone is no reason to refuse; with frames missing it is."""
    slow = json.loads(json.dumps(GOOD))
    slow["camera"].update(fps=26.3, served=1578, missed=3)
    assert timing_problems(slow) == []
    slow["camera"]["missed"] = 200
    assert timing_problems(slow)[0].startswith("camera fps 26.3 is below 90%")


def test_poor_timing_is_refused_or_accepted_with_a_note() -> None:
    poor = json.loads(json.dumps(GOOD))
    poor["camera"]["fps"] = 12.4
    poor["camera"]["max_gap_s"] = 0.62
    meta = {"trial": {"timing": poor}}
    with pytest.raises(PoorTimingError, match=r"rec: field trial.timing: camera fps 12.4 .* \(and 1 more\)"):
        check_timing(meta, "rec", accept=False)
    notes = check_timing(meta, "rec", accept=True)
    assert len(notes) == 2 and all(n.startswith("rec: poor timing accepted: ") for n in notes)
    assert check_timing({}, "rec", accept=False) == []  # nothing recorded, nothing against it


def test_calibrate_and_score_refuse_poor_timing_in_one_line(late_camera: Path, tmp_path: Path) -> None:
    def poor(m: dict) -> None:  # type: ignore[type-arg]
        t = json.loads(json.dumps(GOOD))
        t["camera"]["max_gap_s"] = 0.62
        m["trial"] = {"timing": t}

    rec = with_meta(late_camera, tmp_path / "r", poor)
    out = tmp_path / "env.json"
    r = subprocess.run(gapbench_cmd() + ["calibrate", str(rec), "--out", str(out), "--quiet"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 1
    assert r.stderr.count("\n") == 1 and "field trial.timing: camera max frame gap 620 ms" in r.stderr
    assert "--accept-poor-timing" in r.stderr and "Traceback" not in r.stderr
    assert not out.exists()
    r = subprocess.run(gapbench_cmd() + ["calibrate", str(rec), "--out", str(out), "--quiet", "--accept-poor-timing",
                                         "--allow-prior"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    notes = json.loads(out.read_text())["fit"]["notes"]
    assert any("poor timing accepted: camera max frame gap 620 ms" in n for n in notes)
    s = subprocess.run(gapbench_cmd() + ["score", str(rec)], capture_output=True, text=True, timeout=300)
    assert s.returncode == 1 and "field trial.timing" in s.stderr and "--accept-poor-timing" in s.stderr


def test_the_run_s_gaps_count_its_edges() -> None:
    """Truth: frame times written by hand. Frames every 0.1 s from 0 to 1 s in a run from 0.05
    to 5 s: the run is unseen from 1.0 to 5.0 s, a gap that no interval between its frames shows."""
    t = np.arange(0.0, 1.001, 0.1)
    gaps = window_gaps(t, (0.05, 5.0))
    assert gaps[0] == pytest.approx(0.05) and gaps[-1] == pytest.approx(4.0) and gaps.sum() == pytest.approx(4.95)
    assert len(gaps) == 11  # the 9 intervals inside, and both edges
    np.testing.assert_allclose(window_gaps(np.zeros(0), (2.0, 3.5)), [1.5])  # no frame: the whole run
    stats = CaptureStats(grabbed=len(t), written=len(t), grab_t=t.tolist())
    fig = stats.figures(10.0, (0.05, 5.0))
    assert fig["max_gap_s"] == pytest.approx(4.0) and fig["grab_interval_s"]["max"] == pytest.approx(0.1)
    assert timing_problems({"camera": fig})[0].startswith("camera max frame gap 4000 ms exceeds 6 frame periods")


def test_a_recording_whose_frames_stop_before_its_run_ends_is_refused_whatever_its_figures_say(
    late_camera: Path, tmp_path: Path
) -> None:
    """Truth: the recording's own frames.csv. Its trial says the programs ran 30 s past its last
    frame (a host frozen through the end of a run, or a camera that stalled), while its stored
    figures pass every gate, as a trial that measured gaps between the frames inside the run
    only wrote them. The gate computed from the frames refuses it; a run its frames cover passes."""
    grab = read_recording(late_camera).grab_t

    def window(lo: float, hi: float):  # type: ignore[no-untyped-def]
        def edit(m: dict) -> None:  # type: ignore[type-arg]
            m["trial"] = {"timing": json.loads(json.dumps(GOOD)), "run_t": lo, "stop_t": hi}
        return edit

    covered = read_recording(with_meta(late_camera, tmp_path / "ok", window(grab[0] + 0.5, grab[-1] - 0.5)))
    assert check_timing(covered.meta, "ok", False, covered.grab_t) == []
    frozen = read_recording(with_meta(late_camera, tmp_path / "frozen", window(grab[0] + 0.5, grab[-1] + 30.0)))
    assert timing_problems(frozen.meta["trial"]["timing"]) == []
    with pytest.raises(PoorTimingError, match=r"frozen: field trial.timing: camera frames: none for 30\.0 s from "):
        check_timing(frozen.meta, "frozen", False, frozen.grab_t)
    s = subprocess.run(gapbench_cmd() + ["score", str(frozen.path)], capture_output=True, text=True, timeout=300)
    assert s.returncode == 1 and s.stderr.count("\n") == 1 and "camera frames: none for 30.0 s" in s.stderr
