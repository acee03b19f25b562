"""compile / cpl check / cpl run as a user runs them."""

from __future__ import annotations

import subprocess

import pytest

from ..conftest import DATA, appendix_b_path, gapbench_cmd

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)


def run(*args):
    return subprocess.run(gapbench_cmd() + list(args), capture_output=True, text=True, timeout=120)


def test_compile_check_run(tmp_path):
    prog = tmp_path / "p.cpl"
    r = run("compile", str(DATA / "example-predator.xml"), "--out", str(prog))
    assert r.returncode == 0, r.stderr
    r = run("cpl", "check", str(prog))
    assert r.returncode == 0 and "ok" in r.stdout
    r = run("cpl", "run", str(prog), "--ir", "200,0,0,35", "--brush", "0,1,0,0", "--hall", "0")
    assert r.returncode == 0
    assert r.stdout.strip().startswith("left=") and " right=" in r.stdout


def test_appendix_b_runs_from_the_cli():
    r = run("cpl", "run", str(appendix_b_path()), "--ir", "200,0,0,35", "--brush", "0,1,0,0")
    assert r.returncode == 0, r.stderr
    words = dict(kv.split("=") for kv in r.stdout.split())
    assert set(words) == {"left", "right"}


def test_errors_are_one_line_with_file_line_col(tmp_path):
    bad = tmp_path / "bad.cpl"
    bad.write_text(appendix_b_path().read_text().replace("motor1 stop", "motor1 halt"))
    r = run("cpl", "check", str(bad))
    assert r.returncode == 1
    line = r.stderr.strip()
    assert "\n" not in line and f"{bad}:" in line and "unknown word 'halt'" in line
    r = run("compile", str(DATA / "example-predator.xml"), "--out", str(tmp_path / "x.cpl"), "--int-bits", "16")
    assert r.returncode == 1 and "16-bit range" in r.stderr and not (tmp_path / "x.cpl").exists()
    r = run("cpl", "run", str(appendix_b_path()), "--ir", "300,0,0,0")
    assert r.returncode == 1 and "outside 0..255" in r.stderr
    r = run("compile", str(DATA / "example-predator.xml"), "--out", str(tmp_path / "x.cpl"), "--ir", "cubic")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    r = run("cpl", "check", str(tmp_path / "none.cpl"))
    assert r.returncode == 1 and "no such file" in r.stderr
