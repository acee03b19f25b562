"""The thesis's genetic algorithm as pure functions: selection, pairing, breeding, contest seeds."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sim.evolve.config import EvolveConfig
from sim.genome.model import Genome
from sim.genome.operators import crossover, offspring

SPECIES = ("predator", "prey")


@dataclass(frozen=True)
class Ref:
    """An individual of the run: generation, species, index in its population."""

    gen: int
    species: str
    idx: int


@dataclass(frozen=True)
class Pairing:
    """One contest of a generation: predator, prey, and whose fitness it counts for."""

    k: int
    pred: Ref
    prey: Ref
    counts_for: tuple[str, ...]  # "predator", "prey" or both


def roulette(fitness: Sequence[float] | np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """n indices drawn with probability proportional to fitness (negative counts as 0).

    All-zero fitness draws uniformly. One uniform per draw, so the stream use is fixed.
    """
    f = np.clip(np.asarray(fitness, dtype=float), 0.0, None)
    total = f.sum()
    cdf = np.cumsum(f / total) if total > 0 else np.arange(1, len(f) + 1) / len(f)
    u = rng.random(n)
    return np.minimum(np.searchsorted(cdf, u, side="right"), len(f) - 1)


def contest_seed(run_seed: int, gen: int, k: int) -> int:
    """The seed of contest k of generation gen: a function of (run seed, generation, contest) only."""
    return int(np.random.SeedSequence([run_seed, gen, k]).generate_state(1, np.uint64)[0] >> np.uint64(1))


def pairings(cfg: EvolveConfig, gen: int, rng: np.random.Generator, elite: tuple[int, int] | None,
             hall_of_fame: Sequence[tuple[Ref, Ref]]) -> list[Pairing]:
    """The contests of a generation.

    Args:
        elite: indices (predator, prey) of the previous generation's best (last-elite).
        hall_of_fame: (best predator, best prey) of earlier generations, oldest first.
    """
    n = cfg.population
    out: list[Pairing] = []
    mode = cfg.pairing if gen > 0 else "random"
    if mode == "random":
        for _ in range(cfg.contests_per_individual):
            perm = rng.permutation(n)
            for i in range(n):
                out.append(Pairing(len(out), Ref(gen, "predator", i), Ref(gen, "prey", int(perm[i])),
                                   ("predator", "prey")))
    elif mode == "last-elite":
        assert elite is not None
        for _ in range(cfg.contests_per_individual):
            for i in range(n):
                out.append(Pairing(len(out), Ref(gen, "predator", i), Ref(gen - 1, "prey", elite[1]), ("predator",)))
            for i in range(n):
                out.append(Pairing(len(out), Ref(gen - 1, "predator", elite[0]), Ref(gen, "prey", i), ("prey",)))
    else:  # hall-of-fame
        hof = list(hall_of_fame)[-cfg.hall_of_fame_size:] if cfg.hall_of_fame_size else list(hall_of_fame)
        for _ in range(cfg.contests_per_individual):
            for i in range(n):
                out.append(Pairing(len(out), Ref(gen, "predator", i), hof[int(rng.integers(len(hof)))][1],
                                   ("predator",)))
            for i in range(n):
                out.append(Pairing(len(out), hof[int(rng.integers(len(hof)))][0], Ref(gen, "prey", i), ("prey",)))
    return out


def fitness_of(pairs: Sequence[Pairing], outcomes: Sequence[tuple[float, float]], gen: int,
               n: int) -> dict[str, np.ndarray]:
    """Each individual's mean fitness over the contests that count for it."""
    total = {s: np.zeros(n) for s in SPECIES}
    count = {s: np.zeros(n) for s in SPECIES}
    for p, (fp, fq) in zip(pairs, outcomes):
        if "predator" in p.counts_for and p.pred.gen == gen:
            total["predator"][p.pred.idx] += fp
            count["predator"][p.pred.idx] += 1
        if "prey" in p.counts_for and p.prey.gen == gen:
            total["prey"][p.prey.idx] += fq
            count["prey"][p.prey.idx] += 1
    return {s: np.where(count[s] > 0, total[s] / np.maximum(count[s], 1), 0.0) for s in SPECIES}


def breed(population: Sequence[Genome], fitness: np.ndarray, cfg: EvolveConfig,
          rng: np.random.Generator) -> list[Genome]:
    """The next population: elites copied, then roulette parents, crossover with its rate, mutation."""
    n = len(population)
    order = sorted(range(n), key=lambda i: (-fitness[i], i))
    nxt: list[Genome] = [population[i] for i in order[:cfg.elitism]]
    while len(nxt) < n:
        p = int(roulette(fitness, 1, rng)[0])
        child = population[p]
        if cfg.crossover_rate > 0 and rng.random() < cfg.crossover_rate:
            q = int(roulette(fitness, 1, rng)[0])
            child, _ = crossover(population[p], population[q], rng, float(fitness[p]), float(fitness[q]))
        nxt.append(offspring(child, rng, cfg.mutation))
    return nxt


def best_index(fitness: np.ndarray) -> int:
    """The fittest individual (the lowest index among equals)."""
    return int(np.argmax(fitness))
