"""`make test`'s two lanes (tests/lanes.py): the tests marked `cpu` run in a second pytest process
beside the rest, at the lowest priority; a failure in either lane fails the suite, and a killed
runner leaves neither lane running.

Truth: the kernel. Each test of a small suite written here records, from inside its own process,
its pid, its scheduling policy (`os.sched_getscheduler`) and its nice value, and the wall-clock
span it was running; the lanes are told apart by those and not by anything the runner prints."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from tests.conftest import process_alive
from tests.lanes import combined_status, lowest_priority, split_marker

ROOT = Path(__file__).resolve().parents[1]

SUITE = '''
import json, os, time
from pathlib import Path
import pytest

def _record(name):
    t0 = time.time()
    time.sleep(1.5)
    Path(os.environ["LANES_OUT"], name + ".json").write_text(json.dumps({
        "pid": os.getpid(), "policy": os.sched_getscheduler(0), "nice": os.nice(0),
        "span": [t0, time.time()]}))

@pytest.mark.cpu
def test_computes():
    _record("cpu")

def test_in_real_time():
    _record("front")

@pytest.mark.slow
def test_long():
    _record("slow")

def _hold():
    if os.environ.get("LANES_HOLD") == "1":  # the kill test: say who we are, then wait
        Path(os.environ["LANES_OUT"], "held-%d.json" % os.getpid()).write_text(str(os.getpid()))
        time.sleep(120)

@pytest.mark.cpu
def test_holds_in_the_background():
    _hold()

def test_holds_in_front():
    _hold()

@pytest.mark.cpu
def test_may_fail():
    assert os.environ.get("LANES_FAIL") != "1", "the background lane's failure"
'''

INI = """[pytest]
markers =
    slow: long
    cpu: computes only
addopts = -m 'not slow' -p no:cacheprovider
"""


def _starved() -> bool:
    """Whether a process at the lanes' lowest priority cannot start Python within 3 s (30 ms on
    an idle host), or takes more than five times as long as one at this priority: every core is
    taken by processes above SCHED_IDLE (`make test-load`'s spinners, or any job at normal
    priority, even nice 19), which leave the background lane only a sliver of CPU."""
    t0 = time.monotonic()
    subprocess.run([sys.executable, "-c", "pass"], check=True)
    normal = time.monotonic() - t0
    t0 = time.monotonic()
    p = subprocess.Popen([sys.executable, "-c", "pass"], preexec_fn=lowest_priority)
    try:
        p.wait(timeout=3.0)
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait()
        return True
    return time.monotonic() - t0 > 5 * normal + 0.1


STARVED = ("no idle CPU on this host: a process at SCHED_IDLE did not start Python within 3 s, or took over "
           "five times as long as one at normal priority")


@pytest.fixture
def idle_cpu() -> None:
    """The background lane runs only on CPU time nothing else wants (SCHED_IDLE). On a host whose
    cores are all taken at normal priority (`make test-load`'s two spinners) it waits, as it
    should, and these tests could not end: they are skipped, before and whenever they wait too
    long, when a process at that priority cannot start Python within 3 s."""
    if _starved():
        pytest.skip(STARVED)


def _suite(tmp_path: Path, fail: bool = False, hold: bool = False) -> tuple[Path, Path, dict[str, str]]:
    suite = tmp_path / "suite"
    out = tmp_path / "out"
    suite.mkdir(exist_ok=True)
    out.mkdir(exist_ok=True)
    for f in out.iterdir():
        f.unlink()
    (suite / "pytest.ini").write_text(INI)
    (suite / "test_small.py").write_text(textwrap.dedent(SUITE))
    env = dict(os.environ, LANES_OUT=str(out), LANES_FAIL="1" if fail else "0", LANES_HOLD="1" if hold else "0",
               PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return suite, out, env


def _run(tmp_path: Path, *args: str, fail: bool = False) -> tuple[subprocess.CompletedProcess[str], dict[str, dict]]:
    suite, out, env = _suite(tmp_path, fail)
    try:
        r = subprocess.run([sys.executable, "-m", "tests.lanes", *args], cwd=suite, env=env,
                           capture_output=True, text=True, timeout=300)
    except subprocess.TimeoutExpired:
        if _starved():
            pytest.skip(STARVED)
        raise
    return r, {f.stem: json.loads(f.read_text()) for f in out.iterdir()}


def _busy() -> str | None:
    """Why the host had no idle CPU, or None: starved now, or every core taken on average over the
    last minute (a host whose load comes and goes, e.g. a real-time trial beside the suite, can
    hold the background lane back for a few seconds and be idle again when `_starved` looks)."""
    if _starved():
        return STARVED
    load = os.getloadavg()[0]
    if load >= (os.cpu_count() or 1):
        return f"no idle CPU on this host: load average {load:.1f} over the last minute on {os.cpu_count()} cores"
    return None


def _overlap(seen: dict[str, dict]) -> bool:
    cpu, front = seen["cpu"], seen["front"]
    return min(cpu["span"][1], front["span"][1]) > max(cpu["span"][0], front["span"][0])


def test_the_cpu_tests_run_beside_the_rest_at_the_lowest_priority(tmp_path: Path, idle_cpu: None) -> None:
    r, seen = _run(tmp_path, "--", "-q")
    for _ in range(2):  # held back by a moment's load: look again before judging
        if r.returncode != 0 or set(seen) != {"cpu", "front"} or _overlap(seen):
            break
        r, seen = _run(tmp_path, "--", "-q")
    assert r.returncode == 0, r.stdout + r.stderr
    assert set(seen) == {"cpu", "front"}  # `slow` stays deselected in both lanes
    cpu, front = seen["cpu"], seen["front"]
    assert cpu["pid"] != front["pid"]
    assert cpu["nice"] == 19 and cpu["policy"] == os.SCHED_IDLE
    assert front["policy"] == os.sched_getscheduler(0) and front["nice"] == os.nice(0)
    # side by side: the two spans overlap (each test sleeps 1.5 s), unless the background lane was
    # held back by a host with no idle CPU, as it is meant to be
    overlap = _overlap(seen)
    busy = None if overlap else _busy()
    if busy:
        pytest.skip(busy)
    assert overlap
    # the front lane's output streams first (its 2 tests); the background lane's (3 tests) after it
    front_out, back_out = r.stdout.split("the computation lane")
    assert "2 passed" in front_out and "3 passed" not in front_out and "3 passed" in back_out


def test_a_failure_in_the_background_lane_fails_the_suite_and_is_shown(tmp_path: Path, idle_cpu: None) -> None:
    r, seen = _run(tmp_path, "--", "-q", fail=True)
    assert r.returncode == 1 and set(seen) == {"cpu", "front"}
    assert "the background lane's failure" in r.stdout


def test_a_marker_expression_is_kept_in_both_lanes_and_serial_runs_one_process(tmp_path: Path, idle_cpu: None) -> None:
    r, seen = _run(tmp_path, "--", "-q", "-m", "slow or cpu")
    assert r.returncode == 0 and set(seen) == {"cpu", "slow"}, r.stdout
    assert seen["slow"]["nice"] == os.nice(0) and seen["cpu"]["nice"] == 19
    r, seen = _run(tmp_path, "--serial", "--", "-q")
    assert r.returncode == 0 and set(seen) == {"cpu", "front"}
    assert seen["cpu"]["pid"] == seen["front"]["pid"] and seen["cpu"]["nice"] == os.nice(0)


def test_the_exit_status_and_marker_parsing() -> None:
    assert combined_status([0, 0]) == 0 and combined_status([0, 5]) == 0 and combined_status([5, 5]) == 5
    assert combined_status([0, 1]) == 1 and combined_status([2, 1]) == 2
    assert split_marker(["-q", "-m", "slow", "x.py"]) == ("slow", ["-q", "x.py"])
    assert split_marker(["-mslow"]) == ("slow", []) and split_marker([]) == ("not slow", [])


def test_a_killed_runner_leaves_no_lane_running(tmp_path: Path, idle_cpu: None) -> None:
    """SIGKILL to the runner (a CI timeout, a closed terminal): both lanes' pytest processes end
    with it. Truth: /proc, for the pids the lanes' own tests wrote."""
    suite, out, env = _suite(tmp_path, hold=True)
    proc = subprocess.Popen([sys.executable, "-m", "tests.lanes", "--", "-q"], cwd=suite, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while len(list(out.glob("held-*.json"))) < 2 and time.monotonic() < deadline:
            time.sleep(0.2)
        pids = [int(f.read_text()) for f in out.glob("held-*.json")]
        if len(pids) < 2 and _starved():
            pytest.skip(STARVED)
        assert len(pids) == 2 and all(process_alive(p) for p in pids)
    finally:
        proc.kill()
        proc.wait()
    deadline = time.monotonic() + 10
    while any(process_alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(process_alive(p) for p in pids), pids
