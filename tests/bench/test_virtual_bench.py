"""The virtual bench as a lab uses it: the twin in its own process, trials through real ptys and an MJPEG
camera, recordings that survive interruptions and errors, scoring and its report in a browser."""

from __future__ import annotations

import json
import math
import signal
import subprocess
import time
import urllib.error
import urllib.request
from pathlib import Path

import cv2
import pytest

from bench.lab import read_lab
from bench.twin.client import TwinProcess
from calibration.recording import read_recording
from tests.conftest import DATA, gapbench_cmd, render_in_chromium

GENOMES = {"pred": DATA / "standard-predator-20.xml", "prey": DATA / "standard-prey-20.xml"}


@pytest.fixture(scope="module")
def twin(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    root = tmp_path_factory.mktemp("twin")
    with TwinProcess(reality="thesis-like", robots=dict(GENOMES), lab_out=root / "lab.toml") as t:
        yield t


def test_the_twin_serves_boards_a_camera_and_its_state(twin: TwinProcess) -> None:
    from firmware_cpl.host import BoardLink

    for name in ("pred", "prey"):
        with BoardLink(twin.ports[name]) as link:
            assert link.hello().board_id == f"twin-{name}"
    cap = cv2.VideoCapture(twin.camera)
    frames = [cap.read() for _ in range(10)]
    cap.release()
    assert all(ok for ok, _ in frames) and frames[-1][1].shape == (720, 1280, 3)
    twin.place({"pred": (80.0, 70.0, 45.0)})
    state = twin.state()
    assert state["robots"]["pred"][:2] == pytest.approx([80.0, 70.0], abs=0.5)
    with pytest.raises(urllib.error.HTTPError):
        urllib.request.urlopen(f"{twin.base}/place?ghost=1,2,3", timeout=5)
    lab = read_lab(twin.lab)
    assert set(lab.robots) == {"pred", "prey"} and len(lab.arena_markers) >= 4



def test_a_twin_that_answers_late_is_asked_again_and_one_that_never_does_is_named(
        twin: TwinProcess, monkeypatch: pytest.MonkeyPatch) -> None:
    """A busy host can starve the twin's HTTP thread past a request's timeout. Truth: the twin
    process itself, stopped with SIGSTOP (it answers nothing) and continued with SIGCONT. A
    request sent while it is stopped is sent again and succeeds once it runs; one that never gets
    an answer is a one-line error naming the twin and the request, not a bare "timed out"."""
    import threading

    from bench.errors import CliError
    from bench.twin import client

    monkeypatch.setattr(client, "HTTP_TIMEOUT_S", 0.5)
    twin.proc.send_signal(signal.SIGSTOP)
    try:
        threading.Timer(0.8, twin.proc.send_signal, (signal.SIGCONT,)).start()
        twin.place({"pred": (90.0, 80.0, 10.0)})  # the first try times out, a later one is answered
        assert twin.state()["robots"]["pred"][:2] == pytest.approx([90.0, 80.0], abs=0.5)
        twin.proc.send_signal(signal.SIGSTOP)
        with pytest.raises(CliError, match=r"the twin at http://127\.0\.0\.1:\d+ did not answer /state \(3 tries"):
            twin.state()
    finally:
        twin.proc.send_signal(signal.SIGCONT)
    assert twin.state()["robots"]

def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(gapbench_cmd() + list(args), capture_output=True, text=True, timeout=300)


def test_a_contest_trial_records_and_scores_with_a_report(twin: TwinProcess, tmp_path: Path) -> None:
    twin.place({"pred": (100.0, 140.0, 0.0), "prey": (220.0, 150.0, 180.0)})
    rec = tmp_path / "rec"
    r = run(
        "trial",
        "--robot",
        f"pred={twin.ports['pred']}:{GENOMES['pred']}",
        "--robot",
        f"prey={twin.ports['prey']}:{GENOMES['prey']}",
        "--camera",
        twin.camera,
        "--lab",
        str(twin.lab),
        "--duration",
        "8",
        "--out",
        str(rec),
    )
    assert r.returncode == 0, r.stderr
    assert "uploaded" in r.stderr and "confirmed" in r.stderr
    assert "timing: " in r.stderr and " fps of 30.0, 0 dropped, max gap " in r.stderr
    doc = json.loads((rec / "recording.json").read_text())
    assert doc["trial"]["status"] == "complete"
    # the lab's camera latency travels with the recording, and each board's clock estimate
    assert doc["camera"]["latency_s"] == read_lab(twin.lab).latency_s > 0
    assert {n: c["method"] for n, c in doc["trial"]["clocks"].items()} == {"pred": "pings", "prey": "pings"}
    recording = read_recording(rec)
    assert len(recording.frame_t) > 8 * 20
    assert all(len(t.t) > 8 * 15 for t in recording.telemetry.values())
    assert recording.robots["pred"].sensors_of("ir") and recording.robots["pred"].genotype == GENOMES["pred"].name
    # the real fitness is the simulator's fitness of the tracked paths
    s = run("score", str(rec), "--sim-trials", "4", "--report", str(tmp_path / "rep"))
    assert s.returncode == 0, s.stderr
    summary = json.loads(s.stdout.splitlines()[-1], parse_constant=lambda c: pytest.fail(f"{c} in score JSON"))
    score = json.loads((tmp_path / "rep" / "score.json").read_text(), parse_constant=lambda c: pytest.fail(c))
    # control steps up to the end, plus the catch moment when the trial ended on one
    assert len(score["divergence_curve_cm"]["pred"]) == math.ceil(summary["real"]["seconds"] / 0.1 - 1e-6) + 1
    assert summary["real"]["catch_shape"] == "sim"
    assert summary["sim_trials"] == 4 and set(summary["transfer_ratio"]) == {"predator", "prey"}
    assert 7.5 <= summary["real"]["seconds"] <= 8.0 or summary["real"]["caught"]
    truth = twin.state()["robots"]
    assert truth  # the twin kept running through the trial
    page = tmp_path / "rep" / "report.html"
    for img in ("trajectories.png", "fitness.png", "divergence.png"):
        assert (page.parent / img).stat().st_size > 5000
    assert not render_in_chromium(page, tmp_path / "shot.png")
    # the simulated contests take a contest set-up given (a lab's experiment file): the one
    # simulated is stated in the figures, with the bench's arena and length in place of its own
    assert summary["sim"]["config"]["drive_kv_turn"] == 4.0
    exp = tmp_path / "walls.toml"
    exp.write_text("[contest]\ndrive_kv_turn = [4, 40]\narena_width_cm = [300, 300]\n")
    s = run("score", str(rec), "--sim-trials", "2", "--config", str(exp))
    assert s.returncode == 0, s.stderr
    cfg = json.loads(s.stdout.splitlines()[-1])["sim"]["config"]
    assert cfg["drive_kv_turn"] == [4.0, 40.0]
    assert cfg["arena_width_cm"] == [score["sim"]["config"]["arena_width_cm"][0]] * 2 != [300.0, 300.0]
    # the wall measure takes the recording and simulates its pair from its start (8 s hold too
    # few turning stretches at walls for a figure: it says so)
    from sim.envelope import thesis_preset, write_envelope

    write_envelope(thesis_preset(), tmp_path / "env.json")
    w = run("walls", str(rec), "--envelope", str(tmp_path / "env.json"), "--gains", "4,40", "--sim-trials", "1",
            "--wall-frictions", "0", "--quiet", "--json", str(tmp_path / "walls.json"))
    assert w.returncode == 0, w.stderr
    doc = json.loads((tmp_path / "walls.json").read_text())
    assert doc == json.loads(w.stdout.splitlines()[-1]) and set(doc["sim"]) == {"4", "40"}
    assert doc["bench"]["ratio"] is None and "not measured" in doc["verdict"] and doc["configured_kv_turn"] == 4.0
    assert w.stderr.strip().splitlines() == [doc["verdict"], doc["slide"]["verdict"], doc["grid_verdict"]]
    assert [(r["wall_friction"], r["drive_kv_turn"]) for r in doc["grid"]] == [(0.4, 4.0), (0.4, 40.0), (0.0, 4.0),
                                                                               (0.0, 40.0)]
    assert set(doc["slide"]["sim"]) == {"4", "40"} and doc["slide"]["verdict"].startswith("walls: ")


def test_interrupting_a_trial_leaves_a_readable_recording(twin: TwinProcess, tmp_path: Path) -> None:
    rec = tmp_path / "rec"
    proc = subprocess.Popen(
        gapbench_cmd()
        + [
            "trial",
            "--robot",
            f"pred={twin.ports['pred']}",
            "--robot",
            f"prey={twin.ports['prey']}",
            "--camera",
            twin.camera,
            "--lab",
            str(twin.lab),
            "--script",
            "motor-steps",
            "--out",
            str(rec),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # Ctrl-C's default action: a suite started in the background of a non-interactive shell
        # (`nohup make test &`) passes SIGINT on ignored, and Python then keeps it ignored
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    wait_for(lambda: frames_recorded(rec) >= 30, 60, "30 recorded frames")
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    doc = json.loads((rec / "recording.json").read_text())
    assert doc["trial"]["status"] == "interrupted" and doc["kind"] == "calibration"
    recording = read_recording(rec)
    assert len(recording.frame_t) > 10
    cap = cv2.VideoCapture(str(rec / doc["camera"]["video"]))
    assert cap.read()[0]
    from firmware_cpl.host import BoardLink

    with BoardLink(twin.ports["pred"]) as link:  # the program was stopped
        assert link.info()[0] == "idle"


def _running_trial(twin: TwinProcess, rec: Path, duration_s: float, *extra: str) -> subprocess.Popen[str]:
    """A `gapbench trial` of the standard pair on the twin, returned once its programs run."""
    twin.place({"pred": (60.0, 60.0, 0.0), "prey": (260.0, 220.0, 180.0)})
    proc = subprocess.Popen(
        gapbench_cmd()
        + ["trial", "--robot", f"pred={twin.ports['pred']}:{GENOMES['pred']}", "--robot",
           f"prey={twin.ports['prey']}:{GENOMES['prey']}", "--camera", twin.camera, "--lab", str(twin.lab),
           "--duration", f"{duration_s:g}", "--out", str(rec), *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    meta = rec / "recording.json"
    wait_for(lambda: meta.exists() and '"status": "running"' in meta.read_text(), 60, "the programs to start")
    return proc


def _killed_trial(twin: TwinProcess, rec: Path, run_s: float, *extra: str) -> None:
    """Start a 60 s contest trial on the twin and SIGKILL it `run_s` seconds after its programs started."""
    proc = _running_trial(twin, rec, 60.0, *extra)
    n0 = frames_recorded(rec)
    wait_for(lambda: frames_recorded(rec) >= n0 + run_s * 20, 10 * run_s + 30, f"{run_s:g} s of frames")
    proc.kill()
    proc.communicate(timeout=30)


def wait_for(cond, timeout_s: float, what: str) -> None:  # type: ignore[no-untyped-def]
    """Poll `cond` until it holds (the condition, not a guessed duration, is what a test waits on)."""
    deadline = time.monotonic() + timeout_s
    while not cond():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


def frames_recorded(rec: Path) -> int:
    f = rec / "frames.csv"
    return max(0, len(f.read_text().splitlines()) - 1) if f.exists() else 0


def _watched_states(twin: TwinProcess) -> dict[str, str]:
    """The boards' program states as the twin sees them (no host line: a watchdog stays silent)."""
    return {n: b["state"] for n, b in twin.state()["boards"].items()}


def _board_states(twin: TwinProcess) -> dict[str, str]:
    from firmware_cpl.host import BoardLink

    states = {}
    for name in ("pred", "prey"):
        with BoardLink(twin.ports[name]) as link:
            states[name] = link.info()[0]
    return states


def test_a_host_killed_mid_trial_leaves_a_recording_that_still_scores(twin: TwinProcess, tmp_path: Path) -> None:
    """SIGKILL (a crash, the OOM killer, a pulled plug) cannot be caught: what was written must
    already be readable. The video is Matroska written as it goes, the CSVs are line-buffered and
    recording.json has the programs' start time from the moment they start. The boards' watchdog
    stops the robots by itself once the host's pings end."""
    rec = tmp_path / "rec"
    _killed_trial(twin, rec, 6.0)
    # the trial's 2 s watchdog runs out by itself (watched through the twin: no host line to the boards)
    wait_for(lambda: _watched_states(twin) == {"pred": "idle", "prey": "idle"}, 30, "the watchdogs to stop the boards")
    assert _board_states(twin) == {"pred": "idle", "prey": "idle"}
    doc = json.loads((rec / "recording.json").read_text())
    assert doc["trial"]["status"] == "running" and isinstance(doc["trial"]["run_t"], float)
    recording = read_recording(rec)
    cap = cv2.VideoCapture(str(recording.video))
    frames = 0
    while cap.read()[0]:
        frames += 1
    assert frames >= 3 * 20 and len(recording.frame_t) >= 3 * 20  # an MP4 would have no readable frame
    s = run("score", str(rec), "--sim-trials", "2")
    assert s.returncode == 0, s.stderr
    summary = json.loads(s.stdout.splitlines()[-1])
    assert summary["real"]["status"] == "running" and "ended early" in s.stderr
    seconds = summary["real"]["seconds"]
    assert 3.0 <= seconds <= 9.0 or summary["real"]["caught"]
    # the simulations cover the recorded span, not the 60 s asked for: a prey earns at most
    # 0.21 a second (alive, fleeing, moving)
    assert max(summary["sim"]["fitness"]["prey"]["all"]) <= 0.21 * (seconds + 0.5)
    # without the watchdog the programs run on after the host died, until somebody stops them
    _killed_trial(twin, tmp_path / "rec-nowatchdog", 1.0, "--watchdog", "0")
    t_kill = time.monotonic()
    while time.monotonic() < t_kill + 3.0:  # longer than the 2 s a watchdog would have allowed
        assert _watched_states(twin) == {"pred": "running", "prey": "running"}
        time.sleep(0.1)
    assert _board_states(twin) == {"pred": "running", "prey": "running"}
    for name in ("pred", "prey"):
        assert run("stop", twin.ports[name]).returncode == 0
    assert _board_states(twin) == {"pred": "idle", "prey": "idle"}


def test_a_host_frozen_through_the_end_of_a_run_fails_the_timing_gates(twin: TwinProcess, tmp_path: Path) -> None:
    """A host that stops (SIGSTOP: a suspended laptop, a swap storm) from 1 s into a 4 s run until
    after its end. Truth: the boards' watchdog, watched through the twin, stops the robots while
    the host is frozen, and no frame can be recorded while it is, so the run is unseen from about
    1 s to its end. That gap lies at the end of the run, where intervals between the frames inside
    the run never show it; the trial must warn, and `score` must refuse the recording."""
    rec = tmp_path / "rec"
    meta = rec / "recording.json"
    proc = _running_trial(twin, rec, 4.0)
    n0 = frames_recorded(rec)
    wait_for(lambda: frames_recorded(rec) >= n0 + 20, 30, "1 s of frames")
    proc.send_signal(signal.SIGSTOP)
    try:
        frozen = time.monotonic()
        wait_for(lambda: _watched_states(twin) == {"pred": "idle", "prey": "idle"}, 30, "the watchdogs")
        time.sleep(max(0.0, frozen + 5.0 - time.monotonic()))  # past the run's end
    finally:
        proc.send_signal(signal.SIGCONT)
    out, err = proc.communicate(timeout=120)
    doc = json.loads(meta.read_text())
    trial = doc["trial"]
    assert trial["stop_t"] - trial["run_t"] >= 5.0
    gap = trial["timing"]["camera"]["max_gap_s"]
    assert gap >= 3.5 and trial["timing"]["problems"], trial["timing"]
    assert "warning: poor timing: camera max frame gap" in out + err
    s = run("score", str(rec))
    assert s.returncode == 1 and "field trial.timing" in s.stderr and "Traceback" not in s.stderr
    assert len(s.stderr.strip().splitlines()) == 1, s.stderr


def test_a_dead_camera_is_one_line_and_still_a_readable_recording(twin: TwinProcess, tmp_path: Path) -> None:
    rec = tmp_path / "rec"
    r = run(
        "trial",
        "--robot",
        f"pred={twin.ports['pred']}",
        "--camera",
        "http://127.0.0.1:9/none.mjpg",
        "--lab",
        str(twin.lab),
        "--duration",
        "2",
        "--out",
        str(rec),
    )
    assert r.returncode == 1
    err = r.stderr.strip().splitlines()[-1]
    assert "camera http://127.0.0.1:9/none.mjpg" in err and "Traceback" not in r.stderr
    doc = json.loads((rec / "recording.json").read_text())
    assert doc["trial"]["status"] == "failed" and doc["trial"]["notes"]
    read_recording(rec)  # readable, with nothing in it


@pytest.mark.parametrize(
    "args,needle",
    [
        (["trial", "--robot", "pred", "--camera", "0", "--lab", "LAB", "--out", "x"], "expected NAME=PORT_URL"),
        (
            ["trial", "--robot", "pred=loop://", "--camera", "0", "--lab", "nolab.toml", "--out", "x"],
            "nolab.toml: no such file",
        ),
        (
            ["trial", "--robot", "pred=loop://", "--camera", "0", "--lab", "LAB", "--arena", "3", "--out", "x"],
            "--arena",
        ),
        (
            ["trial", "--robot", "pred=loop://", "--camera", "0", "--lab", "LAB", "--watchdog", "-1", "--out", "x"],
            "--watchdog",
        ),
        (["score", "nodir"], "nodir: not a recording directory"),
        (["score", "nodir", "--config", "nosuch.toml"], "nosuch.toml: no such file or preset"),
        (["score", "nodir", "--config", "."], "no run store"),
        (["twin", "up", "--reality", "nosuch.json"], "nosuch.json: cannot read file"),
        (["twin", "up", "--start", "ghost=1,2,3"], "--start: no robot named 'ghost'"),
    ],
)
def test_bad_arguments_are_one_line_errors(twin: TwinProcess, tmp_path: Path, args: list[str], needle: str) -> None:
    args = [str(twin.lab) if a == "LAB" else a for a in args]
    r = subprocess.run(gapbench_cmd() + args, capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert r.returncode != 0
    assert needle in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
