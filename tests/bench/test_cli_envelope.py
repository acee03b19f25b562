"""envelope preset / show from the command line."""

from __future__ import annotations

import json
import subprocess

from ..conftest import gapbench_cmd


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
    doc = json.loads(run("envelope", "preset", "perfect", "--out", str(tmp_path / "p.json")) and
                     (tmp_path / "p.json").read_text())
    doc["brush"]["p_miss"]["high"] = 2
    bad.write_text(json.dumps(doc))
    r = run("envelope", "show", str(bad))
    assert r.returncode == 1
    assert r.stderr.strip().count("\n") == 0 and "brush.p_miss" in r.stderr and str(bad) in r.stderr
