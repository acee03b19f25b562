"""Immutable data model of a genotype (left half) or a mirrored phenotype document."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Literal

GENOTYPE_FORMAT = "gapbench.genotype/1"
PHENOTYPE_FORMAT = "gapbench.phenotype/1"

Species = Literal["predator", "prey"]
SPECIES: tuple[str, ...] = ("predator", "prey")
ORIENTATIONS: tuple[str, ...] = ("X", "Y")
SIDES_OF_PARENT: tuple[str, ...] = ("Above", "Below")
SENSOR_TYPES: tuple[str, ...] = ("IR", "Brush")
SENSOR_ORIENTATIONS: tuple[str, ...] = ("forward", "backward")
HALVES: tuple[str, ...] = ("left", "right")

LEFT_SENSOR_IDS: tuple[str, ...] = ("IR1", "IR2", "Brush1", "Brush2")
ALL_SENSOR_IDS: tuple[str, ...] = ("IR1", "IR2", "IR3", "IR4", "Brush1", "Brush2", "Brush3", "Brush4")
INPUT_NAMES: tuple[str, ...] = ALL_SENSOR_IDS + ("Hall",)
OUTPUT_NAMES: tuple[str, ...] = ("left", "right")

WEIGHT_RANGE = (-2.0, 2.0)
THRESHOLD_RANGE = (-1.0, 1.0)


def sensor_type_of(sensor_id: str) -> str:
    """'IR' for IR1..IR4, 'Brush' for Brush1..Brush4."""
    return "IR" if sensor_id.startswith("IR") else "Brush"


@dataclass(frozen=True, kw_only=True)
class Sensor:
    """A sensor on its 6-peg base brick.

    Attributes:
        type: "IR" or "Brush".
        id: IR1..IR4 or Brush1..Brush4 (IR1/IR2/Brush1/Brush2 in a genotype).
        orientation: "forward" or "backward" (direction depends on the parent brick, Table 3.7).
        base_peg: which peg (1..6) of the sensor base sits over the enclosing brick's peg.
    """

    type: str
    id: str
    orientation: str
    base_peg: int


@dataclass(frozen=True, kw_only=True)
class SensorConnection:
    """A sensor attached over peg `peg` (1..size) of the enclosing brick."""

    peg: int
    sensor: Sensor


@dataclass(frozen=True, kw_only=True)
class Brick:
    """A 1 x 1 x size brick.

    Attributes:
        size: length in pegs, one of 4, 6, 8, 12, 16.
        orientation: "X" (left-right) or "Y" (front-back).
        parent_peg: which of this brick's pegs (1..size) sits on the parent's peg or chassis cell.
        children: child bricks, in document order.
        sensors: sensors carried by this brick, in document order.
    """

    size: int
    orientation: str
    parent_peg: int
    children: tuple[BrickConnection, ...] = ()
    sensors: tuple[SensorConnection, ...] = ()


@dataclass(frozen=True, kw_only=True)
class BrickConnection:
    """A child brick whose parent peg `peg` (1..parent size) it sits above or below."""

    peg: int
    side: str  # "Above" | "Below"
    brick: Brick


@dataclass(frozen=True, kw_only=True)
class ChassisConnection:
    """A chassis brick on peg cell (row, column) of the plane.

    Attributes:
        row: 1..16, front to rear.
        column: 1..14 in a genotype (left half); 1..28 in a phenotype document.
        brick: the brick standing on that cell (level 1).
        half: "left" or "right"; "right" only in phenotype documents (mirrored indexing).
    """

    row: int
    column: int
    brick: Brick
    half: str = "left"


@dataclass(frozen=True, kw_only=True)
class HiddenNode:
    """Hidden threshold unit: 1 if sum(input * weight) >= threshold else 0."""

    name: str
    threshold: float
    weights: tuple[tuple[str, float], ...]


@dataclass(frozen=True, kw_only=True)
class OutputNode:
    """Motor output: SlowReverse below `lower`, FastForward above `upper`, else Stop."""

    name: str
    lower: float
    upper: float
    weights: tuple[tuple[str, float], ...]


@dataclass(frozen=True, kw_only=True)
class Controller:
    """The fixed-shape threshold network (inputs -> hidden -> left/right)."""

    hidden: tuple[HiddenNode, ...]
    outputs: tuple[OutputNode, ...]

    @property
    def inputs(self) -> tuple[str, ...]:
        """Input names in the order the first hidden node lists them."""
        return tuple(name for name, _ in self.hidden[0].weights) if self.hidden else ()

    def output(self, name: str) -> OutputNode:
        """The output node called `name` ("left" or "right")."""
        for node in self.outputs:
            if node.name == name:
                return node
        raise KeyError(name)


@dataclass(frozen=True, kw_only=True)
class Genome:
    """A whole agent document: body and controller.

    Attributes:
        species: "predator" or "prey".
        chassis: chassis bricks in document order.
        controller: the threshold network.
        name: optional label.
        format: GENOTYPE_FORMAT (left half only) or PHENOTYPE_FORMAT (both halves, mirrored).
    """

    species: str
    chassis: tuple[ChassisConnection, ...]
    controller: Controller
    name: str | None = None
    format: str = field(default=GENOTYPE_FORMAT)

    @property
    def is_phenotype(self) -> bool:
        """True for a mirrored (both halves) document."""
        return self.format == PHENOTYPE_FORMAT


def iter_bricks(genome: Genome) -> Iterator[tuple[tuple[int, ...], Brick]]:
    """Depth-first bricks in document order with their address.

    An address is (chassis index, child index, child index, ...), all 0-based.
    """

    def walk(addr: tuple[int, ...], brick: Brick) -> Iterator[tuple[tuple[int, ...], Brick]]:
        yield addr, brick
        for i, conn in enumerate(brick.children):
            yield from walk(addr + (i,), conn.brick)

    for i, cc in enumerate(genome.chassis):
        yield from walk((i,), cc.brick)


def iter_sensors(genome: Genome) -> Iterator[tuple[tuple[int, ...], int, SensorConnection]]:
    """Every sensor as (brick address, index within that brick, connection)."""
    for addr, brick in iter_bricks(genome):
        for j, sc in enumerate(brick.sensors):
            yield addr, j, sc


def brick_count(genome: Genome) -> int:
    """Number of bricks (sensor bases not counted)."""
    return sum(1 for _ in iter_bricks(genome))


def get_brick(genome: Genome, addr: tuple[int, ...]) -> Brick:
    """The brick at `addr` (see iter_bricks)."""
    brick = genome.chassis[addr[0]].brick
    for i in addr[1:]:
        brick = brick.children[i].brick
    return brick
