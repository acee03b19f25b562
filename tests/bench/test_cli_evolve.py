"""evolve and runs show / best / replay / plot from the command line."""

from __future__ import annotations

import json
import subprocess

import pytest

from ..conftest import gapbench_cmd

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)


def run(*args):
    return subprocess.run(gapbench_cmd() + list(args), capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("evo")
    cfg = d / "exp.toml"
    cfg.write_text("[evolve]\npopulation = 4\ngenerations = 3\nseed = 2\n[contest]\nsteps = 60\n")
    r = run("evolve", "--config", str(cfg), "--out", str(d / "run"), "--workers", "1")
    assert r.returncode == 0, r.stderr
    assert "gen 3/3" in r.stderr and "contests/s" in r.stderr and "ETA" in r.stderr  # the progress bar
    return d / "run"


def test_runs_show_json_gives_fitness_and_hashes_per_generation(run_dir):
    r = run("runs", "show", str(run_dir), "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert [g["gen"] for g in doc["generations"]] == [0, 1, 2]
    g = doc["generations"][1]
    assert set(g["best"]) == set(g["mean"]) == {"predator", "prey"}
    assert len(g["hashes"]["predator"]) == 4 and len(g["hashes"]["prey"]) == 4
    assert "timing" in doc and not any("time" in k for k in g)  # wall-clock only under timing
    text = run("runs", "show", str(run_dir))
    assert text.returncode == 0 and "pred best" in text.stdout


def test_best_and_replay(run_dir, tmp_path):
    out = tmp_path / "best.xml"
    r = run("runs", "best", str(run_dir), "--species", "prey", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert run("validate", str(out)).returncode == 0
    r = run("runs", "replay", str(run_dir), "--generation", "2", "--pair", "1", "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["identical"] is True and doc["pair"] == 1
    r = run("runs", "replay", str(run_dir), "--generation", "2", "--pair", "9")
    assert r.returncode == 1 and "--pair 9" in r.stderr and "0..3" in r.stderr


def test_plot_writes_curves_ciao_and_master_tournament(run_dir, tmp_path):
    r = run("runs", "plot", str(run_dir), "--out", str(tmp_path), "--points", "2", "--workers", "1")
    assert r.returncode == 0, r.stderr
    for name in ("fitness.png", "ciao.png", "master.png"):
        assert (tmp_path / name).stat().st_size > 1000


def test_resume_of_a_finished_run_says_so_and_extends_on_request(run_dir):
    r = run("evolve", "--out", str(run_dir), "--resume", "--workers", "1", "--quiet")
    assert r.returncode == 0 and "already done" in r.stdout
    r = run("evolve", "--out", str(run_dir), "--resume", "--generations", "4", "--workers", "1", "--quiet")
    assert r.returncode == 0 and "generations 3..3 done" in r.stdout


@pytest.mark.parametrize("args, needle", [
    (["evolve", "--out", "x"], "--config"),
    (["evolve", "--config", "no-such-preset", "--out", "x"], "presets: thesis-exp1, thesis-exp2"),
    (["evolve", "--config", "thesis-exp2", "--out", "x", "--population", "1"], "--population"),
    (["evolve", "--out", "nowhere", "--resume"], "no run store"),
    (["evolve", "--config", "thesis-exp2", "--out", "x", "--executor", "slurm"], "--executor"),
    (["runs", "show", "nowhere"], "no run store"),
])
def test_bad_arguments_are_one_line_errors(args, needle, tmp_path):
    r = subprocess.run(gapbench_cmd() + args, capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert r.returncode != 0 and needle in r.stderr
    assert r.stderr.strip().count("\n") == 0 and "Traceback" not in r.stderr


def test_resume_accepts_the_original_options_and_refuses_new_ones(run_dir):
    """Truth: the options the run was started with (the fixture's config file and seed)."""
    cfg = run_dir.parent / "exp.toml"
    r = run("evolve", "--config", str(cfg), "--seed", "2", "--population", "4", "--out", str(run_dir), "--resume",
            "--workers", "1", "--quiet")
    assert r.returncode == 0, r.stderr
    r = run("evolve", "--out", str(run_dir), "--resume", "--seed", "3")
    assert r.returncode == 1 and "--seed 3 differs from the run's stored seed = 2" in r.stderr
    other = run_dir.parent / "other.toml"
    other.write_text("[evolve]\npopulation = 4\ngenerations = 3\nseed = 2\n[contest]\nsteps = 80\n")
    r = run("evolve", "--config", str(other), "--out", str(run_dir), "--resume")
    assert r.returncode == 1 and "in field contest.steps" in r.stderr and r.stderr.count("\n") == 1


def test_evolve_from_starts_with_the_last_population_of_another_run(run_dir, tmp_path):
    """`evolve --from` (the refinement loop's next round): the new run's generation 0 is the old
    run's last generation, genome for genome (their hashes), with the old run's configuration;
    --from with --resume, or a population of another size, is a one-line error."""
    nxt = tmp_path / "next"
    r = run("evolve", "--from", str(run_dir), "--out", str(nxt), "--generations", "1", "--workers", "1", "--quiet")
    assert r.returncode == 0, r.stderr
    old = json.loads(run("runs", "show", str(run_dir), "--json", "--all").stdout)
    new = json.loads(run("runs", "show", str(nxt), "--json", "--all").stdout)
    last = old["generations"][-1]
    first = new["generations"][0]
    for species in ("predator", "prey"):
        assert first["hashes"][species] == last["hashes"][species]
    r = run("evolve", "--from", str(run_dir), "--out", str(nxt), "--resume")
    assert r.returncode != 0 and len(r.stderr.strip().splitlines()) == 1 and "--from" in r.stderr
    r = run("evolve", "--from", str(run_dir), "--out", str(tmp_path / "n2"), "--population", "6")
    assert r.returncode != 0 and len(r.stderr.strip().splitlines()) == 1 and "--population" in r.stderr


def test_score_takes_the_contest_set_up_a_run_was_evolved_with(run_dir, tmp_path):
    """`gapbench score --config RUN_DIR` simulates with the contest set-up the evolution run
    stored. Truth: the experiment file the run was started with (`steps = 60`), and a file or a
    preset read the way `evolve --config` reads them; a directory holding no run is refused."""
    from bench.commands.common import contest_config
    from bench.errors import GapbenchError
    from sim.config import ContestConfig
    from sim.evolve.config import read_evolve_config

    assert contest_config(str(run_dir)) == ContestConfig(steps=60)
    f = tmp_path / "walls.toml"
    f.write_text("[contest]\ndrive_kv_turn = [4, 40]\n")
    assert contest_config(str(f)).drive_kv_turn == (4.0, 40.0)
    assert contest_config("thesis-exp1") == read_evolve_config("thesis-exp1").contest
    with pytest.raises(GapbenchError, match="no run store"):
        contest_config(str(tmp_path))
