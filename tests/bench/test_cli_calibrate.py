"""The calibration commands as a user runs them: synth-recording, track, calibrate; one-line errors."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import cv2
import pytest

from sim.envelope import read_envelope
from tests.conftest import gapbench_cmd

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)


def run(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(gapbench_cmd() + list(args), capture_output=True, text=True, cwd=cwd, timeout=600)


@pytest.fixture(scope="module")
def rec(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("cli")
    r = run(
        "synth-recording",
        str(root / "rec"),
        "--protocol",
        "motor-steps",
        "--robots",
        "pred,prey",
        "--seconds",
        "12",
        "--seed",
        "4",
    )
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout.splitlines()[-1])["seconds"] == 12
    assert "render [" in r.stderr  # the progress bar
    return root / "rec"


def test_track_writes_tracks_and_an_overlay(rec: Path, tmp_path: Path) -> None:
    r = run("track", str(rec), "--out", str(tmp_path / "t.csv"), "--overlay", str(tmp_path / "o.mp4"))
    assert r.returncode == 0, r.stderr
    assert "track [" in r.stderr and "overlay [" in r.stderr
    summary = json.loads(r.stdout.splitlines()[-1])
    assert summary["robots"]["pred"]["detected"] > 0.9 * summary["robots"]["pred"]["frames"]
    lines = (tmp_path / "t.csv").read_text().splitlines()
    assert lines[0].startswith("robot,frame,t,detected,used,x_cm,y_cm,yaw_deg,speed_cm_s,turn_deg_s")
    assert len(lines) == 1 + 2 * summary["frames"]
    cap = cv2.VideoCapture(str(tmp_path / "o.mp4"))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == summary["frames"]


def test_calibrate_writes_an_envelope_and_a_report(rec: Path, tmp_path: Path) -> None:
    args = ["calibrate", str(rec), "--out", str(tmp_path / "env.json"), "--report", str(tmp_path / "rep"),
            "--margin", "0.1", "--quiet"]
    # 12 s of motor-steps: no IR or brush data
    r = run(*args)
    assert r.returncode == 1 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    assert r.stderr.startswith("gapbench calibrate: error: ir: 0 readings") and "not written" in r.stderr
    assert not (tmp_path / "env.json").exists()
    r = run(*args, "--allow-prior")
    assert r.returncode == 0, r.stderr
    env = read_envelope(tmp_path / "env.json")
    assert any(n.startswith("ir: 0 readings") and n.endswith("from the prior") for n in env.fit["notes"])
    assert env.fit is not None and env.fit["margin"] == 0.1 and env.fit["samples"]["motor"] > 0
    assert (tmp_path / "rep" / "report.html").exists()
    assert 0.08 < env.actuation_latency_s.estimate < 0.2


@pytest.mark.parametrize(
    "args,needle",
    [
        (["track", "/nonexistent-dir", "--out", "t.csv"], "/nonexistent-dir: not a recording directory"),
        (["calibrate", "REC", "--out", "env.json", "--margin", "-1"], "--margin: must be >= 0"),
        (["calibrate", "REC", "--out", "missing-dir/env.json"], "directory missing-dir does not exist"),
        (["calibrate", "REC", "--out", "env.json", "--prior", "bad.json"], "bad.json:1:1: not valid JSON"),
        (["calibrate", "REC", "--out", "env.json", "--robot", "hunter"], "no robot named 'hunter'"),
        (["synth-recording", "new", "--size", "10x10"], "--size: 10x10 is outside"),
        (["synth-recording", "new", "--robots", "a,a"], "--robots: expected distinct"),
        (["track", "BROKEN", "--out", "t.csv"], "field markers.dictionary = 'DICT_NOPE'"),
    ],
)
def test_bad_input_gives_one_line_and_a_nonzero_exit(rec: Path, tmp_path: Path, args: list[str], needle: str) -> None:
    (tmp_path / "bad.json").write_text("")
    broken = tmp_path / "broken"
    broken.mkdir()
    for f in rec.iterdir():
        (broken / f.name).symlink_to(f)
    (broken / "recording.json").unlink()
    doc = json.loads((rec / "recording.json").read_text())
    doc["markers"]["dictionary"] = "DICT_NOPE"
    (broken / "recording.json").write_text(json.dumps(doc))
    args = [str(rec) if a == "REC" else str(broken) if a == "BROKEN" else a for a in args]
    r = run(*args, cwd=tmp_path)
    assert r.returncode != 0
    err = r.stderr.strip()
    assert needle in err
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "env.json").exists() and not (tmp_path / "t.csv").exists()


def test_refine_recalibrates_with_the_runs_envelope_as_prior(rec: Path, tmp_path: Path) -> None:
    """`gapbench refine RUN REC...`: the run's envelope (the thesis preset here) is the prior, the
    new envelope is written, and the change is measured against the run's envelope: the aspects
    the recording fits (motor speeds, actuation) moved, those it cannot (IR, taken from the
    prior) did not. Truth: envelope_change of the two files, recomputed here."""
    from bench.refine import envelope_change
    from sim.envelope import thesis_preset

    cfg = tmp_path / "exp.toml"
    cfg.write_text("[evolve]\npopulation = 4\ngenerations = 1\nseed = 2\n[contest]\nsteps = 40\n")
    r = run("evolve", "--config", str(cfg), "--out", str(tmp_path / "run"), "--workers", "1", "--quiet")
    assert r.returncode == 0, r.stderr
    out = tmp_path / "env.json"
    r = run("refine", str(tmp_path / "run"), str(rec), "--out", str(out), "--json", str(tmp_path / "change.json"),
            "--allow-prior")
    assert r.returncode == 0, r.stderr
    assert "gapbench evolve --from" in r.stdout
    doc = json.loads((tmp_path / "change.json").read_text())
    assert doc["last_generation"] == 0
    want = envelope_change(thesis_preset(), read_envelope(out))
    assert doc["change"] == json.loads(json.dumps(want))
    per = doc["change"]["per_aspect"]
    assert per["ir.max_range_cm"] == 0.0 and per["motor_speed_cm_s.left.fastforward"] > 0
    r = run("refine", str(tmp_path), str(rec), "--out", str(tmp_path / "x.json"))
    assert r.returncode != 0 and len(r.stderr.strip().splitlines()) == 1 and "run store" in r.stderr
