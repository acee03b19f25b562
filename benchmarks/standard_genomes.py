"""Regenerate the standard 20-brick predator and prey genomes in tests/data (seeded, reproducible).

    .venv/bin/python benchmarks/standard_genomes.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sim.genome.generate import random_genome
from sim.genome.model import iter_bricks
from sim.genome.operators import add_brick
from sim.genome.xmlio import write_genome
from sim.phenotype import phenotype

BRICKS = 20
DATA = Path(__file__).resolve().parent.parent / "tests" / "data"


def standard_genome(species: str, seed: int) -> object:
    """A random genome grown by add-brick mutations to exactly BRICKS bricks (left half; 40 when mirrored)."""
    rng = np.random.default_rng(seed)
    while True:
        g = random_genome(rng, species, name=f"standard-{species}-{BRICKS}")
        while sum(1 for _ in iter_bricks(g)) < BRICKS:
            g = add_brick(g, rng)
        if sum(1 for _ in iter_bricks(g)) == BRICKS and phenotype(g).unique_bricks:
            return g


def main() -> None:
    for species, seed in (("predator", 2005), ("prey", 2006)):
        path = DATA / f"standard-{species}-{BRICKS}.xml"
        write_genome(standard_genome(species, seed), path)  # type: ignore[arg-type]
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
