"""The evolver's contest evaluator: genomes and seeds in, outcomes out (one lockstep batch)."""

from __future__ import annotations

from collections.abc import Sequence

from sim.config import ContestConfig
from sim.envelope import Envelope
from sim.genome.model import Genome
from sim.world.engine import run_contests

Outcome = tuple[bool, "float | None", int, float, float]  # caught, catch time (s), steps, predator, prey fitness


def evaluate_contests(tasks: Sequence[tuple[Genome, Genome, int]], cfg: ContestConfig,
                      envelopes: tuple[Envelope, Envelope]) -> list[Outcome]:
    """Run (predator, prey, seed) contests together; outcomes in task order."""
    if not tasks:
        return []
    results = run_contests([(a, b) for a, b, _ in tasks], cfg, envelopes, [s for _, _, s in tasks])
    return [(r.caught, r.catch_time_s, r.steps, r.fitness.predator, r.fitness.prey) for r in results]
