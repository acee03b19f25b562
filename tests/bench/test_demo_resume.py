"""`gapbench demo --resume`: a stopped run goes on with the options it was started with.

Truth: the contract in `bench.demo.run_demo`'s docstring and docs/bench.md. The default tests
check its parts on folders built here (the recording format's `trial.status`, the score
documents' keys); the slow one stops a real quick demo with SIGKILL in its first contest trial
and checks, by inode and modification time, that the resumed run kept what was done and ran
what was not.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from bench.demo import PLAN_NAME, QUICK, complete_recording, kept_score, plan_document, resumed_options
from bench.errors import CliError

from ..conftest import gapbench_cmd, skip_if_refused_for_timing


def _rec(folder: Path, status: str) -> Path:
    folder.mkdir(parents=True)
    (folder / "recording.json").write_text(json.dumps({"format": "gapbench.recording/1",
                                                       "trial": {"status": status, "duration_s": 12.0}}))
    return folder


def test_only_complete_recordings_with_scores_are_kept(tmp_path: Path) -> None:
    assert complete_recording(_rec(tmp_path / "recordings" / "calibration-bump", "complete"))
    for status in ("recording", "running", "interrupted", "failed"):
        assert not complete_recording(_rec(tmp_path / status, status))
    assert not complete_recording(tmp_path / "nothing")
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "recording.json").write_text("{not json")
    assert not complete_recording(broken)
    _rec(tmp_path / "recordings" / "contest-fitted-0", "complete")
    assert kept_score(tmp_path, "fitted", 0) is None  # recorded, not scored
    score = tmp_path / "scores" / "fitted-0" / "score.json"
    score.parent.mkdir(parents=True)
    score.write_text(json.dumps({"real": {"caught": True}, "sim": {"catch_rate": 0.5}}))
    assert kept_score(tmp_path, "fitted", 0) == {"real": {"caught": True}, "sim": {"catch_rate": 0.5}}
    score.write_text("[1, 2")  # a score cut short is not kept (the trial is scored again)
    assert kept_score(tmp_path, "fitted", 0) is None
    _rec(tmp_path / "recordings" / "contest-fitted-1", "interrupted")
    (tmp_path / "scores" / "fitted-1").mkdir()
    (tmp_path / "scores" / "fitted-1" / "score.json").write_text(json.dumps({"real": {}, "sim": {}}))
    assert kept_score(tmp_path, "fitted", 1) is None


def test_resume_takes_the_stored_options_and_refuses_others(tmp_path: Path) -> None:
    with pytest.raises(CliError, match="no demo to resume there"):
        resumed_options(tmp_path, {})
    doc = plan_document("benign", True, 7, QUICK)
    (tmp_path / PLAN_NAME).write_text(json.dumps(doc))
    assert resumed_options(tmp_path, {"quick": None, "seed": None, "reality": None}) == doc
    assert resumed_options(tmp_path, {"seed": 7, "generations": QUICK.generations}) == doc
    with pytest.raises(CliError) as err:
        resumed_options(tmp_path, {"generations": 300})
    msg = str(err.value)
    assert "--generations 300" in msg and f"generations = {QUICK.generations}" in msg and "\n" not in msg
    with pytest.raises(CliError, match="--reality thesis-like differs"):
        resumed_options(tmp_path, {"reality": "thesis-like"})
    # more rounds than the run was started with: it goes on with them (its rounds do not depend on
    # how many follow); fewer is refused like any other change
    more = resumed_options(tmp_path, {"rounds": 3})
    assert more["plan"]["rounds"] == 3 and {**more, "plan": {**more["plan"], "rounds": QUICK.rounds}} == doc
    (tmp_path / PLAN_NAME).write_text(json.dumps(more))
    with pytest.raises(CliError, match="--rounds 2 differs from the run's stored rounds = 3"):
        resumed_options(tmp_path, {"rounds": 2})
    (tmp_path / PLAN_NAME).write_text(json.dumps({**doc, "format": "other/1"}))
    with pytest.raises(CliError, match="field format"):
        resumed_options(tmp_path, {})


def test_resume_without_a_run_is_a_one_line_error(tmp_path: Path) -> None:
    r = subprocess.run(gapbench_cmd() + ["demo", "--out", str(tmp_path / "none"), "--resume"], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode != 0 and "no demo to resume" in r.stderr
    assert r.stderr.strip().count("\n") == 0 and "Traceback" not in r.stderr
    assert not (tmp_path / "none").exists()


@pytest.mark.slow
def test_a_demo_killed_in_its_first_contest_trial_resumes_and_finishes(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    proc = subprocess.Popen(gapbench_cmd() + ["demo", "--out", str(out), "--quick"], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    seen = []
    assert proc.stdout is not None
    for line in proc.stdout:
        seen.append(line)
        if "contest trial 'fitted' 1/1" in line:
            time.sleep(4.0)
            os.killpg(proc.pid, signal.SIGKILL)
            break
    proc.wait(60)
    assert any("contest trial 'fitted' 1/1" in s for s in seen), "".join(seen)[-2000:]
    videos = sorted(p for p in (out / "recordings").glob("calibration-*/video.mjpeg")
                    if "poor-timing" not in p.parent.name)  # a busy host's repeats are kept aside
    cal = {str(p): (p.stat().st_ino, p.stat().st_mtime_ns) for p in videos}
    scripts = len(QUICK.calib_seconds)  # every calibration script was recorded before the kill
    assert len(cal) == scripts and not (out / "summary.json").exists()
    r = subprocess.run(gapbench_cmd() + ["demo", "--out", str(out), "--resume"], capture_output=True, text=True,
                       timeout=1200)
    if r.returncode != 0:
        skip_if_refused_for_timing(r.stderr)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.count("kept from the earlier start") == scripts and "(resumed)" in r.stdout
    assert {str(p): (p.stat().st_ino, p.stat().st_mtime_ns) for p in videos} == cal
    assert "evolution 'fitted': resumed" in r.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["quick"] is True and summary["plan"]["generations"] == QUICK.generations
    for name in ("fitted", "perfect", "cross-fitted-predator", "cross-perfect-predator"):
        assert complete_recording(out / "recordings" / f"contest-{name}-0")
        assert (out / "scores" / f"{name}-0" / "score.json").is_file()


@pytest.mark.slow
def test_a_finished_demo_goes_on_with_more_rounds(tmp_path: Path) -> None:
    """A one-round quick demo resumed with --rounds 2: its round is kept (calibration videos and
    contest trials untouched, by inode and mtime), its evolution runs found finished, and round 2
    recalibrates from its 8 recordings and runs its own trials. Truth: the one-round run's own
    files, and the plan the demo was given."""
    out = tmp_path / "demo"
    r = subprocess.run(gapbench_cmd() + ["demo", "--out", str(out), "--quick"], capture_output=True, text=True,
                       timeout=1200)
    if r.returncode != 0:
        skip_if_refused_for_timing(r.stderr)
    assert r.returncode == 0, r.stderr[-2000:]
    first = sorted(p for p in (out / "recordings").glob("*/video.mjpeg") if "poor-timing" not in p.parent.name)
    stamps = {str(p): (p.stat().st_ino, p.stat().st_mtime_ns) for p in first}
    assert len(stamps) == 8
    r = subprocess.run(gapbench_cmd() + ["demo", "--out", str(out), "--resume", "--rounds", "2"],
                       capture_output=True, text=True, timeout=1200)
    if r.returncode != 0:
        skip_if_refused_for_timing(r.stderr)
    assert r.returncode == 0, r.stderr[-2000:]
    assert {str(p): (p.stat().st_ino, p.stat().st_mtime_ns) for p in first} == stamps
    assert r.stdout.count("kept from the earlier start") == 8
    assert "evolution 'fitted': resumed, all its generations were done" in r.stdout
    assert "round 2: recalibrating from all 8 recordings so far" in r.stdout
    assert json.loads((out / PLAN_NAME).read_text())["plan"]["rounds"] == 2
    summary = json.loads((out / "summary.json").read_text())
    assert [row["round"] for row in summary["rounds"]] == [1, 2] and summary["plan"]["rounds"] == 2
    assert set(summary["champions"]) == {"fitted", "perfect", "fitted-round2", "perfect-round2"}
    r = subprocess.run(gapbench_cmd() + ["demo", "--out", str(out), "--resume", "--rounds", "1"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode != 0 and "--rounds 1 differs from the run's stored rounds = 2" in r.stderr
    assert r.stderr.strip().count("\n") == 0


def test_a_recording_with_poor_timing_is_run_again_and_kept_aside(tmp_path: Path) -> None:
    """The last of a trial's repeats that failed the timing gates stopped the earlier start: on
    resume that trial is run again, and the poor recording is kept beside the earlier ones."""
    from bench.demo import _repeating
    from bench.trial import TrialResult

    folder = tmp_path / "recordings"
    for k in (1, 2, 3):
        _rec(folder / f"contest-fitted-0.poor-timing-{k}", "complete")
    rec = _rec(folder / "contest-fitted-0", "complete")
    meta = json.loads((rec / "recording.json").read_text())
    meta["trial"]["timing"] = {"problems": ["camera max frame gap 745 ms exceeds 6 frame periods"]}
    (rec / "recording.json").write_text(json.dumps(meta))
    assert not complete_recording(rec)

    def run() -> TrialResult:
        _rec(rec, "complete")
        return TrialResult(rec, 100, {}, [], 0.0, 1.0, True, timing={"problems": []})

    res, again = _repeating("contest trial 'fitted' 1", rec, lambda: None, run, wait_s=0, seconds=1.0)
    assert res.ok and again == 0 and complete_recording(rec)
    kept = json.loads((folder / "contest-fitted-0.poor-timing-4" / "recording.json").read_text())
    assert kept["trial"]["timing"]["problems"]
    assert sorted(p.name for p in folder.iterdir()) == ["contest-fitted-0"] + [
        f"contest-fitted-0.poor-timing-{k}" for k in (1, 2, 3, 4)]


def test_a_kept_recording_whose_frames_stop_before_its_run_ends_is_run_again(tmp_path: Path) -> None:
    """A trial of an earlier start whose host froze through the end of its run stored figures
    that pass (its gaps were measured between the frames inside the run only). Truth: the
    recording's own frames.csv, which ends 30 s before its `trial.stop_t`. Resume must not keep
    it (nor its score), and clearing it for the new attempt keeps it aside as poor timing."""
    from bench.demo import _clear
    from calibration.recording import read_recording
    from calibration.synth import write_synthetic
    from tests.calibration.synthetic import small_scene

    rec = tmp_path / "recordings" / "contest-fitted-0"
    write_synthetic(small_scene(seconds=2.0), rec)
    grab = read_recording(rec).grab_t
    meta = json.loads((rec / "recording.json").read_text())

    def window(lo: float, hi: float) -> None:
        meta["trial"] = {"status": "complete", "duration_s": hi - lo, "run_t": lo, "stop_t": hi,
                         "timing": {"camera": {"nominal_fps": 30.0, "max_gap_s": 0.04}, "problems": []}}
        (rec / "recording.json").write_text(json.dumps(meta))

    score = tmp_path / "scores" / "fitted-0" / "score.json"
    score.parent.mkdir(parents=True)
    score.write_text(json.dumps({"real": {"caught": False}, "sim": {"catch_rate": 0.5}}))
    window(float(grab[0]) + 0.2, float(grab[-1]) - 0.2)
    assert complete_recording(rec) and kept_score(tmp_path, "fitted", 0) is not None
    window(float(grab[0]) + 0.2, float(grab[-1]) + 30.0)
    assert not complete_recording(rec) and kept_score(tmp_path, "fitted", 0) is None
    _clear(rec)
    assert not rec.exists() and (rec.parent / "contest-fitted-0.poor-timing-1" / "frames.csv").is_file()


def test_a_kept_trial_of_other_controllers_is_refused(tmp_path: Path) -> None:
    """A kept trial must be of the champions the run chooses now: the genome files the trial
    recorded beside it (bench.trial keeps each under its file's name) are compared byte for byte."""
    import dataclasses

    from bench.demo import _bench

    from ..conftest import DATA

    champs = {}
    for sp in ("predator", "prey"):
        champs[sp] = tmp_path / "champions" / f"fitted-{sp}.xml"
        champs[sp].parent.mkdir(exist_ok=True)
        champs[sp].write_bytes((DATA / f"standard-{sp}-20.xml").read_bytes())
    rec = _rec(tmp_path / "recordings" / "contest-fitted-0", "complete")
    (rec / "fitted-predator.xml").write_bytes(champs["predator"].read_bytes())
    (rec / "fitted-prey.xml").write_bytes((DATA / "standard-prey-20.xml").read_bytes().replace(b"<", b" <", 1))
    plan = dataclasses.replace(QUICK, trials=1)
    with pytest.raises(CliError, match=r"contest-fitted-0: its prey is not the champion this run chooses now"):
        _bench(tmp_path, "thesis-like", "fitted", champs, None, plan, 1, resume=True)
