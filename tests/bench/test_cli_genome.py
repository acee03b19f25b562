"""The genome commands as a user runs them: real subprocesses, exit codes, one-line errors."""

from __future__ import annotations

import subprocess

import pytest
from lxml import etree

from sim.genome import read_genome

from ..conftest import DATA, gapbench_cmd

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)


def run(*args, cwd=None):
    return subprocess.run(gapbench_cmd() + list(args), capture_output=True, text=True, cwd=cwd, timeout=120)


def test_random_validate_mirror_guide(tmp_path):
    r = run("random", "--species", "prey", "--seed", "5", "--out", str(tmp_path / "g.xml"))
    assert r.returncode == 0, r.stderr
    r = run("validate", str(tmp_path / "g.xml"), str(DATA / "example-predator.xml"))
    assert r.returncode == 0 and "valid genotype (prey)" in r.stdout
    r = run("mirror", str(tmp_path / "g.xml"), "--out", str(tmp_path / "m.xml"))
    assert r.returncode == 0
    assert read_genome(tmp_path / "m.xml").is_phenotype
    r = run("guide", str(tmp_path / "g.xml"), "--out", str(tmp_path / "guide"))
    assert r.returncode == 0, r.stderr
    pngs = sorted(p.name for p in (tmp_path / "guide").glob("level-*.png"))
    assert pngs and (tmp_path / "guide" / "guide.md").read_text().count("brick") > 5
    assert all((tmp_path / "guide" / n).stat().st_size > 10_000 for n in pngs)


def test_same_seed_same_file(tmp_path):
    for name in ("a.xml", "b.xml"):
        assert run("random", "--species", "predator", "--seed", "42", "--out", str(tmp_path / name)).returncode == 0
    assert (tmp_path / "a.xml").read_bytes() == (tmp_path / "b.xml").read_bytes()


def test_validate_prints_one_line_per_problem_and_exits_1(tmp_path):
    root = etree.parse(str(DATA / "example-predator.xml")).getroot()
    root.find("Chassis/ChassisConnection").set("column", "20")
    root.find("Controller/Hidden").set("threshold", "9")
    bad = tmp_path / "bad.xml"
    bad.write_bytes(etree.tostring(root))
    r = run("validate", str(bad), str(DATA / "example-predator.xml"))
    assert r.returncode == 1
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 2
    assert "ChassisConnection[1]: attribute column='20'" in lines[0]
    assert "Hidden[1]: attribute threshold='9'" in lines[1]
    assert "Traceback" not in r.stderr


def test_bad_arguments_and_paths_are_one_line_errors(tmp_path):
    r = run("random", "--species", "wolf", "--seed", "1", "--out", str(tmp_path / "x.xml"))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    r = run("random", "--species", "prey", "--seed", "-3", "--out", str(tmp_path / "x.xml"))
    assert r.returncode == 2 and "--seed" in r.stderr
    r = run("random", "--species", "prey", "--seed", "1", "--out", str(tmp_path / "no" / "x.xml"))
    assert r.returncode == 1 and "does not exist" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    r = run("mirror", str(tmp_path / "missing.xml"), "--out", str(tmp_path / "m.xml"))
    assert r.returncode == 1 and "missing.xml" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "m.xml").exists()


def test_help_everywhere():
    for cmd in ("validate", "random", "mirror", "guide", "demo"):
        r = run(cmd, "--help")
        assert r.returncode == 0 and "usage" in r.stdout
