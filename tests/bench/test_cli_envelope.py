"""envelope preset / show from the command line."""

from __future__ import annotations

import json
import subprocess

import pytest

from ..conftest import gapbench_cmd

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)


def run(*args):
    return subprocess.run(gapbench_cmd() + list(args), capture_output=True, text=True, timeout=60)


def test_preset_and_show(tmp_path):
    r = run("envelope", "preset", "thesis", "--out", str(tmp_path / "e.json"))
    assert r.returncode == 0
    assert json.loads((tmp_path / "e.json").read_text())["format"] == "gapbench.envelope/1"
    r = run("envelope", "show", str(tmp_path / "e.json"))
    assert r.returncode == 0 and "fastforward" in r.stdout and "legacy preset" in r.stdout


def test_bad_envelope_is_a_one_line_error(tmp_path):
    bad = tmp_path / "bad.json"
    r = run("envelope", "preset", "perfect", "--out", str(tmp_path / "p.json"))
    assert r.returncode == 0, r.stderr
    doc = json.loads((tmp_path / "p.json").read_text())
    doc["brush"]["p_miss"]["high"] = 2
    bad.write_text(json.dumps(doc))
    r = run("envelope", "show", str(bad))
    assert r.returncode == 1
    assert r.stderr.strip().count("\n") == 0 and "brush.p_miss" in r.stderr and str(bad) in r.stderr


def test_show_lists_the_extensions_and_a_lone_refresh_is_one_line(tmp_path):
    run("envelope", "preset", "thesis", "--out", str(tmp_path / "e.json"))
    doc = json.loads((tmp_path / "e.json").read_text())
    doc["actuation_time_constant_s"] = {"estimate": 0.04, "low": 0.04, "high": 0.04}
    doc["ir"]["delay_s"] = {"estimate": 0.15, "low": 0.14, "high": 0.16}
    doc["ir"]["refresh_s"] = {"estimate": 0.1, "low": 0.1, "high": 0.1}
    doc["ir"]["robot_factor"] = {"estimate": 0.9, "low": 0.8, "high": 1.0}
    doc["ir"]["robot_response"] = [{"distance_cm": 20, "estimate": 101, "low": 90, "high": 110}]
    doc["ir"]["robot_max_range_cm"] = {"estimate": 50, "low": 48, "high": 52}
    doc["ir"]["incidence_exponent"] = {"estimate": 1.0, "low": 0.9, "high": 1.1}
    doc["ir"]["beam_half_angle_deg"] = {"estimate": 0.0, "low": 0.0, "high": 0.0}
    (tmp_path / "x.json").write_text(json.dumps(doc))
    r = run("envelope", "show", str(tmp_path / "x.json"))
    assert r.returncode == 0, r.stderr
    assert "actuation lag tau (s)    0.04" in r.stdout and "IR delay (s)             0.15  [0.14, 0.16]" in r.stdout
    assert "IR refresh (s)           0.1" in r.stdout and "IR robot factor          0.9  [0.8, 1]" in r.stdout
    assert "IR robot max range (cm)  50  [48, 52]" in r.stdout and "101  [90, 110]" in r.stdout
    assert "IR incidence exponent    1  [0.9, 1.1]" in r.stdout
    assert "IR beam half-angle (deg) 0  (the cone's rays; 0: the axis alone)" in r.stdout
    del doc["ir"]["delay_s"]
    (tmp_path / "y.json").write_text(json.dumps(doc))
    r = run("envelope", "show", str(tmp_path / "y.json"))
    assert r.returncode == 1 and r.stderr.strip().count("\n") == 0
    assert "field ir.delay_s is missing (it comes with ir.refresh_s)" in r.stderr and "y.json" in r.stderr
