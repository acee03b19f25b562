"""A demo trial whose timing fails the gates is run again (bench.demo._repeating).

Truth: the contract in its docstring, checked on stand-in trials that write a recording folder and
report their timing problems as `bench.trial.run_trial` does (TrialResult.timing["problems"])."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from bench.demo import TIMING_REPEATS, _repeating
from bench.trial import TrialResult

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)


def _trial(rec: Path, outcomes: list[list[str]]):  # type: ignore[no-untyped-def]
    calls = {"run": 0, "place": 0}

    def run() -> TrialResult:
        k = calls["run"]
        calls["run"] += 1
        rec.mkdir()
        (rec / "attempt.txt").write_text(str(k))
        return TrialResult(rec, 100, {}, [], 0.0, 1.0, True, timing={"problems": outcomes[min(k, len(outcomes) - 1)]})

    def place() -> None:
        calls["place"] += 1

    return run, place, calls


def test_a_trial_with_poor_timing_is_run_again_and_kept_aside(tmp_path: Path) -> None:
    rec = tmp_path / "contest-fitted-0"
    run, place, calls = _trial(rec, [["camera max frame gap 211 ms exceeds 6 frame periods"], []])
    res, again = _repeating("contest trial 'fitted' 1", rec, place, run, wait_s=0)
    assert again == 1 and calls == {"run": 2, "place": 1}
    assert (rec / "attempt.txt").read_text() == "1" and res.timing["problems"] == []
    assert (tmp_path / "contest-fitted-0.poor-timing-1" / "attempt.txt").read_text() == "0"


def test_repeats_stop_after_the_limit_and_the_last_attempt_stands(tmp_path: Path) -> None:
    rec = tmp_path / "calibration-bump"
    run, place, calls = _trial(rec, [["robot pred: telemetry loss 9.0% exceeds 5%"]])
    res, again = _repeating("calibration trial bump", rec, place, run, wait_s=0)
    assert again == TIMING_REPEATS and calls["run"] == TIMING_REPEATS + 1
    assert res.timing["problems"] and (rec / "attempt.txt").read_text() == str(TIMING_REPEATS)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["calibration-bump"] + [
        f"calibration-bump.poor-timing-{k}" for k in range(1, TIMING_REPEATS + 1)]


def test_a_failed_trial_is_not_repeated(tmp_path: Path) -> None:
    rec = tmp_path / "contest-perfect-3"

    def run() -> TrialResult:
        rec.mkdir()
        return TrialResult(rec, 0, {}, ["board gone"], None, None, False, timing={"problems": ["no frames"]})

    res, again = _repeating("contest trial 'perfect' 4", rec, lambda: None, run, wait_s=0)
    assert again == 0 and not res.ok


def test_each_repeat_waits_longer_for_the_host_to_settle(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """Repeat k waits k times `wait_s` before the robots are put back: the waits grow (1, 2, 3
    times), so a busy spell of the host has passed before the next attempt. The sleeps are
    recorded, not slept."""
    import bench.demo as demo

    slept: list[float] = []
    monkeypatch.setattr(demo.time, "sleep", slept.append)
    rec = tmp_path / "contest-cross-fitted-predator-0"
    run, place, calls = _trial(rec, [["camera max frame gap 745 ms exceeds 6 frame periods"]])
    _repeating("contest trial 'cross-fitted-predator' 1", rec, place, run, wait_s=20.0)
    assert slept == [20.0 * k for k in range(1, TIMING_REPEATS + 1)] and calls["place"] == TIMING_REPEATS


# --- disk space: a long run is refused up front, and a trial before it starts, not half-written --------
def _recording(folder: Path, name: str, seconds: float, video_bytes: int) -> int:
    rec = folder / name
    rec.mkdir(parents=True)
    (rec / "recording.json").write_text(json.dumps({"trial": {"duration_s": seconds}}))
    (rec / "video.mjpeg").write_bytes(b"\0" * video_bytes)
    return sum(f.stat().st_size for f in rec.iterdir())


def test_the_recording_rate_is_bytes_over_trial_seconds(tmp_path: Path) -> None:
    """Truth: the files' sizes as the file system reports them, over the durations written."""
    from bench.demo import recording_rate

    assert recording_rate(tmp_path / "none") is None and recording_rate(tmp_path) is None
    a = _recording(tmp_path, "calibration-bump", 10.0, 1_000_000)
    b = _recording(tmp_path, "calibration-ir-approach", 30.0, 2_000_000)
    (tmp_path / "stray").mkdir()  # no recording.json: not counted
    (tmp_path / "stray" / "big").write_bytes(b"\0" * 5_000_000)
    assert recording_rate(tmp_path) == (a + b) / 40.0


def test_a_trial_the_disk_cannot_hold_is_refused_before_it_runs(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    import shutil as sh

    import pytest

    from bench.demo import need_space
    from bench.errors import CliError

    folder = tmp_path / "recordings"
    _recording(folder, "calibration-motor-steps", 10.0, 3_000_000)  # 0.3 MB/s
    real = sh.disk_usage

    def free(mb: float):  # type: ignore[no-untyped-def]
        return lambda p: real(p)._replace(free=int(mb * 1e6))

    rec = folder / "contest-fitted-0"
    run, place, calls = _trial(rec, [[]])
    monkeypatch.setattr("bench.demo.shutil.disk_usage", free(30.0))  # 60 s + 5 s at 0.3 MB/s, twice: 39 MB
    with pytest.raises(CliError) as err:
        _repeating("contest trial 'fitted' 1", rec, place, run, wait_s=0, seconds=60.0)
    msg = str(err.value)
    assert "\n" not in msg and str(folder) in msg and "0.04 GB" in msg and "0.03 GB free" in msg
    assert calls["run"] == 0 and not rec.exists()
    monkeypatch.setattr("bench.demo.shutil.disk_usage", free(40.0))
    res, again = _repeating("contest trial 'fitted' 1", rec, place, run, wait_s=0, seconds=60.0)
    assert calls["run"] == 1 and res.ok and again == 0
    with pytest.raises(CliError, match=r"needs about 2\.00 GB and its disk has 0\.04 GB free"):
        need_space(tmp_path / "not-yet" / "made", 2e9, "the rest of the run")
