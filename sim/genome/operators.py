"""Genetic operators: pure functions of a genome and an explicit numpy Generator.

Every operator returns a valid genotype (proved by the property tests); none modifies
its input.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

from sim.chassis import BRICK_SIZES, HALF_COLUMNS, PLANE_ROWS, SENSOR_BASE_SIZE
from sim.genome.generate import random_brick, random_threshold, random_weight
from sim.genome.model import LEFT_SENSOR_IDS, Controller, Genome, HiddenNode, OutputNode
from sim.genome.mutable import MBrick, MConn, MGenome, MSensor, freeze, thaw

SENSOR_RULES = ("free", "local")
T = TypeVar("T")


@dataclass(frozen=True, kw_only=True)
class MutationConfig:
    """Rates and rules of the mutation operators.

    Attributes:
        rate: probability that each evolvable parameter takes a new random legal value.
        add_brick_rate: probability per offspring of one add-brick mutation.
        remove_brick_rate: probability per offspring of one remove-brick mutation.
        sensor_rule: "free" (a sensor may move to any brick and change orientation) or
            "local" (experiment 2: a sensor moves only to its brick's parent or a child,
            and its orientation never mutates).
        max_bricks: add-brick does nothing once the body has this many bricks.
    """

    rate: float = 0.05
    add_brick_rate: float = 0.01
    remove_brick_rate: float = 0.0
    sensor_rule: str = "free"
    max_bricks: int = 60

    def __post_init__(self) -> None:
        for name in ("rate", "add_brick_rate", "remove_brick_rate"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {v}")
        if self.sensor_rule not in SENSOR_RULES:
            raise ValueError(f"sensor_rule must be one of {SENSOR_RULES}, got {self.sensor_rule!r}")
        if self.max_bricks < 1:
            raise ValueError(f"max_bricks must be >= 1, got {self.max_bricks}")


def _other(rng: np.random.Generator, choices: Sequence[T], current: T) -> T:
    """A uniformly drawn legal value different from `current` (or `current` if none)."""
    others = [c for c in choices if c != current]
    return others[int(rng.integers(len(others)))] if others else current


def _other_int(rng: np.random.Generator, lo: int, hi: int, current: int) -> int:
    return _other(rng, tuple(range(lo, hi + 1)), current)


def _hit(rng: np.random.Generator, p: float) -> bool:
    return bool(rng.random() < p)


def _redraw_dependents(rng: np.random.Generator, b: MBrick) -> None:
    """After a size change: redraw pegs that no longer fit, one level up and one down."""
    if b.parent_peg > b.size:
        b.parent_peg = int(rng.integers(1, b.size + 1))
    for c in b.children:
        if c.peg > b.size:
            c.peg = int(rng.integers(1, b.size + 1))
    for s in b.sensors:
        if s.peg > b.size:
            s.peg = int(rng.integers(1, b.size + 1))


def _parents(g: MGenome) -> dict[int, tuple[MBrick | None, int]]:
    return {id(b): (p, lvl) for b, p, lvl in g.walk()}


def _mutate_body(g: MGenome, rng: np.random.Generator, cfg: MutationConfig) -> None:
    p = cfg.rate
    for cc in g.chassis:
        if _hit(rng, p):
            cc.row = _other_int(rng, 1, PLANE_ROWS, cc.row)
        if _hit(rng, p):
            cc.column = _other_int(rng, 1, HALF_COLUMNS, cc.column)
    info = _parents(g)
    moves: list[tuple[MSensor, MBrick]] = []
    for b, _parent, level in list(g.walk()):
        if _hit(rng, p):
            b.size = _other(rng, BRICK_SIZES, b.size)
            _redraw_dependents(rng, b)
        if _hit(rng, p):
            b.orientation = "Y" if b.orientation == "X" else "X"
        if _hit(rng, p):
            b.parent_peg = _other_int(rng, 1, b.size, b.parent_peg)
        for c in b.children:
            if _hit(rng, p):
                c.peg = _other_int(rng, 1, b.size, c.peg)
            # Flipping Above/Below never takes a brick below level 1 (into the chassis plane).
            if _hit(rng, p) and (c.side == "Below" or level >= 2):
                c.side = "Below" if c.side == "Above" else "Above"
        for s in b.sensors:
            if _hit(rng, p):
                s.peg = _other_int(rng, 1, b.size, s.peg)
            if cfg.sensor_rule == "free" and _hit(rng, p):
                s.orientation = "backward" if s.orientation == "forward" else "forward"
            if _hit(rng, p):
                s.base_peg = _other_int(rng, 1, SENSOR_BASE_SIZE, s.base_peg)
            if _hit(rng, p):
                if cfg.sensor_rule == "local":
                    parent = info[id(b)][0]
                    near = ([parent] if parent is not None else []) + [c.brick for c in b.children]
                else:
                    near = [o for o in g.bricks() if o is not b]
                if near:
                    moves.append((s, near[int(rng.integers(len(near)))]))
    for s, target in moves:
        for b in g.bricks():
            if s in b.sensors:
                b.sensors.remove(s)
        s.peg = int(rng.integers(1, target.size + 1))
        target.sensors.append(s)


def _mutate_controller(c: Controller, rng: np.random.Generator, p: float) -> Controller:
    hidden = []
    for h in c.hidden:
        thr = random_threshold(rng) if _hit(rng, p) else h.threshold
        ws = tuple((n, random_weight(rng) if _hit(rng, p) else w) for n, w in h.weights)
        hidden.append(HiddenNode(name=h.name, threshold=thr, weights=ws))
    outputs = []
    for o in c.outputs:
        lo = random_threshold(rng) if _hit(rng, p) else o.lower
        hi = random_threshold(rng) if _hit(rng, p) else o.upper
        lo, hi = min(lo, hi), max(lo, hi)
        ws = tuple((n, random_weight(rng) if _hit(rng, p) else w) for n, w in o.weights)
        outputs.append(OutputNode(name=o.name, lower=lo, upper=hi, weights=ws))
    return Controller(hidden=tuple(hidden), outputs=tuple(outputs))


def _genotype_only(genome: Genome) -> None:
    if genome.is_phenotype:
        raise ValueError("genetic operators work on genotypes (left half), not mirrored phenotypes")


def mutate(genome: Genome, rng: np.random.Generator, config: MutationConfig | None = None) -> Genome:
    """Per-parameter mutation: each body and network parameter changes with p = `config.rate`.

    A changed discrete parameter takes a different legal value, uniformly; a weight or
    threshold a new uniform value in its range. A brick whose size changes has its
    dependent pegs (its own parent peg, its children's and sensors' pegs) redrawn when
    they no longer fit.
    """
    _genotype_only(genome)
    cfg = config or MutationConfig()
    g = thaw(genome)
    _mutate_body(g, rng, cfg)
    return freeze(g, _mutate_controller(genome.controller, rng, cfg.rate), genome.format)


def add_brick(genome: Genome, rng: np.random.Generator, max_bricks: int = 60) -> Genome:
    """Attach one random brick to the chassis plane or (above/below) a random brick."""
    _genotype_only(genome)
    g = thaw(genome)
    walk = list(g.walk())
    if len(walk) >= max_bricks:
        return genome
    k = int(rng.integers(len(walk) + 1))
    new = random_brick(rng)
    if k == len(walk):
        g.chassis.append(MConn(row=int(rng.integers(1, PLANE_ROWS + 1)),
                               column=int(rng.integers(1, HALF_COLUMNS + 1)), brick=new))
    else:
        host, _, level = walk[k]
        side = "Below" if level >= 2 and _hit(rng, 0.5) else "Above"
        host.children.append(MConn(peg=int(rng.integers(1, host.size + 1)), side=side, brick=new))
    return freeze(g, genome.controller, genome.format)


def _subtree_sensors(b: MBrick) -> list[MSensor]:
    out = list(b.sensors)
    for c in b.children:
        out += _subtree_sensors(c.brick)
    return out


def _subtree_bricks(b: MBrick) -> list[MBrick]:
    out = [b]
    for c in b.children:
        out += _subtree_bricks(c.brick)
    return out


def remove_brick(genome: Genome, rng: np.random.Generator) -> Genome:
    """Remove a random brick with everything attached to it.

    Sensors on the removed bricks are relocated (same id, orientation and base peg) to
    random remaining bricks. A body is never left without a brick.
    """
    _genotype_only(genome)
    g = thaw(genome)
    walk = list(g.walk())
    total = len(walk)
    candidates = [(b, parent) for b, parent, _ in walk if len(_subtree_bricks(b)) < total]
    if not candidates:
        return genome
    victim, parent = candidates[int(rng.integers(len(candidates)))]
    orphans = _subtree_sensors(victim)
    if parent is None:
        g.chassis = [c for c in g.chassis if c.brick is not victim]
    else:
        parent.children = [c for c in parent.children if c.brick is not victim]
    remaining = g.bricks()
    for s in orphans:
        host = remaining[int(rng.integers(len(remaining)))]
        s.peg = int(rng.integers(1, host.size + 1))
        host.sensors.append(s)
    return freeze(g, genome.controller, genome.format)


def _brick_connections(g: MGenome) -> list[tuple[MBrick, int]]:
    """Every BrickConnection as (parent brick, index in its children)."""
    return [(b, i) for b, _, _ in g.walk() for i in range(len(b.children))]


def _repair_sensors(child: MGenome, foreign: list[MSensor], prefer_foreign: bool,
                    fallback: dict[str, MSensor], rng: np.random.Generator) -> None:
    """Leave exactly one of each left-half sensor id on `child`."""
    foreign_ids = {id(s) for s in foreign}
    for sid in LEFT_SENSOR_IDS:
        holders = [(b, s) for b in child.bricks() for s in b.sensors if s.id == sid]
        if len(holders) > 1:
            keep_foreign = prefer_foreign
            keep = next(((b, s) for b, s in holders if (id(s) in foreign_ids) == keep_foreign), holders[0])
            for b, s in holders:
                if s is not keep[1]:
                    b.sensors.remove(s)
        elif not holders:
            src = fallback[sid]
            bricks = child.bricks()
            host = bricks[int(rng.integers(len(bricks)))]
            host.sensors.append(MSensor(id=sid, type=src.type, orientation=src.orientation,
                                        base_peg=src.base_peg, peg=int(rng.integers(1, host.size + 1))))


def _sensor_map(g: MGenome) -> dict[str, MSensor]:
    return {s.id: s for b in g.bricks() for s in b.sensors}


def crossover(a: Genome, b: Genome, rng: np.random.Generator, fitness_a: float = 0.0,
              fitness_b: float = 0.0) -> tuple[Genome, Genome]:
    """Single-point crossover: swap the subtrees under one BrickConnection of each parent.

    Each child keeps its first parent's controller. Sensors are then repaired to exactly
    IR1, IR2, Brush1, Brush2: where both parents' copies of a sensor ended up in one child,
    the fitter parent's copy wins (a tie keeps the child's own original); a sensor lost
    with the swapped-out subtree is re-attached, with the fitter parent's settings, to a
    random brick. A parent without any BrickConnection gives no crossover (copies back).
    """
    _genotype_only(a)
    _genotype_only(b)
    ga, gb = thaw(a), thaw(b)
    pa, pb = _brick_connections(ga), _brick_connections(gb)
    if not pa or not pb:
        return a, b
    host_a, ia = pa[int(rng.integers(len(pa)))]
    host_b, ib = pb[int(rng.integers(len(pb)))]
    sens_a, sens_b = _sensor_map(ga), _sensor_map(gb)
    conn_a, conn_b = host_a.children[ia], host_b.children[ib]
    moved_to_a, moved_to_b = _subtree_sensors(conn_b.brick), _subtree_sensors(conn_a.brick)
    host_a.children[ia], host_b.children[ib] = conn_b, conn_a
    for host, conn in ((host_a, conn_b), (host_b, conn_a)):
        if conn.peg > host.size:
            conn.peg = int(rng.integers(1, host.size + 1))
    b_fitter = fitness_b > fitness_a
    a_fitter = fitness_a > fitness_b
    best = sens_b if b_fitter else sens_a
    _repair_sensors(ga, moved_to_a, prefer_foreign=b_fitter, fallback=best, rng=rng)
    best = sens_a if a_fitter else sens_b
    _repair_sensors(gb, moved_to_b, prefer_foreign=a_fitter, fallback=best, rng=rng)
    return freeze(ga, a.controller, a.format), freeze(gb, b.controller, b.format)


def offspring(parent: Genome, rng: np.random.Generator, config: MutationConfig | None = None) -> Genome:
    """Mutation, then add-brick and remove-brick with their rates (the GA's reproduction step)."""
    cfg = config or MutationConfig()
    child = mutate(parent, rng, cfg)
    if _hit(rng, cfg.add_brick_rate):
        child = add_brick(child, rng, cfg.max_bricks)
    if _hit(rng, cfg.remove_brick_rate):
        child = remove_brick(child, rng)
    return child
