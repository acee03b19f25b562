"""Phenotype geometry: where every brick and sensor of a mirrored body is, in the robot frame.

Robot frame (spec/recording.md): origin midway between the wheels, x forward, y to the
robot's left, z up from the floor; centimetres. Pure functions, no MuJoCo.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

from sim import chassis as ch
from sim.chassis import BRUSH_LENGTH_CM, SENSOR_BASE_SIZE, cell_center_xy, level_z_range
from sim.genome.mirror import mirror
from sim.genome.model import Brick, Genome

Cell = tuple[int, int]  # (row, column)
Box = tuple[tuple[float, float, float], tuple[float, float, float]]  # (min xyz, max xyz)


@dataclass(frozen=True, kw_only=True)
class PlacedBrick:
    """A brick of the phenotype.

    Attributes:
        step: 1-based position in build order (document order, left half then right half).
        half: "left" or "right" (the right half is the mirror of the left).
        size, orientation: as in the genome.
        level: 1 on the chassis plane; +1 per Above, -1 per Below.
        cells: peg cells (row, column) covered, in peg order 1..size.
        box: axis-aligned box (cm) in the robot frame.
        parent_step: step of the brick it attaches to (None: the chassis plane).
        parent_peg: this brick's peg that sits on the parent.
        on_cell: the cell of the parent peg or chassis peg it sits on.
        duplicate_of: step of an earlier brick with exactly the same cells and level
            (built once), or None.
    """

    step: int
    half: str
    size: int
    orientation: str
    level: int
    cells: tuple[Cell, ...]
    box: Box
    parent_step: int | None
    parent_peg: int
    on_cell: Cell
    duplicate_of: int | None


@dataclass(frozen=True, kw_only=True)
class PlacedSensor:
    """A sensor and its 6-peg base brick.

    Attributes:
        id: IR1..IR4, Brush1..Brush4.
        type: "IR" or "Brush".
        half: "left" or "right".
        orientation: "forward" or "backward" as in the genome.
        host_step: step of the brick that carries it.
        host_peg: the host's peg under the base; base_peg: the base's peg over it.
        base_cells: the 6 cells of the base brick; base_level: host level + 1.
        base_box: the base brick's box.
        position: where the sensor acts from (centre of its base), cm.
        yaw_deg: direction in the robot frame (0 = forward, 90 = left).
        direction: unit vector (dx, dy) of that direction.
    """

    id: str
    type: str
    half: str
    orientation: str
    host_step: int
    host_peg: int
    base_peg: int
    base_cells: tuple[Cell, ...]
    base_level: int
    base_box: Box
    position: tuple[float, float, float]
    yaw_deg: float
    direction: tuple[float, float]

    @property
    def brush_segment(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """The 20 cm wire of a brush (start, end) in the robot frame."""
        x, y, _ = self.position
        dx, dy = self.direction
        return (x, y), (x + BRUSH_LENGTH_CM * dx, y + BRUSH_LENGTH_CM * dy)


@dataclass(frozen=True, kw_only=True)
class Phenotype:
    """The whole body's geometry (robot frame, cm)."""

    species: str
    bricks: tuple[PlacedBrick, ...]
    sensors: tuple[PlacedSensor, ...]
    chassis_parts: tuple[tuple[str, Box], ...]
    footprint: tuple[tuple[float, float], ...]
    bbox: Box
    conflicts: tuple[tuple[int, int, int, Cell], ...]  # (step a, step b, level, shared cell)

    def sensor(self, sensor_id: str) -> PlacedSensor:
        """The sensor with that id."""
        for s in self.sensors:
            if s.id == sensor_id:
                return s
        raise KeyError(sensor_id)

    @property
    def unique_bricks(self) -> tuple[PlacedBrick, ...]:
        """Bricks to build (exact duplicates removed)."""
        return tuple(b for b in self.bricks if b.duplicate_of is None)

    @property
    def levels(self) -> tuple[int, ...]:
        """Levels used by bricks and sensor bases, ascending."""
        return tuple(sorted({b.level for b in self.bricks} | {s.base_level for s in self.sensors}))

    def bill_of_materials(self) -> dict[str, int]:
        """Part name -> count."""
        bom: Counter[str] = Counter()
        for b in self.unique_bricks:
            bom[f"brick 1x{b.size}"] += 1
        for s in self.sensors:
            bom[f"sensor base brick 1x{SENSOR_BASE_SIZE}"] += 1
            bom["IR sensor (emitter/receiver)" if s.type == "IR" else "brush sensor (20 cm wire switch)"] += 1
        def key(item: tuple[str, int]) -> tuple[int, int, str]:
            name = item[0]
            size = int(name.rsplit("1x", 1)[1]) if "1x" in name else 0
            return (0 if name.startswith("brick") else 1 if name.startswith("sensor base") else 2, size, name)

        return dict(sorted(bom.items(), key=key))


def brick_cells(size: int, orientation: str, half: str, peg: int, cell: Cell) -> tuple[Cell, ...]:
    """Cells covered by a brick whose peg `peg` sits on `cell`, pegs 1..size in order."""
    r, c = cell
    if orientation == "Y":
        return tuple((r + peg - j, c) for j in range(1, size + 1))
    step = 1 if half == "left" else -1
    return tuple((r, c + step * (j - peg)) for j in range(1, size + 1))


def cells_box(cells: tuple[Cell, ...], level: int) -> Box:
    """Axis-aligned box of cells on a level (x falls with the row, y with the column)."""
    rows = [r for r, _ in cells]
    cols = [c for _, c in cells]
    x0, y0 = cell_center_xy(max(rows), max(cols))
    x1, y1 = cell_center_xy(min(rows), min(cols))
    z0, z1 = level_z_range(level)
    return ((x0 - 0.5, y0 - 0.5, z0), (x1 + 0.5, y1 + 0.5, z1))


def sensor_yaw_deg(host_orientation: str, sensor_orientation: str, half: str) -> float:
    """Table 3.7: X brick -> forward/backward; Y brick -> outward/inward of its half."""
    if host_orientation == "X":
        return 0.0 if sensor_orientation == "forward" else 180.0
    outward = 90.0 if half == "left" else -90.0
    return outward if sensor_orientation == "forward" else -outward


def _chassis_parts() -> tuple[tuple[str, Box], ...]:
    L, W = ch.BOX_LENGTH_CM / 2, ch.PLANE_COLUMNS / 2
    parts: list[tuple[str, Box]] = [
        ("box", ((-L, -ch.BOX_WIDTH_CM / 2, ch.BOX_BOTTOM_Z_CM), (L, ch.BOX_WIDTH_CM / 2, ch.BOX_TOP_Z_CM))),
        ("plane", ((-L, -W, ch.BOX_TOP_Z_CM), (L, W, ch.PLANE_TOP_Z_CM))),
        ("tail", ((-L - ch.TAIL_LENGTH_CM, -ch.TAIL_WIDTH_CM / 2, ch.TAIL_TOP_Z_CM - ch.TAIL_THICKNESS_CM),
                  (-L, ch.TAIL_WIDTH_CM / 2, ch.TAIL_TOP_Z_CM))),
        ("dolly", ((ch.DOLLY_X_CM - ch.DOLLY_RADIUS_CM, -ch.DOLLY_RADIUS_CM, 0.0),
                   (ch.DOLLY_X_CM + ch.DOLLY_RADIUS_CM, ch.DOLLY_RADIUS_CM, 2 * ch.DOLLY_RADIUS_CM))),
    ]
    for name, sign in (("wheel_left", 1.0), ("wheel_right", -1.0)):
        y0 = sign * ch.WHEEL_Y_CM - ch.WHEEL_WIDTH_CM / 2
        parts.append((name, ((-ch.WHEEL_RADIUS_CM, y0, 0.0),
                             (ch.WHEEL_RADIUS_CM, y0 + ch.WHEEL_WIDTH_CM, 2 * ch.WHEEL_RADIUS_CM))))
    return tuple(parts)


CHASSIS_PARTS = _chassis_parts()


def convex_hull(points: list[tuple[float, float]]) -> tuple[tuple[float, float], ...]:
    """Counter-clockwise convex hull (Andrew's monotone chain)."""
    # only the lowest and highest point of each x can be hull vertices
    low: dict[float, float] = {}
    high: dict[float, float] = {}
    for x, y in points:
        if x not in low or y < low[x]:
            low[x] = y
        if x not in high or y > high[x]:
            high[x] = y
    pts = sorted({(x, y) for x, y in low.items()} | {(x, y) for x, y in high.items()})
    if len(pts) <= 2:
        return tuple(pts)

    def cross(o: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple[float, float]] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[tuple[float, float]] = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return tuple(lower[:-1] + upper[:-1])


def _corners(box: Box) -> list[tuple[float, float]]:
    (x0, y0, _), (x1, y1, _) = box
    return [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]


def phenotype(genome: Genome) -> Phenotype:
    """The geometry of the mirrored body (a genotype is mirrored first)."""
    doc = mirror(genome)
    bricks: list[PlacedBrick] = []
    sensors: list[PlacedSensor] = []
    seen: dict[tuple[int, frozenset[Cell]], int] = {}

    def place(brick: Brick, half: str, level: int, cell: Cell, parent: int | None) -> None:
        cells = brick_cells(brick.size, brick.orientation, half, brick.parent_peg, cell)
        step = len(bricks) + 1
        key = (level, frozenset(cells))
        dup = seen.get(key)
        if dup is None:
            seen[key] = step
        bricks.append(PlacedBrick(step=step, half=half, size=brick.size, orientation=brick.orientation,
                                  level=level, cells=cells, box=cells_box(cells, level),
                                  parent_step=parent, parent_peg=brick.parent_peg, on_cell=cell,
                                  duplicate_of=dup))
        for sc in brick.sensors:
            base = brick_cells(SENSOR_BASE_SIZE, brick.orientation, half, sc.sensor.base_peg,
                               cells[sc.peg - 1])
            xs, ys = zip(*(cell_center_xy(r, c) for r, c in base))
            z0, z1 = level_z_range(level + 1)
            yaw = sensor_yaw_deg(brick.orientation, sc.sensor.orientation, half)
            rad = math.radians(yaw)
            sensors.append(PlacedSensor(
                id=sc.sensor.id, type=sc.sensor.type, half=half, orientation=sc.sensor.orientation,
                host_step=step, host_peg=sc.peg, base_peg=sc.sensor.base_peg, base_cells=base,
                base_level=level + 1, base_box=cells_box(base, level + 1),
                position=(sum(xs) / len(xs), sum(ys) / len(ys), (z0 + z1) / 2), yaw_deg=yaw,
                direction=(round(math.cos(rad), 12), round(math.sin(rad), 12))))
        for conn in brick.children:
            place(conn.brick, half, level + (1 if conn.side == "Above" else -1),
                  cells[conn.peg - 1], step)

    for cc in doc.chassis:
        place(cc.brick, cc.half, 1, (cc.row, cc.column), None)

    # Cells claimed by two different bricks on one level cannot be built as specified.
    owner: dict[tuple[int, Cell], int] = {}
    conflicts = []
    for b in bricks:
        if b.duplicate_of is not None:
            continue
        for cell in b.cells:
            other = owner.setdefault((b.level, cell), b.step)
            if other != b.step:
                conflicts.append((other, b.step, b.level, cell))
    points: list[tuple[float, float]] = []
    boxes = [box for _, box in CHASSIS_PARTS] + [b.box for b in bricks] + [s.base_box for s in sensors]
    for box in boxes:
        points += _corners(box)
    lo = tuple(min(b[0][i] for b in boxes) for i in range(3))
    hi = tuple(max(b[1][i] for b in boxes) for i in range(3))
    sensors.sort(key=lambda s: (["IR1", "IR2", "IR3", "IR4", "Brush1", "Brush2", "Brush3", "Brush4"].index(s.id)))
    return Phenotype(species=doc.species, bricks=tuple(bricks), sensors=tuple(sensors),
                     chassis_parts=CHASSIS_PARTS, footprint=convex_hull(points),
                     bbox=(lo, hi), conflicts=tuple(conflicts))  # type: ignore[arg-type]
