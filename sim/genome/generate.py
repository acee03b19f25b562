"""Random genomes per the thesis's initialisation."""

from __future__ import annotations

import numpy as np

from sim.chassis import BRICK_SIZES, HALF_COLUMNS, PLANE_ROWS, SENSOR_BASE_SIZE
from sim.genome.model import (
    INPUT_NAMES,
    LEFT_SENSOR_IDS,
    ORIENTATIONS,
    SENSOR_ORIENTATIONS,
    THRESHOLD_RANGE,
    WEIGHT_RANGE,
    Controller,
    Genome,
    HiddenNode,
    OutputNode,
    sensor_type_of,
)
from sim.genome.mutable import MBrick, MConn, MGenome, MSensor, freeze


def network_inputs(hall: bool = True) -> tuple[str, ...]:
    """The network's input names: IR1..IR4, Brush1..Brush4 and, with `hall`, Hall."""
    return INPUT_NAMES if hall else INPUT_NAMES[:-1]


def random_weight(rng: np.random.Generator) -> float:
    """A weight uniform in [-2, 2]."""
    return float(rng.uniform(*WEIGHT_RANGE))


def random_threshold(rng: np.random.Generator) -> float:
    """A threshold uniform in [-1, 1]."""
    return float(rng.uniform(*THRESHOLD_RANGE))


def random_controller(rng: np.random.Generator, *, n_hidden: int = 9, hall: bool = True) -> Controller:
    """Weights U[-2, 2], thresholds U[-1, 1], output lower <= upper."""
    if n_hidden < 1:
        raise ValueError(f"n_hidden must be >= 1, got {n_hidden}")
    inputs = network_inputs(hall)
    hidden = tuple(
        HiddenNode(name=f"H{j}", threshold=random_threshold(rng),
                   weights=tuple((src, random_weight(rng)) for src in inputs))
        for j in range(n_hidden)
    )
    outputs = []
    for name in ("left", "right"):
        a, b = sorted((random_threshold(rng), random_threshold(rng)))
        outputs.append(OutputNode(name=name, lower=a, upper=b,
                                  weights=tuple((h.name, random_weight(rng)) for h in hidden)))
    return Controller(hidden=hidden, outputs=tuple(outputs))


def random_brick(rng: np.random.Generator) -> MBrick:
    """A childless brick of random size, orientation and parent peg."""
    size = int(rng.choice(BRICK_SIZES))
    return MBrick(size=size, orientation=str(rng.choice(ORIENTATIONS)),
                  parent_peg=int(rng.integers(1, size + 1)))


def random_sensor(rng: np.random.Generator, sensor_id: str) -> MSensor:
    """A sensor of that id with random orientation and base peg (its peg is set on placement)."""
    return MSensor(id=sensor_id, type=sensor_type_of(sensor_id), peg=1,
                   orientation=str(rng.choice(SENSOR_ORIENTATIONS)),
                   base_peg=int(rng.integers(1, SENSOR_BASE_SIZE + 1)))


def random_genome(
    rng: np.random.Generator,
    species: str,
    *,
    n_hidden: int = 9,
    hall: bool = True,
    chassis_bricks: tuple[int, int] = (3, 6),
    max_children: int = 2,
    name: str | None = None,
) -> Genome:
    """A random genotype as the thesis initialised its populations.

    Args:
        rng: the only source of randomness.
        species: "predator" or "prey".
        n_hidden: hidden nodes (9 in experiment 2, 8 in experiment 1).
        hall: include the Hall input (experiment 1 had none).
        chassis_bricks: inclusive range of bricks standing on the chassis plane.
        max_children: at most this many child bricks (above) on each chassis brick.
        name: optional label.
    """
    if species not in ("predator", "prey"):
        raise ValueError(f"species must be predator or prey, got {species!r}")
    g = MGenome(species=species, name=name)
    for _ in range(int(rng.integers(chassis_bricks[0], chassis_bricks[1] + 1))):
        brick = random_brick(rng)
        for _ in range(int(rng.integers(0, max_children + 1))):
            brick.children.append(MConn(peg=int(rng.integers(1, brick.size + 1)), side="Above",
                                        brick=random_brick(rng)))
        g.chassis.append(MConn(row=int(rng.integers(1, PLANE_ROWS + 1)),
                               column=int(rng.integers(1, HALF_COLUMNS + 1)), brick=brick))
    bricks = g.bricks()
    for sid in LEFT_SENSOR_IDS:
        host = bricks[int(rng.integers(len(bricks)))]
        s = random_sensor(rng, sid)
        s.peg = int(rng.integers(1, host.size + 1))
        host.sensors.append(s)
    return freeze(g, random_controller(rng, n_hidden=n_hidden, hall=hall))
