"""A mutable working copy of a genome body, used inside operators (never escapes them)."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

from sim.genome.model import (
    GENOTYPE_FORMAT,
    Brick,
    BrickConnection,
    ChassisConnection,
    Controller,
    Genome,
    Sensor,
    SensorConnection,
)


@dataclass
class MSensor:
    id: str
    type: str
    peg: int
    orientation: str
    base_peg: int


@dataclass
class MBrick:
    size: int
    orientation: str
    parent_peg: int
    children: list[MConn] = field(default_factory=list)
    sensors: list[MSensor] = field(default_factory=list)


@dataclass
class MConn:
    """A chassis connection (row, column set) or a brick connection (peg, side set)."""

    brick: MBrick
    row: int = 0
    column: int = 0
    peg: int = 0
    side: str = "Above"


@dataclass
class MGenome:
    species: str
    name: str | None = None
    chassis: list[MConn] = field(default_factory=list)

    def walk(self) -> Iterator[tuple[MBrick, MBrick | None, int]]:
        """(brick, parent brick or None, level) depth-first in document order."""

        def rec(b: MBrick, parent: MBrick | None, level: int) -> Iterator[tuple[MBrick, MBrick | None, int]]:
            yield b, parent, level
            for c in b.children:
                yield from rec(c.brick, b, level + (1 if c.side == "Above" else -1))

        for cc in self.chassis:
            yield from rec(cc.brick, None, 1)

    def bricks(self) -> list[MBrick]:
        return [b for b, _, _ in self.walk()]


def thaw(genome: Genome) -> MGenome:
    """A mutable copy of the body."""

    def brick(b: Brick) -> MBrick:
        return MBrick(
            size=b.size, orientation=b.orientation, parent_peg=b.parent_peg,
            children=[MConn(peg=c.peg, side=c.side, brick=brick(c.brick)) for c in b.children],
            sensors=[MSensor(id=s.sensor.id, type=s.sensor.type, peg=s.peg,
                             orientation=s.sensor.orientation, base_peg=s.sensor.base_peg)
                     for s in b.sensors],
        )

    return MGenome(species=genome.species, name=genome.name,
                   chassis=[MConn(row=c.row, column=c.column, brick=brick(c.brick)) for c in genome.chassis])


def freeze(g: MGenome, controller: Controller, fmt: str = GENOTYPE_FORMAT) -> Genome:
    """The immutable genome of a working copy."""

    def brick(b: MBrick) -> Brick:
        return Brick(
            size=b.size, orientation=b.orientation, parent_peg=b.parent_peg,
            children=tuple(BrickConnection(peg=c.peg, side=c.side, brick=brick(c.brick))
                           for c in b.children),
            sensors=tuple(SensorConnection(peg=s.peg, sensor=Sensor(type=s.type, id=s.id,
                                                                     orientation=s.orientation,
                                                                     base_peg=s.base_peg))
                          for s in b.sensors),
        )

    return Genome(species=g.species, name=g.name, format=fmt, controller=controller,
                  chassis=tuple(ChassisConnection(row=c.row, column=c.column, brick=brick(c.brick))
                                for c in g.chassis))
