"""Contest configuration: a frozen dataclass with units in the field names, loaded from TOML."""

from __future__ import annotations

import dataclasses
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sim.errors import SimError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

SEMANTICS = ("cpl", "float")
IR_MAPPINGS = ("linear", "three-level")
FITNESS_FORMS = ("final", "exp1")
BREAKAGE_RULES = ("off", "contact", "force")


class ConfigError(SimError, ValueError):
    """A bad configuration value; the message names the file, the field and the value."""


@dataclass(frozen=True, kw_only=True)
class Obstacle:
    """A box standing on the arena floor (arena frame, cm, degrees)."""

    center_cm: tuple[float, float]
    size_cm: tuple[float, float]
    yaw_deg: float = 0.0


GEOM_FRICTION = 0.4  # every geom's sliding friction coefficient (sim.world.mjcf's default class)
WALL_FRICTION_MIN = 0.001  # the least wall_friction above 0 (below it MuJoCo's friction cone degenerates)


@dataclass(frozen=True, kw_only=True)
class ContestConfig:
    """Everything about a contest that is not the robots or the noise envelope.

    Attributes:
        steps: control steps per contest (the thesis: 600).
        step_s: length of a control step (s); trajectories and fitness use this grid.
        physics_dt_s: MuJoCo time step (s); latencies are resolved to it.
        semantics: controller arithmetic, "cpl" (what the board runs) or "float".
        ir_mapping: raw IR -> network input, "linear" (raw/255, Appendix B) or "three-level".
        fitness_form: "final" (Tables 3.8/3.9) or "exp1".
        arena_width_cm, arena_height_cm: inner wall lengths drawn uniformly per trial
            (the thesis: 325 +- 100 and 280 +- 100); equal bounds fix the size.
        wall_height_cm, wall_thickness_cm: the walls' size.
        obstacles: boxes in the arena (same in every trial).
        start_clearance_cm: minimum gap between a robot's outline and a wall, an obstacle or
            the other robot at the start.
        ir_cone_half_angle_deg: half-angle of the IR beam cone.
        ir_cone_rays: rays per IR beam: 1 (axis only), 5 (axis + 4 at the cone's edge,
            up/down/left/right) or 9 (+ the 4 diagonals).
        hall_window_s, hall_threshold_cm: Hall reads 1 when the robot moved less than the
            threshold over the last window.
        drive_kv_forward: gain of the forward and sideways velocity servos (N per m/s).
        drive_kv_turn: gain of the yaw-rate servo (N m per rad/s): a number, or [low, high]
            drawn log-uniformly per contest (how a robot pressed against a wall or the other
            robot turns: at 4 the contact's friction holds it, at 40 it turns with its wheels;
            `benchmarks/wall_contact.py`). A range makes that unmodelled behaviour noise.
        breakage: "off", "contact" (a brick touched by a wall, an obstacle or the other robot
            breaks off with everything built on it; a touched sensor base loses its sensor) or
            "force" (the same when the net contact force exceeds breakage_force_n). With
            breakage on, every part collides on its own (no hull prism), which is slower.
        breakage_force_n: contact force (N) that breaks a part under "force".
        wall_friction: sliding friction coefficient of a robot against the walls and obstacles
            (0 to 2). At the default, 0.4, it is every geom's own, the friction the robots have
            always had there; another value is given to the walls and obstacles alone, and
            their contacts with the robots take it (MuJoCo's geom priority). 0 makes them
            frictionless, as the independent world's walls are (a contact without friction
            terms, MuJoCo's condim 1); values between 0 and 0.001 are refused, since their
            friction cone degenerates.
    """

    steps: int = 600
    step_s: float = 0.1
    physics_dt_s: float = 0.02
    semantics: str = "cpl"
    ir_mapping: str = "linear"
    fitness_form: str = "final"
    arena_width_cm: tuple[float, float] = (225.0, 425.0)
    arena_height_cm: tuple[float, float] = (180.0, 380.0)
    wall_height_cm: float = 30.0
    wall_thickness_cm: float = 2.0
    obstacles: tuple[Obstacle, ...] = ()
    start_clearance_cm: float = 10.0
    ir_cone_half_angle_deg: float = 10.0
    ir_cone_rays: int = 5
    hall_window_s: float = 1.0
    hall_threshold_cm: float = 1.0
    drive_kv_forward: float = 100.0
    drive_kv_turn: float | tuple[float, float] = 4.0
    breakage: str = "off"
    breakage_force_n: float = 5.0
    wall_friction: float = GEOM_FRICTION

    def __post_init__(self) -> None:
        check_config(self, "<config>")

    def to_dict(self) -> dict[str, Any]:
        """The config as the TOML-like table `config_from_dict` reads (lists, not tuples)."""
        doc = dataclasses.asdict(self)
        doc["arena_width_cm"] = list(self.arena_width_cm)
        doc["arena_height_cm"] = list(self.arena_height_cm)
        if isinstance(self.drive_kv_turn, tuple):
            doc["drive_kv_turn"] = list(self.drive_kv_turn)
        doc["obstacles"] = [{"center_cm": list(o.center_cm), "size_cm": list(o.size_cm), "yaw_deg": o.yaw_deg}
                            for o in self.obstacles]
        return doc

    @property
    def substeps(self) -> int:
        """Physics steps per control step."""
        return max(1, round(self.step_s / self.physics_dt_s))

    @property
    def duration_s(self) -> float:
        """Nominal contest length (s)."""
        return self.steps * self.step_s


def _fail(source: str, name: str, value: object, reason: str) -> ConfigError:
    return ConfigError(f"{source}: field {name} = {value!r}: {reason}")


def check_config(cfg: ContestConfig, source: str) -> None:
    """Refuse impossible values, naming the field."""
    def positive(name: str) -> None:
        v = getattr(cfg, name)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise _fail(source, name, v, "must be a positive number")

    for name in ("step_s", "physics_dt_s", "wall_height_cm", "wall_thickness_cm", "hall_window_s",
                 "drive_kv_forward", "breakage_force_n"):
        positive(name)
    kv = cfg.drive_kv_turn
    if isinstance(kv, tuple):
        if not (len(kv) == 2 and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                                     for v in kv) and 0 < kv[0] <= kv[1]):
            raise _fail(source, "drive_kv_turn", list(kv), "needs 0 < low <= high (N m per rad/s)")
    else:
        positive("drive_kv_turn")
    wf = cfg.wall_friction
    if isinstance(wf, bool) or not isinstance(wf, (int, float)) or not (math.isfinite(wf) and 0 <= wf <= 2):
        raise _fail(source, "wall_friction", wf, "must be a number within [0, 2]")
    if 0 < wf < WALL_FRICTION_MIN:
        raise _fail(source, "wall_friction", wf, f"must be 0 (frictionless) or at least {WALL_FRICTION_MIN:g}: "
                    "a friction cone this narrow is degenerate and throws robots through the walls")
    if isinstance(cfg.steps, bool) or not isinstance(cfg.steps, int) or cfg.steps < 1:
        raise _fail(source, "steps", cfg.steps, "must be an integer >= 1")
    if cfg.physics_dt_s > cfg.step_s:
        raise _fail(source, "physics_dt_s", cfg.physics_dt_s, f"must not exceed step_s ({cfg.step_s})")
    if abs(cfg.step_s / cfg.physics_dt_s - round(cfg.step_s / cfg.physics_dt_s)) > 1e-6:
        raise _fail(source, "physics_dt_s", cfg.physics_dt_s, f"must divide step_s ({cfg.step_s})")
    for name, choices in (("semantics", SEMANTICS), ("ir_mapping", IR_MAPPINGS),
                          ("fitness_form", FITNESS_FORMS), ("breakage", BREAKAGE_RULES)):
        if getattr(cfg, name) not in choices:
            raise _fail(source, name, getattr(cfg, name), f"must be one of {', '.join(choices)}")
    for name in ("arena_width_cm", "arena_height_cm"):
        lo, hi = getattr(cfg, name)
        if not (math.isfinite(lo) and math.isfinite(hi) and 60.0 <= lo <= hi):
            raise _fail(source, name, [lo, hi], "needs 60 <= low <= high (cm)")
    for name in ("start_clearance_cm", "hall_threshold_cm", "ir_cone_half_angle_deg"):
        v = getattr(cfg, name)
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
            raise _fail(source, name, v, "must be a number >= 0")
    if cfg.ir_cone_half_angle_deg >= 60:
        raise _fail(source, "ir_cone_half_angle_deg", cfg.ir_cone_half_angle_deg, "must be < 60")
    if cfg.ir_cone_rays not in (1, 5, 9):
        raise _fail(source, "ir_cone_rays", cfg.ir_cone_rays, "must be 1, 5 or 9")
    for i, ob in enumerate(cfg.obstacles):
        if min(ob.size_cm) <= 0:
            raise _fail(source, f"obstacles[{i}].size_cm", list(ob.size_cm), "sizes must be > 0")


def typed_value(source: str, name: str, value: Any, default: Any) -> Any:
    """A table value checked against the type of its field's default (an int is accepted for a float)."""
    if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if type(value) is not type(default):
        raise _fail(source, name, value, f"must be of type {type(default).__name__}")
    return value


def _pair(source: str, name: str, value: Any) -> tuple[float, float]:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return (float(value), float(value))
    if (isinstance(value, list) and len(value) == 2
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
        return (float(value[0]), float(value[1]))
    raise _fail(source, name, value, "must be a number or [low, high]")


def config_from_dict(doc: dict[str, Any], source: str = "<config>") -> ContestConfig:
    """Build a config from a TOML table (the `[contest]` table or the document itself)."""
    table = doc.get("contest", doc)
    if not isinstance(table, dict):
        raise _fail(source, "contest", table, "must be a table")
    known = {f.name: f for f in dataclasses.fields(ContestConfig)}
    kwargs: dict[str, Any] = {}
    for key, value in table.items():
        if key not in known:
            raise _fail(source, key, value, f"unknown field (known: {', '.join(sorted(known))})")
        if key in ("arena_width_cm", "arena_height_cm") or (key == "drive_kv_turn" and isinstance(value, list)):
            kwargs[key] = _pair(source, key, value)  # drive_kv_turn: a number is typed below
        elif key == "obstacles":
            if not isinstance(value, list):
                raise _fail(source, key, value, "must be a list of tables")
            obs = []
            for i, o in enumerate(value):
                try:
                    obs.append(Obstacle(center_cm=_pair(source, f"obstacles[{i}].center_cm", o["center_cm"]),
                                        size_cm=_pair(source, f"obstacles[{i}].size_cm", o["size_cm"]),
                                        yaw_deg=float(o.get("yaw_deg", 0.0))))
                except (KeyError, TypeError, ValueError) as exc:
                    raise _fail(source, f"obstacles[{i}]", o, f"needs center_cm and size_cm ({exc})") from None
            kwargs[key] = tuple(obs)
        else:
            kwargs[key] = typed_value(source, key, value, known[key].default)
    try:
        cfg = ContestConfig(**kwargs)
    except ConfigError as exc:
        raise ConfigError(str(exc).replace("<config>", source, 1)) from None
    return cfg


def kv_turn_range(cfg: ContestConfig) -> tuple[float, float]:
    """`drive_kv_turn` as (low, high); equal bounds for a number."""
    kv = cfg.drive_kv_turn
    return (float(kv[0]), float(kv[1])) if isinstance(kv, tuple) else (float(kv), float(kv))


def draw_kv_turn(cfg: ContestConfig, rng: np.random.Generator) -> float:
    """One contest's yaw-servo gain: log-uniform in a range (one draw from `rng`); a number or
    equal bounds take no draw, so contests without a range draw as they always did."""
    lo, hi = kv_turn_range(cfg)
    return lo if lo >= hi else float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def read_config(path: str | Path) -> ContestConfig:
    """Read a TOML experiment file's `[contest]` table."""
    p = Path(path)
    try:
        doc = tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read file: {exc.strerror or exc}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from None
    return config_from_dict(doc, str(p))
