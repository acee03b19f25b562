"""MJCF text for robots and arenas built from phenotypes (cm in the genome, metres in MuJoCo).

Each robot is one rigid body on a planar base (slide x, slide y, hinge yaw), driven by three
velocity servos acting at its origin in its own frame: forward speed, sideways speed (held
at 0, the tyres' grip) and yaw rate; differential-drive kinematics turn wheel speeds into
those set-points. Own bricks are geoms of the same body, so they never collide with each
other; exact duplicate bricks are built once. The floor does not collide (the base is planar).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

import numpy as np

from sim import chassis as ch
from sim.beams import robot_parts
from sim.config import GEOM_FRICTION, ContestConfig, kv_turn_range
from sim.contest import Arena
from sim.phenotype import Box, Phenotype, convex_hull

CM = 0.01  # metres per cm
GEOM_FRICTION_REST = "0.005 0.0001"  # every geom's torsional and rolling friction
# Geom groups. Beams see the static world (group 0) and the other robot's parts (its group);
# the floor, collision hulls and pads are invisible to them.
STATIC_GROUP = 0  # walls and obstacles
PART_GROUP = {"pred": 1, "prey": 2}  # each robot's parts
FLOOR_GROUP = 3
HULL_GROUP = 4  # collision hulls
PAD_GROUP = 5  # unused geom slots (models of a batch need equal sizes) and broken parts
ROLE_RGBA = {"pred": ("0.80 0.20 0.15 1", "0.95 0.55 0.45 1"), "prey": ("0.15 0.35 0.80 1", "0.50 0.70 0.95 1")}
SENSOR_RGBA = {"IR": "0.95 0.85 0.10 1", "Brush": "0.20 0.75 0.30 1"}
DENSITY = {"box": 700.0, "plane": 500.0, "brick": 550.0, "wheel": 900.0, "other": 500.0}


@dataclass(frozen=True)
class GeomSpec:
    """One geom of a robot: name, MJCF attributes (no name), and the brick build step it belongs to."""

    name: str
    attrs: str
    brick_step: int | None = None


def _f(v: float) -> str:
    return f"{v:.12g}"


def _box_attrs(box: Box, rgba: str, density: float, group: int) -> str:
    (x0, y0, z0), (x1, y1, z1) = box
    pos = " ".join(_f((a + b) / 2 * CM) for a, b in ((x0, x1), (y0, y1), (z0, z1)))
    size = " ".join(_f((b - a) / 2 * CM) for a, b in ((x0, x1), (y0, y1), (z0, z1)))
    return f'type="box" pos="{pos}" size="{size}" rgba="{rgba}" density="{density:g}" group="{group}"'


def robot_geoms(role: str, ph: Phenotype) -> list[GeomSpec]:
    """Chassis parts, unique bricks (exact duplicates built once) and sensor bases, robot frame."""
    body_rgba, brick_rgba = ROLE_RGBA.get(role, ROLE_RGBA["pred"])
    group = PART_GROUP.get(role, PART_GROUP["pred"])
    geoms: list[GeomSpec] = []
    for name, box in ph.chassis_parts:
        (x0, y0, z0), (x1, y1, z1) = box
        cx, cy, cz = (x0 + x1) / 2 * CM, (y0 + y1) / 2 * CM, (z0 + z1) / 2 * CM
        if name.startswith("wheel"):
            attrs = (f'type="cylinder" pos="{_f(cx)} {_f(cy)} {_f(cz)}" size="{_f(ch.WHEEL_RADIUS_CM * CM)} '
                     f'{_f(ch.WHEEL_WIDTH_CM / 2 * CM)}" zaxis="0 1 0" rgba="0.15 0.15 0.15 1" '
                     f'density="{DENSITY["wheel"]:g}" group="{group}"')
        elif name == "dolly":
            attrs = (f'type="sphere" pos="{_f(cx)} {_f(cy)} {_f(cz)}" size="{_f(ch.DOLLY_RADIUS_CM * CM)}" '
                     f'rgba="0.3 0.3 0.3 1" density="{DENSITY["other"]:g}" group="{group}"')
        else:
            attrs = _box_attrs(box, body_rgba, DENSITY.get(name, DENSITY["other"]), group)
        geoms.append(GeomSpec(f"{role}_{name}", attrs))
    for b in ph.unique_bricks:
        geoms.append(GeomSpec(f"{role}_brick{b.step}", _box_attrs(b.box, brick_rgba, DENSITY["brick"], group), b.step))
    for s in ph.sensors:
        attrs = _box_attrs(s.base_box, SENSOR_RGBA[s.type], DENSITY["brick"], group)
        geoms.append(GeomSpec(f"{role}_{s.id}_base", attrs, s.host_step))
    return geoms


HULL_VERTICES = 48
HULL_ROUNDING_CM = 0.25
HULL_MIN_TURN_DEG = 3.0


def hull_outline(poly: Sequence[tuple[float, float]], n: int = HULL_VERTICES,
                 rounding_cm: float = HULL_ROUNDING_CM) -> np.ndarray:
    """The robot's collision outline (robot frame, cm), (n, 2) counter-clockwise: the convex
    hull of `poly` grown by `rounding_cm`, sampled at n evenly spaced outward normals (offset by half a
    step, so axis-aligned edges fall between samples).

    Every robot gets exactly n strictly convex vertices, so every contest model has the same
    layout (MuJoCo's batch needs that) whatever the body. Each turn is at least a few degrees, so
    the mesh compiler merges no faces: vertices of the outline that turn by less than
    HULL_MIN_TURN_DEG are dropped first. With 48 samples and 2.5 mm the solid stays within about
    3 mm of the outline either way (tested over random bodies)."""
    p = np.asarray(convex_hull([(float(x), float(y)) for x, y in poly]), float)  # any order, counter-clockwise
    keep = True
    while keep and len(p) > 3:
        keep = False
        for i in range(len(p)):
            u, v = p[i] - p[i - 1], p[(i + 1) % len(p)] - p[i]
            if math.degrees(math.atan2(u[0] * v[1] - u[1] * v[0], float(u @ v))) < HULL_MIN_TURN_DEG:
                p = np.delete(p, i, axis=0)
                keep = True
                break
    phi = (np.arange(n) + 0.5) * 2 * math.pi / n
    d = np.stack([np.cos(phi), np.sin(phi)], 1)
    return p[np.argmax(d @ p.T, axis=1)] + rounding_cm * d


def hull_outline_of(ph: Phenotype) -> np.ndarray:
    """`hull_outline` of a phenotype's footprint: what a contest collides with and what the bench
    counts as a catch."""
    return hull_outline(ph.footprint)


def hull_asset_xml(role: str, outline: np.ndarray, top_cm: float) -> str:
    """The collision solid's mesh: the outline as a prism from 0.2 cm to the robot's top."""
    verts = " ".join(_f(v * CM) for z in (0.2, top_cm) for x, y in outline for v in (x, y, z))
    return f'  <asset>\n    <mesh name="{role}_hull" vertex="{verts}"/>\n  </asset>'


def part_shapes(ph: Phenotype) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The robot's parts as the beams meet them (`sim.beams.robot_parts`: robot frame, metres)
    with the boxes' densities (n,) — the shapes and densities of `robot_geoms`."""
    boxes, names, cyl, sph = robot_parts(ph)
    dens = np.array([DENSITY.get(n, DENSITY["other"]) for n in names])
    return boxes, dens, cyl, sph


def _quat_from_matrix(rot: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix."""
    w = math.sqrt(max(0.0, 1 + rot[0, 0] + rot[1, 1] + rot[2, 2])) / 2
    x = math.copysign(math.sqrt(max(0.0, 1 + rot[0, 0] - rot[1, 1] - rot[2, 2])) / 2, rot[2, 1] - rot[1, 2])
    y = math.copysign(math.sqrt(max(0.0, 1 - rot[0, 0] + rot[1, 1] - rot[2, 2])) / 2, rot[0, 2] - rot[2, 0])
    z = math.copysign(math.sqrt(max(0.0, 1 - rot[0, 0] - rot[1, 1] + rot[2, 2])) / 2, rot[1, 0] - rot[0, 1])
    q = np.array([w, x, y, z])
    return q / np.linalg.norm(q)


def parts_inertial(ph: Phenotype) -> str:
    """An <inertial> element: mass, centre of mass and principal inertia of the robot's parts
    with the densities of its part geoms (what MuJoCo computes from them)."""
    boxes, dens, cyl, sph = part_shapes(ph)
    size = boxes[:, 1::2] - boxes[:, 0::2]  # (n, 3) full edge lengths
    centre = (boxes[:, 1::2] + boxes[:, 0::2]) / 2
    mass = dens * size.prod(1)
    sq = size ** 2
    diag = np.stack([sq[:, 1] + sq[:, 2], sq[:, 0] + sq[:, 2], sq[:, 0] + sq[:, 1]], 1) * (mass / 12)[:, None]
    wm = DENSITY["wheel"] * math.pi * cyl[:, 3] ** 2 * 2 * cyl[:, 4]
    perp = wm * (3 * cyl[:, 3] ** 2 + (2 * cyl[:, 4]) ** 2) / 12
    sm = DENSITY["other"] * 4 / 3 * math.pi * sph[:, 3] ** 3
    masses = np.concatenate([mass, wm, sm])
    centres = np.concatenate([centre, cyl[:, :3], sph[:, :3]])
    diags = np.concatenate([diag, np.stack([perp, wm * cyl[:, 3] ** 2 / 2, perp], 1),
                            np.repeat((0.4 * sm * sph[:, 3] ** 2)[:, None], 3, 1)])
    total = masses.sum()
    com = masses @ centres / total
    d = centres - com
    tensor = np.diag(diags.sum(0)) + (masses[:, None, None] * (np.einsum("ij,ij->i", d, d)[:, None, None] * np.eye(3)
                                                               - np.einsum("ij,ik->ijk", d, d))).sum(0)
    values, vectors = np.linalg.eigh(tensor)
    if np.linalg.det(vectors) < 0:
        vectors[:, 0] = -vectors[:, 0]
    quat = _quat_from_matrix(vectors)
    return (f'<inertial pos="{" ".join(_f(v) for v in com)}" quat="{" ".join(_f(v) for v in quat)}" '
            f'mass="{_f(total)}" diaginertia="{" ".join(_f(v) for v in values)}"/>')


def robot_body_xml(role: str, ph: Phenotype, slots: int | None = None, hull: bool = True,
                   parts: str = "geoms") -> str:
    """The robot's <body>: planar joints, geoms, padding up to `slots` geoms, sensor sites.

    With `hull`, the parts only carry mass and meet the beams; collisions use the prism of
    `hull_outline_of` (the robot's outline; its mesh is `hull_asset_xml`, which the model's
    assets must hold). Without, every part collides (needed when bricks
    break off one by one). parts="inertial" leaves the part geoms out and gives their mass
    and inertia instead: the engine's physics model, whose beams meet `part_shapes`.
    """
    geoms = robot_geoms(role, ph)
    if slots is not None and slots < len(geoms):
        raise ValueError(f"{role}: {len(geoms)} geoms do not fit in {slots} slots")
    lines = _planar_body_head(role)
    if hull:
        lines += _hull_lines(role)
    # The parts sit in a welded child body: with hull collisions, a body whose geoms never
    # collide costs the collision pipeline almost nothing.
    lines.append(f'  <body name="{role}_parts">')
    solid = ' contype="0" conaffinity="0"' if hull else ""
    if parts == "inertial":
        lines.append("    " + parts_inertial(ph))
        geoms, slots = [], 0
    for g in geoms:
        lines.append(f'    <geom name="{g.name}" {g.attrs}{solid}/>')
    for i in range((slots or len(geoms)) - len(geoms)):
        # with brick collisions pads sit in the collision tree (one layout for every model of a
        # batch) but collide with nothing
        pad = 'contype="0" conaffinity="0"' if hull else 'contype="8" conaffinity="0"'
        lines.append(f'    <geom name="{role}_pad{i}" type="sphere" size="0.001" pos="0 0 0.05" {pad} '
                     f'density="0" rgba="0 0 0 0" group="{PAD_GROUP}"/>')
    for s in ph.sensors:
        x, y, z = s.position
        yaw = math.radians(s.yaw_deg)
        lines.append(f'    <site name="{role}_{s.id}" pos="{_f(x * CM)} {_f(y * CM)} {_f(z * CM)}" '
                     f'zaxis="{_f(math.cos(yaw))} {_f(math.sin(yaw))} 0" size="0.004" group="4"/>')
    lines.append("  </body>")
    lines.append("</body>")
    return "\n".join(lines)


def _planar_body_head(role: str) -> list[str]:
    """A robot body's opening: planar joints (x, y, yaw) and the drive site."""
    return [f'<body name="{role}">',
            f'  <joint name="{role}_x" type="slide" axis="1 0 0"/>',
            f'  <joint name="{role}_y" type="slide" axis="0 1 0"/>',
            f'  <joint name="{role}_yaw" type="hinge" axis="0 0 1"/>',
            f'  <site name="{role}_drive" pos="0 0 0" size="0.005" group="4"/>']


def _hull_lines(role: str) -> list[str]:
    return [f'  <geom name="{role}_hull" type="mesh" mesh="{role}_hull" rgba="1 1 1 0.15" density="0" '
            f'group="{HULL_GROUP}"/>']


def driven_world_xml(arena: Arena, robots: Sequence[tuple[str, Phenotype, tuple[tuple[float, float], ...]]],
                     cfg: ContestConfig) -> str:
    """An arena with any number of named robots on the engine's drives and hull collisions, for
    stepping live (the reality twin): each robot is (name, body for mass and height, outline
    in the robot frame, cm). Robots sit at the origin; poses are joint positions."""
    w, h = arena.width_cm * CM, arena.height_cm * CM
    out = [_header("gapbench-twin", cfg, w, h, (w / 2, h / 2)), "  <worldbody>",
           '    <light pos="0 0 4" dir="0 0 -1" directional="true"/>', arena_xml(arena, cfg)]
    out[1:1] = [hull_asset_xml(name, hull_outline(outline), ph.bbox[1][2]) for name, ph, outline in robots]
    for name, ph, _ in robots:
        lines = [*_planar_body_head(name), *_hull_lines(name),
                 f'  <body name="{name}_parts">', "    " + parts_inertial(ph), "  </body>", "</body>"]
        out.append("\n".join(lines))
    out += ["  </worldbody>", "  <actuator>", *(actuators_xml(n, cfg) for n, _, _ in robots), "  </actuator>",
            "</mujoco>"]
    return "\n".join(out) + "\n"


def actuators_xml(role: str, cfg: ContestConfig) -> str:
    """Velocity servos at the robot origin, in its frame: forward, sideways (held at 0), yaw rate.

    The gains are stiff (a commanded speed is 84 % reached after two physics steps of 20 ms)
    and the servos are unlimited: MuJoCo integrates them implicitly, which is stable at a
    large step only while no force limit clamps them. A robot driving into a wall is held by
    the contact, not by a motor limit. A range of `drive_kv_turn` is drawn per contest by the
    engine (`sim.world.engine.prepare`); a model built from the range itself (viewer, pictures)
    takes its geometric mean.
    """
    lo, hi = kv_turn_range(cfg)
    kv_turn = math.sqrt(lo * hi)
    return "\n".join([
        f'<velocity name="{role}_forward" site="{role}_drive" gear="1 0 0 0 0 0" kv="{cfg.drive_kv_forward:g}"/>',
        f'<velocity name="{role}_side" site="{role}_drive" gear="0 1 0 0 0 0" kv="{cfg.drive_kv_forward:g}"/>',
        f'<velocity name="{role}_turn" site="{role}_drive" gear="0 0 0 0 0 1" kv="{kv_turn:.9g}"/>',
    ])


def arena_xml(arena: Arena, cfg: ContestConfig, obstacle_slots: int | None = None) -> str:
    """Floor, four walls around [0, W] x [0, H] (inner faces) and obstacles."""
    w, h = arena.width_cm * CM, arena.height_cm * CM
    t, z = cfg.wall_thickness_cm * CM, cfg.wall_height_cm * CM
    walls = [("wall_south", w / 2, -t / 2, w / 2 + t, t / 2), ("wall_north", w / 2, h + t / 2, w / 2 + t, t / 2),
             ("wall_west", -t / 2, h / 2, t / 2, h / 2 + t), ("wall_east", w + t / 2, h / 2, t / 2, h / 2 + t)]
    lines = [f'<geom name="floor" type="plane" pos="{_f(w / 2)} {_f(h / 2)} 0" size="{_f(w / 2 + 0.5)} '
             f'{_f(h / 2 + 0.5)} 0.1" material="floor" contype="0" conaffinity="0" group="{FLOOR_GROUP}"/>']
    # a wall friction of its own: the walls' and obstacles' contacts take it (the higher priority wins)
    # (no friction at all is a frictionless contact, condim 1: a pyramidal cone of zero width is
    # degenerate, and robots pressed into such walls were thrown through them)
    fr = ("" if cfg.wall_friction == GEOM_FRICTION
          else 'condim="1" priority="1" ' if cfg.wall_friction == 0
          else f'friction="{cfg.wall_friction:g} {GEOM_FRICTION_REST}" priority="1" ')
    for name, x, y, sx, sy in walls:
        lines.append(f'<geom name="{name}" type="box" pos="{_f(x)} {_f(y)} {_f(z / 2)}" '
                     f'size="{_f(sx)} {_f(sy)} {_f(z / 2)}" {fr}rgba="0.55 0.5 0.45 1" group="{STATIC_GROUP}"/>')
    for i, ob in enumerate(arena.obstacles):
        lines.append(f'<geom name="obstacle{i}" type="box" pos="{_f(ob.center_cm[0] * CM)} {_f(ob.center_cm[1] * CM)} '
                     f'{_f(z / 2)}" size="{_f(ob.size_cm[0] / 2 * CM)} {_f(ob.size_cm[1] / 2 * CM)} {_f(z / 2)}" '
                     f'euler="0 0 {ob.yaw_deg:g}" {fr}rgba="0.45 0.42 0.40 1" group="{STATIC_GROUP}"/>')
    for i in range((obstacle_slots or 0) - len(arena.obstacles)):
        lines.append(f'<geom name="obstacle_pad{i}" type="sphere" size="0.001" pos="-1 -1 -1" contype="8" '
                     f'conaffinity="0" rgba="0 0 0 0" group="{PAD_GROUP}"/>')
    return "\n".join(lines)


def _header(name: str, cfg: ContestConfig, view_w: float, view_h: float, center: tuple[float, float]) -> str:
    extent = max(view_w, view_h, 0.5)
    return f"""<mujoco model={quoteattr(name)}>
  <compiler angle="degree" autolimits="true"/>
  <option timestep="{cfg.physics_dt_s:g}" integrator="implicitfast" gravity="0 0 -9.81"/>
  <visual>
    <global offwidth="1600" offheight="1600"/>
    <headlight ambient="0.45 0.45 0.45" diffuse="0.5 0.5 0.5"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" width="256" height="256" rgb1="0.88 0.88 0.86"
             rgb2="0.82 0.82 0.80"/>
    <material name="floor" texture="grid" texrepeat="10 10"/>
  </asset>
  <default>
    <geom friction="{GEOM_FRICTION:g} {GEOM_FRICTION_REST}" solref="0.02 1"/>
  </default>
  <statistic center="{_f(center[0])} {_f(center[1])} 0.1" extent="{_f(extent)}"/>"""


BREAK_SENSOR_DIM = 4  # contact sensor data "found force": found, then the net force (normal first)


def slot_names(role: str, ph: Phenotype, slots: int | None) -> list[str]:
    """Names of a robot's part geoms in slot order (real parts, then pads)."""
    names = [g.name for g in robot_geoms(role, ph)]
    return names + [f"{role}_pad{i}" for i in range((slots or len(names)) - len(names))]


def breakage_sensors_xml(role: str, ph: Phenotype, slots: int | None) -> str:
    """One contact sensor per part slot: whether it touches anything, and the net contact force."""
    return "\n".join(f'    <contact name="{name}_hit" geom1="{name}" data="found force" reduce="netforce" num="1"/>'
                     for name in slot_names(role, ph, slots))


def view_margin_m(cfg: ContestConfig) -> float:
    """Border around the arena in the top view (m)."""
    return 2 * cfg.wall_thickness_cm * CM + 0.1


def contest_xml(arena: Arena, pred: Phenotype, prey: Phenotype, cfg: ContestConfig,
                slots: int | None = None, obstacle_slots: int | None = None, hull: bool = True,
                parts: str = "geoms") -> str:
    """A contest world: arena, both robots, drives, and the predator-prey touch sensor.

    Robots sit at the arena origin in the model; start poses are joint positions (qpos).
    """
    w, h = arena.width_cm * CM, arena.height_cm * CM
    fovy = h + view_margin_m(cfg)
    assets = [hull_asset_xml(r, hull_outline_of(ph), ph.bbox[1][2]) for r, ph in (("pred", pred), ("prey", prey))]
    out = [_header("gapbench-contest", cfg, w, h, (w / 2, h / 2)), *(assets if hull else []), "  <worldbody>",
             '    <light pos="0 0 4" dir="0 0 -1" directional="true"/>',
             f'    <camera name="top" pos="{_f(w / 2)} {_f(h / 2)} 4" xyaxes="1 0 0 0 1 0" '
             f'projection="orthographic" fovy="{_f(fovy)}"/>',
             arena_xml(arena, cfg, obstacle_slots),
             robot_body_xml("pred", pred, slots, hull, parts), robot_body_xml("prey", prey, slots, hull, parts),
             "  </worldbody>", "  <actuator>", actuators_xml("pred", cfg), actuators_xml("prey", cfg), "  </actuator>",
             "  <sensor>", '    <contact name="touch" subtree1="pred" subtree2="prey" data="found" num="1"/>',
             *([] if hull else [breakage_sensors_xml("pred", pred, slots), breakage_sensors_xml("prey", prey, slots)]),
             "  </sensor>",
             "</mujoco>"]
    return "\n".join(out) + "\n"


def robot_xml(ph: Phenotype, cfg: ContestConfig, role: str = "pred") -> str:
    """A model of one robot on an open floor, for inspection in MuJoCo's viewer."""
    parts = [_header(f"gapbench-{ph.species}", cfg, 0.6, 0.6, (0.0, 0.0)),
             hull_asset_xml(role, hull_outline_of(ph), ph.bbox[1][2]), "  <worldbody>",
             '    <light pos="0 0 3" dir="0 0 -1" directional="true"/>',
             '    <geom name="floor" type="plane" size="1 1 0.1" material="floor" contype="0" conaffinity="0"/>',
             robot_body_xml(role, ph), "  </worldbody>", "  <actuator>", actuators_xml(role, cfg),
             "  </actuator>", "</mujoco>"]
    return "\n".join(parts) + "\n"


def compiles(xml: str) -> str | None:
    """None when MuJoCo compiles the model text, else its error message."""
    import mujoco

    try:
        mujoco.MjModel.from_xml_string(xml)
    except ValueError as exc:
        return str(exc)
    return None
