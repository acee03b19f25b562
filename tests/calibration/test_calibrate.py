"""End to end on synthetic recordings with known truth: tracking accuracy and envelope recovery."""

from __future__ import annotations

import json
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from calibration.calibrate import calibrate
from calibration.errors import CalibrationError, RecordingError
from calibration.geometry import wrap
from calibration.report import write_report
from calibration.synth import SynthTruth, write_synthetic
from sim.envelope import COMMANDS, read_envelope, thesis_preset, write_envelope
from tests.calibration.synthetic import small_scene, truth, write_protocols

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)


@pytest.fixture(scope="module")
def protocols(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Path, SynthTruth]]:
    return write_protocols(tmp_path_factory.mktemp("protocols"))


@pytest.fixture(scope="module")
def calibration(protocols: dict[str, tuple[Path, SynthTruth]]):  # type: ignore[no-untyped-def]
    return calibrate([str(p) for p, _ in protocols.values()])


def test_tracked_poses_are_within_half_a_centimetre_and_a_degree(protocols, calibration) -> None:  # type: ignore[no-untyped-def]
    for rec, tracks in zip(calibration.recordings, calibration.tracks, strict=True):
        truth_of = protocols[rec.path.name][1]
        assert tracks.camera_report["rms_px"] < 0.6
        for name in rec.robots:
            s = tracks.smoothed[name]
            true = truth_of.pose_at(name, tracks.t)
            ok = np.isfinite(s.x[:, 0])
            assert ok.mean() > 0.95
            pos = np.hypot(*(s.x[ok, :2] - true[ok, :2]).T)
            yaw = np.degrees(np.abs(wrap(s.x[ok, 2] - true[ok, 2])))
            assert np.median(pos) <= 0.5, (rec.path.name, name, np.median(pos))
            assert np.median(yaw) <= 1.0, (rec.path.name, name, np.median(yaw))


def test_motor_speeds_are_recovered_within_two_percent(calibration) -> None:  # type: ignore[no-untyped-def]
    real = truth()
    env = calibration.envelope
    for wheel in ("left", "right"):
        for c in COMMANDS:
            want = real.motor_speed_cm_s[wheel][c].estimate
            got = env.motor_speed_cm_s[wheel][c]
            if want == 0:
                assert abs(got.estimate) < 0.3
            else:
                assert abs(got.estimate - want) <= 0.02 * abs(want), (wheel, c, got, want)
            assert got.low <= want <= got.high
    assert not any(n.startswith("motor_speed_cm_s") and "prior" in n for n in calibration.notes)


def test_latencies_are_recovered_within_one_frame(calibration) -> None:  # type: ignore[no-untyped-def]
    real = truth()
    env = calibration.envelope
    frame = 1 / 30
    assert abs(env.actuation_latency_s.estimate - real.actuation_latency_s.estimate) <= frame
    # sample-and-hold: a reading is on average half a refresh older than the pure delay
    delay, refresh = real.ir_timing()
    assert refresh > 0 and abs(real.ir_latency_s.estimate - (delay + refresh / 2)) < 1e-9
    assert abs(env.ir_latency_s.estimate - (delay + refresh / 2)) <= frame
    assert env.ir_latency_s.low <= delay + 0.01
    assert env.ir_latency_s.high >= delay + refresh - 0.01
    assert abs(env.brush_latency_s.estimate - real.brush_latency_s.estimate) <= frame
    # the envelope's sample-and-hold extension: the pure delay and the refresh, for the simulator
    assert env.ir_delay_s is not None and env.ir_refresh_s is not None
    assert abs(env.ir_delay_s.estimate - delay) <= frame
    assert env.ir_delay_s.low <= delay <= env.ir_delay_s.high
    assert env.ir_refresh_s.low <= refresh <= env.ir_refresh_s.high
    tau = env.actuation_time_constant_s
    assert tau is not None and abs(tau.estimate - real.lag_s) <= 0.01


def test_ir_range_response_and_brush_errors_are_recovered(calibration) -> None:  # type: ignore[no-untyped-def]
    real = truth()
    env = calibration.envelope
    assert abs(env.ir_max_range_cm.estimate - real.ir_max_range_cm.estimate) <= 0.05 * real.ir_max_range_cm.estimate
    rows = {r.distance_cm: r for r in env.ir_response}
    d = np.array(sorted(rows))
    true_lo = np.interp(d, [r.distance_cm for r in real.ir_response], [r.low for r in real.ir_response])
    true_hi = np.interp(d, [r.distance_cm for r in real.ir_response], [r.high for r in real.ir_response])
    mid = np.array([rows[x].estimate for x in d])
    inside = (d > 5) & (d < real.ir_max_range_cm.estimate - 3)  # inside the truth's table
    assert np.all(np.abs(mid[inside] - (true_lo + true_hi)[inside] / 2) < 10)
    assert env.brush_p_miss.low <= real.brush_p_miss.estimate <= env.brush_p_miss.high
    assert env.brush_p_false.low <= real.brush_p_false.estimate <= env.brush_p_false.high
    # the synthetic world's beam is the simulator's cone, with one range at every angle: the fits
    # must not say that the cut-off comes nearer with the angle (the independent world's cosine
    # return does: tests/bench/test_independent_reality.py)
    walls = [b.range_cm for b in calibration.ir.range_by_incidence if b.surface == "wall" and np.isfinite(b.range_cm)]
    assert walls and not any("the cut-off comes nearer with the angle" in n for n in calibration.notes), walls
    # nor that the walls' return falls with it (ir.incidence_exponent): the cone's return does not
    inc = calibration.ir.incidence
    assert env.ir_incidence_exponent is None and (inc is None or not inc.significant), inc
    # and its beam is the set-up's cone (ir.beam_half_angle_deg not written), not the axis alone
    assert calibration.ir.range_measure == "cone" and env.ir_beam_half_angle_deg is None


def test_the_envelope_is_a_valid_document_with_provenance(calibration, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "envelope.json"
    write_envelope(calibration.envelope, out)
    back = read_envelope(out)
    assert back.fit is not None
    assert back.fit["samples"]["motor"] > 20 and back.fit["samples"]["ir"] > 1000 and back.fit["samples"]["brush"] > 100
    assert len(back.fit["recordings"]) == 3
    assert any("control_period_s" in n for n in back.fit["notes"])
    assert back.control_period_s == thesis_preset().control_period_s


def test_the_report_has_every_figure_and_the_table(calibration, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    page = write_report(calibration, tmp_path / "rep")
    text = page.read_text()
    images = re.findall(r'<img src="([^"]+)"', text)
    assert {"motor.png", "latency.png", "ir.png", "tracks.png", "envelope.png"} <= set(images)
    assert sum(i.startswith("still-") for i in images) == 6
    for i in images:
        assert (page.parent / i).stat().st_size > 1000
    assert "actuation_latency_s" in text and "ir.max_range_cm" in text


@pytest.fixture(scope="module")
def small(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("small") / "rec"
    write_synthetic(small_scene(seed=3, seconds=6.0), root)
    return root


def test_unfitted_aspects_come_from_the_prior_and_are_listed(small: Path, tmp_path: Path) -> None:
    rec = shutil.copytree(small, tmp_path / "r")
    doc = json.loads((rec / "recording.json").read_text())
    for r in doc["robots"].values():
        r["sensors"] = [s for s in r["sensors"] if s["type"] != "ir"]
    (rec / "recording.json").write_text(json.dumps(doc))
    prior = thesis_preset()
    with pytest.raises(CalibrationError, match=r"steady segments? \(at least 2 needed\).*not written"):
        calibrate([str(rec)], prior=prior)
    cal = calibrate([str(rec)], prior=prior, allow_prior=True)
    assert cal.envelope.ir_latency_s == prior.ir_latency_s
    assert cal.envelope.ir_response == prior.ir_response
    assert "ir: 0 readings of sensors that saw something in range (at least 50 needed); from the prior" in cal.notes
    # three seconds of motor-steps hold only some commands: the others are listed too
    assert any(n.startswith("motor_speed_cm_s.") and "prior" in n for n in cal.notes)


def test_robot_selection_and_margin_are_checked(small: Path, protocols, calibration) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(RecordingError, match="no robot named 'hunter'"):
        calibrate([str(small)], robot="hunter")
    with pytest.raises(CalibrationError, match="margin"):
        calibrate([str(small)], margin=-0.1)
    wide = calibrate([str(p) for p, _ in protocols.values()], robot="pred", margin=0.2, tracks=calibration.tracks)
    assert wide.envelope.robot == "pred"
    assert wide.notes == [n for n in wide.notes if not n.endswith("from the prior") or n.startswith("control_period")]
    ff = wide.envelope.motor_speed_cm_s["left"]["fastforward"]
    assert ff.high - ff.low >= 0.4 * abs(ff.estimate) - 2e-4  # bounds are rounded to 4 decimals
    assert math.isfinite(ff.estimate)
