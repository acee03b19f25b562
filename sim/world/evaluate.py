"""The evolver's contest evaluator: genome documents and seeds in, outcomes out (one lockstep batch)."""

from __future__ import annotations

from collections.abc import Sequence

from sim.config import ContestConfig
from sim.envelope import Envelope
from sim.genome.xmlio import parse_genome
from sim.world.engine import run_contests

Outcome = tuple[bool, "float | None", int, float, float]  # caught, catch time (s), steps, predator, prey fitness


def evaluate_contests(tasks: Sequence[tuple[bytes, bytes, int]], cfg: ContestConfig,
                      envelopes: tuple[Envelope, Envelope]) -> list[Outcome]:
    """Run (predator XML, prey XML, seed) contests together; outcomes in task order."""
    if not tasks:
        return []
    cache: dict[bytes, object] = {}

    def genome(xml: bytes):  # noqa: ANN202 - a Genome
        if xml not in cache:
            cache[xml] = parse_genome(xml)
        return cache[xml]

    pairs = [(genome(a), genome(b)) for a, b, _ in tasks]
    results = run_contests(pairs, cfg, envelopes, [s for _, _, s in tasks])
    return [(r.caught, r.catch_time_s, r.steps, r.fitness.predator, r.fitness.prey) for r in results]
