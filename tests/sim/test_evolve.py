"""The GA's pieces, the run store, reproducibility across workers, and resuming after kill -9."""

from __future__ import annotations

import dataclasses
import os
import random
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from sim.config import ConfigError, ContestConfig
from sim.envelope import thesis_preset
from sim.evolve import ga
from sim.evolve.config import EvolveConfig, evolve_config_from_dict, presets, read_evolve_config
from sim.evolve.ga import Ref, breed, contest_seed, fitness_of, pairings, roulette
from sim.evolve.run import evolve
from sim.evolve.store import RunStore, StoreError
from sim.genome.generate import random_genome
from tests.conftest import gapbench_cmd

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)

TINY = EvolveConfig(population=4, generations=3, seed=5, contest=ContestConfig(steps=40))


# --- selection and pairing --------------------------------------------------------------------------
def test_roulette_draws_in_proportion_to_fitness() -> None:
    rng = np.random.default_rng(0)
    counts = np.bincount(roulette([1.0, 2.0, 3.0, 4.0], 40000, rng), minlength=4) / 40000
    assert np.allclose(counts, [0.1, 0.2, 0.3, 0.4], atol=0.01)


def test_roulette_all_zero_is_uniform_and_a_single_winner_always_wins() -> None:
    rng = np.random.default_rng(1)
    counts = np.bincount(roulette([0.0] * 5, 50000, rng), minlength=5) / 50000
    assert np.allclose(counts, 0.2, atol=0.01)
    assert set(roulette([0.0, 0.0, 3.0, 0.0], 1000, rng).tolist()) == {2}
    assert set(roulette([-1.0, 2.0], 1000, rng).tolist()) == {1}  # negative counts as zero


def test_random_pairing_meets_everyone_once_per_round() -> None:
    cfg = dataclasses.replace(TINY, population=10, contests_per_individual=3)
    pairs = pairings(cfg, 0, np.random.default_rng(2), None, [])
    assert len(pairs) == 30 and [p.k for p in pairs] == list(range(30))
    for r in range(3):
        block = pairs[10 * r:10 * (r + 1)]
        assert sorted(p.pred.idx for p in block) == list(range(10))
        assert sorted(p.prey.idx for p in block) == list(range(10))


def test_last_elite_and_hall_of_fame_pairings() -> None:
    cfg = dataclasses.replace(TINY, population=3, pairing="last-elite")
    pairs = pairings(cfg, 4, np.random.default_rng(3), (2, 1), [])
    assert [(p.pred, p.prey, p.counts_for) for p in pairs[:3]] == [
        (Ref(4, "predator", i), Ref(3, "prey", 1), ("predator",)) for i in range(3)]
    assert all(p.pred == Ref(3, "predator", 2) and p.counts_for == ("prey",) for p in pairs[3:])
    hof = [(Ref(g, "predator", g % 3), Ref(g, "prey", (g + 1) % 3)) for g in range(4)]
    cfg = dataclasses.replace(cfg, pairing="hall-of-fame", hall_of_fame_size=2)
    pairs = pairings(cfg, 4, np.random.default_rng(3), None, hof)
    assert {p.prey.gen for p in pairs[:3]} <= {2, 3} and {p.pred.gen for p in pairs[3:]} <= {2, 3}
    assert pairings(cfg, 0, np.random.default_rng(3), None, [])[0].counts_for == ("predator", "prey")


def test_fitness_is_the_mean_over_counted_contests() -> None:
    cfg = dataclasses.replace(TINY, population=2, contests_per_individual=2)
    pairs = pairings(cfg, 0, np.random.default_rng(4), None, [])
    outcomes = [(float(p.k), 10.0 + p.k) for p in pairs]
    fit = fitness_of(pairs, outcomes, 0, 2)
    for i in range(2):
        ks = [p.k for p in pairs if p.pred.idx == i]
        assert fit["predator"][i] == pytest.approx(np.mean(ks))


def test_contest_seeds_depend_on_run_generation_and_contest_only() -> None:
    assert contest_seed(1, 2, 3) == contest_seed(1, 2, 3)
    seeds = {contest_seed(1, g, k) for g in range(20) for k in range(20)} | {contest_seed(2, 0, 0)}
    assert len(seeds) == 401 and all(0 <= s < 2 ** 63 for s in seeds)


def test_breeding_honours_elitism_and_crossover_rate(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(5)
    pop = [random_genome(rng, "predator") for _ in range(10)]
    fit = np.arange(10, dtype=float)
    calls = []
    real = ga.crossover

    def counting(*args, **kw):  # noqa: ANN002, ANN003
        calls.append(1)
        return real(*args, **kw)

    monkeypatch.setattr(ga, "crossover", counting)
    cfg = dataclasses.replace(TINY, population=10, elitism=2, crossover_rate=0.3)
    total = 0
    for _ in range(200):
        nxt = breed(pop, fit, cfg, rng)
        assert nxt[0] is pop[9] and nxt[1] is pop[8]  # the two fittest, unchanged
        total += 8
    assert len(calls) / total == pytest.approx(0.3, abs=0.03)


# --- configuration -------------------------------------------------------------------------------------
def test_presets_reproduce_the_thesis_experiments() -> None:
    assert presets() == ["thesis-exp1", "thesis-exp2"]
    e1, e2 = read_evolve_config("thesis-exp1"), read_evolve_config("thesis-exp2")
    assert (e1.population, e1.generations, e1.hidden, e1.hall, e1.crossover_rate) == (20, 800, 8, False, 0.10)
    assert (e1.mutation.rate, e1.mutation.add_brick_rate, e1.contest.fitness_form) == (0.05, 0.05, "exp1")
    assert (e2.population, e2.generations, e2.hidden, e2.hall, e2.crossover_rate) == (20, 1000, 9, True, 0.0)
    assert (e2.mutation.add_brick_rate, e2.mutation.sensor_rule, e2.contest.fitness_form) == (0.01, "local", "final")


@pytest.mark.parametrize("doc, field", [
    ({"evolve": {"population": 1}}, "evolve.population"), ({"evolve": {"pairing": "swiss"}}, "evolve.pairing"),
    ({"evolve": {"crossover_rate": 2}}, "evolve.crossover_rate"), ({"evolve": {"popsize": 3}}, "evolve.popsize"),
    ({"mutation": {"rate": 3}}, "mutation"), ({"mutation": {"sensor_rule": "near"}}, "mutation.sensor_rule"),
    ({"contest": {"steps": 0}}, "steps"), ({"evolution": {}}, "evolution"),
    ({"evolve": {"elitism": 4, "population": 4}}, "evolve.elitism"),
])
def test_bad_configs_name_the_field(doc: dict, field: str) -> None:
    with pytest.raises(ConfigError) as e:
        evolve_config_from_dict(doc, "exp.toml")
    assert "exp.toml" in str(e.value) and field in str(e.value)


# --- runs ----------------------------------------------------------------------------------------------
def _dump(run: Path) -> dict:
    s = RunStore(run)
    try:
        return s.dump()
    finally:
        s.close()


def test_one_and_two_workers_give_identical_stores(tmp_path: Path) -> None:
    env = thesis_preset()
    logs: dict[int, list[dict]] = {1: [], 2: []}
    evolve(TINY, tmp_path / "a", (env, env), workers=1, progress=logs[1].append)
    evolve(TINY, tmp_path / "b", (env, env), workers=2, progress=logs[2].append)
    a, b = _dump(tmp_path / "a"), _dump(tmp_path / "b")
    assert a == b
    for workers, log in logs.items():  # the timing parts the speed benchmark reads
        assert all(len(p["chunk_s"]) == workers and 0 < max(p["chunk_s"]) <= p["evaluate_s"] <= p["seconds"]
                   for p in log)
    assert len(a["contests"]) == 3 * 4 and len(a["generations"]) == 4  # -1 (init), 0, 1, 2
    assert (tmp_path / "a" / "best" / "predator.xml").exists()


def test_a_run_in_place_is_not_overwritten_and_a_missing_one_not_resumed(tmp_path: Path) -> None:
    env = thesis_preset()
    evolve(TINY, tmp_path / "a", (env, env), workers=1)
    with pytest.raises(StoreError, match="a run exists here"):
        evolve(TINY, tmp_path / "a", (env, env), workers=1)
    with pytest.raises(StoreError, match="no run store"):
        evolve(None, tmp_path / "nothing", resume=True)


def test_resume_extends_a_finished_run_exactly(tmp_path: Path) -> None:
    env = thesis_preset()
    evolve(dataclasses.replace(TINY, generations=5), tmp_path / "whole", (env, env), workers=1)
    evolve(TINY, tmp_path / "part", (env, env), workers=1)
    evolve(None, tmp_path / "part", resume=True, generations=5, workers=1)
    whole, part = _dump(tmp_path / "whole"), _dump(tmp_path / "part")
    assert whole["contests"] == part["contests"] and whole["individuals"] == part["individuals"]


def _last_generation(run: Path) -> int | None:
    """The store's last finished generation, read without writing (the run may be writing it);
    None before the store holds one."""
    import sqlite3

    if not (run / "run.sqlite").exists():
        return None
    try:
        db = sqlite3.connect(f"file:{run / 'run.sqlite'}?mode=ro", uri=True, timeout=5)
        try:
            row = db.execute("SELECT MAX(gen) FROM generations").fetchone()
        finally:
            db.close()
    except sqlite3.OperationalError:  # created, its tables not yet
        return None
    return None if row[0] is None else int(row[0])


def test_resume_after_kill_9_equals_the_uninterrupted_run(tmp_path: Path) -> None:
    cfg = tmp_path / "exp.toml"
    cfg.write_text("[evolve]\npopulation = 4\ngenerations = 25\nseed = 9\ncrossover_rate = 0.2\n"
                   "[contest]\nsteps = 100\n")
    base = gapbench_cmd() + ["evolve", "--config", str(cfg), "--workers", "1", "--quiet"]
    ref = tmp_path / "ref"
    assert subprocess.run(base + ["--out", str(ref)], capture_output=True, timeout=300).returncode == 0
    run = tmp_path / "killed"
    rnd = random.Random(42)
    kills = 0
    for attempt in range(12):
        done = _last_generation(run)
        cmd = gapbench_cmd() + ["evolve", "--out", str(run), "--workers", "1", "--quiet", "--resume"] \
            if done is not None else base + ["--out", str(run)]
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        if attempt < 4:
            # killed by progress, not by a clock (a host whose load changes between runs made a
            # time-based kill land after the end): the first time at start-up, later between
            # commits, a random number of generations on
            target = -2 if attempt == 0 else min(22, (done or 0) + rnd.randint(1, 6))
            waited = time.monotonic()
            while proc.poll() is None and time.monotonic() - waited < 120:
                now = _last_generation(run)
                if (now if now is not None else -2) >= target:
                    time.sleep(rnd.uniform(0.0, 0.05))  # somewhere in the next generation or its commit
                    break
                time.sleep(0.005)
            if proc.poll() is None:
                os.kill(proc.pid, signal.SIGKILL)
                kills += 1
        proc.wait(timeout=300)
        if proc.returncode == 0:
            break
    else:
        pytest.fail("the run never finished")
    assert kills >= 1
    assert _dump(run) == _dump(ref)
