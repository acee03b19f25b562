"""Mirror a left-half genotype into the full symmetric phenotype document."""

from __future__ import annotations

from dataclasses import replace

from sim.chassis import PLANE_COLUMNS
from sim.genome.model import (
    PHENOTYPE_FORMAT,
    Brick,
    BrickConnection,
    ChassisConnection,
    Genome,
    SensorConnection,
)


def mirrored_sensor_id(sensor_id: str) -> str:
    """IR1 -> IR3, IR2 -> IR4, Brush1 -> Brush3, Brush2 -> Brush4."""
    prefix = sensor_id.rstrip("0123456789")
    return f"{prefix}{int(sensor_id[len(prefix):]) + 2}"


def _mirror_brick(brick: Brick) -> Brick:
    return replace(
        brick,
        children=tuple(BrickConnection(peg=c.peg, side=c.side, brick=_mirror_brick(c.brick))
                       for c in brick.children),
        sensors=tuple(SensorConnection(peg=s.peg,
                                       sensor=replace(s.sensor, id=mirrored_sensor_id(s.sensor.id)))
                      for s in brick.sensors),
    )


def mirror(genome: Genome) -> Genome:
    """The full symmetric body: the left half plus its reflection across the median.

    Cell (r, c) maps to (r, 29 - c); the right half's bricks are marked `half="right"`,
    which reverses their X peg indexing and keeps the outward/inward sense of sensors on
    Y bricks. A phenotype document is returned unchanged.
    """
    if genome.is_phenotype:
        return genome
    right = tuple(
        ChassisConnection(row=cc.row, column=PLANE_COLUMNS + 1 - cc.column, half="right",
                          brick=_mirror_brick(cc.brick))
        for cc in genome.chassis
    )
    return replace(genome, chassis=genome.chassis + right, format=PHENOTYPE_FORMAT)
