"""`benchmarks/cross_play_virtual.py` refuses what it cannot play in one line with exit code 2.
Truth: the script's contract in its docstring (a demo plan of the independent world, champions
for the round asked)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "benchmarks" / "cross_play_virtual.py"


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True, timeout=120)


def test_refuses_a_folder_without_a_plan_an_engine_world_and_a_missing_round(tmp_path):
    r = _run(str(tmp_path))
    assert r.returncode == 2 and "demo-plan.json: not a demo plan" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    plan = {"format": "gapbench.demo-plan/1", "reality": "thesis-like", "quick": True, "seed": 1,
            "plan": {"reality_model": "engine", "trial_seconds": 12.0}}
    (tmp_path / "demo-plan.json").write_text(json.dumps(plan))
    r = _run(str(tmp_path))
    assert r.returncode == 2 and "field plan.reality_model is 'engine'" in r.stderr
    plan["plan"]["reality_model"] = "independent"
    (tmp_path / "demo-plan.json").write_text(json.dumps(plan))
    r = _run(str(tmp_path), "--round", "2")
    assert r.returncode == 2 and "fitted-round2-predator.xml: no such champion (--round 2)" in r.stderr
    r = _run(str(tmp_path), "--seeds", "0")
    assert r.returncode == 2 and "must be at least 1" in r.stderr
