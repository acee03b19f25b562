"""Long evolver checks (marked slow; `make test-all`): Ray gives the same store, and evolution learns."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from sim.config import ContestConfig
from sim.envelope import thesis_preset
from sim.evolve.config import EvolveConfig, read_evolve_config
from sim.evolve.executors import LocalExecutor, envelopes_json
from sim.evolve.run import evolve
from sim.evolve.store import RunStore
from sim.genome.xmlio import parse_genome

pytestmark = pytest.mark.slow


def test_ray_and_local_executors_give_identical_stores(tmp_path: Path) -> None:
    pytest.importorskip("ray")
    cfg = EvolveConfig(population=4, generations=3, seed=5, contest=ContestConfig(steps=40))
    env = thesis_preset()
    evolve(cfg, tmp_path / "local", (env, env), executor="local", workers=2)
    evolve(cfg, tmp_path / "ray", (env, env), executor="ray", workers=2)
    a, b = RunStore(tmp_path / "local"), RunStore(tmp_path / "ray")
    assert a.dump() == b.dump()


def test_evolution_raises_the_predators_catch_rate_against_fixed_prey(tmp_path: Path) -> None:
    base = read_evolve_config("thesis-exp2")
    cfg = dataclasses.replace(base, population=20, generations=100, seed=11,
                              contest=dataclasses.replace(base.contest, steps=300))
    env = thesis_preset()
    evolve(cfg, tmp_path / "run", (env, env), workers=2)
    store = RunStore(tmp_path / "run")
    def genomes(gen: int, species: str) -> list:
        return [parse_genome(x) for _, x, _ in store.population(gen, species)]

    fixed_prey = genomes(0, "prey")
    first = genomes(0, "predator")
    last = genomes(cfg.generations, "predator")
    ex = LocalExecutor(cfg.contest, envelopes_json((env, env)), 2)
    try:
        rates, fitness = [], []
        for preds in (first, last):  # every predator against every fixed prey, the same seeds for both
            out = ex.run([(p, q, 1000 + 100 * i + j) for i, p in enumerate(preds) for j, q in enumerate(fixed_prey)])
            rates.append(np.mean([o[0] for o in out]))
            fitness.append(np.mean([o[3] for o in out]))
    finally:
        ex.close()
    # measured: catch rate 0.25 -> 0.31 and mean predator fitness 3.63 -> 4.33 over 400 contests each
    assert rates[1] >= rates[0] + 0.04
    assert fitness[1] >= 1.1 * fitness[0]
