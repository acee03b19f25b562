"""`make test`'s two lanes (tests/lanes.py): the tests marked `cpu` run in a second pytest process
beside the rest, at the lowest priority, and a failure in either lane fails the suite.

Truth: the kernel. Each test of a small suite written here records, from inside its own process,
its pid, its scheduling policy (`os.sched_getscheduler`) and its nice value, and the wall-clock
span it was running; the lanes are told apart by those and not by anything the runner prints."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

from tests.lanes import combined_status, split_marker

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


def _run(tmp_path: Path, *args: str, fail: bool = False) -> tuple[subprocess.CompletedProcess[str], dict[str, dict]]:
    suite = tmp_path / "suite"
    out = tmp_path / "out"
    suite.mkdir(exist_ok=True)
    out.mkdir(exist_ok=True)
    for f in out.iterdir():
        f.unlink()
    (suite / "pytest.ini").write_text(INI)
    (suite / "test_small.py").write_text(textwrap.dedent(SUITE))
    env = dict(os.environ, LANES_OUT=str(out), LANES_FAIL="1" if fail else "0",
               PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run([sys.executable, "-m", "tests.lanes", *args], cwd=suite, env=env,
                       capture_output=True, text=True, timeout=300)
    return r, {f.stem: json.loads(f.read_text()) for f in out.iterdir()}


def test_the_cpu_tests_run_beside_the_rest_at_the_lowest_priority(tmp_path: Path) -> None:
    r, seen = _run(tmp_path, "--", "-q")
    assert r.returncode == 0, r.stdout + r.stderr
    assert set(seen) == {"cpu", "front"}  # `slow` stays deselected in both lanes
    cpu, front = seen["cpu"], seen["front"]
    assert cpu["pid"] != front["pid"]
    assert cpu["nice"] == 19 and cpu["policy"] == os.SCHED_IDLE
    assert front["policy"] == os.sched_getscheduler(0) and front["nice"] == os.nice(0)
    # side by side: the two spans overlap (each test sleeps 1.5 s)
    assert min(cpu["span"][1], front["span"][1]) > max(cpu["span"][0], front["span"][0])
    assert "the computation lane" in r.stdout and "2 passed" not in r.stdout.split("the computation lane")[0]


def test_a_failure_in_the_background_lane_fails_the_suite_and_is_shown(tmp_path: Path) -> None:
    r, seen = _run(tmp_path, "--", "-q", fail=True)
    assert r.returncode == 1 and set(seen) == {"cpu", "front"}
    assert "the background lane's failure" in r.stdout


def test_a_marker_expression_is_kept_in_both_lanes_and_serial_runs_one_process(tmp_path: Path) -> None:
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
