"""Contest set-up and results without MuJoCo: the arena and start draws, outcomes, trajectory files.

Frames (spec/recording.md): arena origin at the inner lower-left wall corner, x along the
width, y along the height, cm; yaw counter-clockwise from +x, degrees in files.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from sim.config import ConfigError, ContestConfig, Obstacle
from sim.envelope import TrialDraw
from sim.files import write_atomic
from sim.fitness import FitnessBreakdown
from sim.phenotype import Phenotype

ROLES = ("pred", "prey")


@dataclass(frozen=True, kw_only=True)
class Arena:
    """One trial's arena: inner wall lengths (cm) and obstacles."""

    width_cm: float
    height_cm: float
    obstacles: tuple[Obstacle, ...] = ()


@dataclass(frozen=True, kw_only=True)
class Pose:
    """A robot pose in the arena frame (cm, degrees)."""

    x_cm: float
    y_cm: float
    yaw_deg: float


def robot_radius_cm(ph: Phenotype) -> float:
    """Radius of the smallest circle about the robot origin containing its outline."""
    return max(math.hypot(x, y) for x, y in ph.footprint)


def draw_arena(cfg: ContestConfig, rng: np.random.Generator) -> Arena:
    """Wall lengths uniform in the configured ranges (the thesis's implementation aspect)."""
    w = float(rng.uniform(*cfg.arena_width_cm)) if cfg.arena_width_cm[0] < cfg.arena_width_cm[1] \
        else cfg.arena_width_cm[0]
    h = float(rng.uniform(*cfg.arena_height_cm)) if cfg.arena_height_cm[0] < cfg.arena_height_cm[1] \
        else cfg.arena_height_cm[0]
    return Arena(width_cm=w, height_cm=h, obstacles=cfg.obstacles)


def _clear_of_obstacle(x: float, y: float, r: float, ob: Obstacle) -> bool:
    c, s = math.cos(math.radians(ob.yaw_deg)), math.sin(math.radians(ob.yaw_deg))
    dx, dy = x - ob.center_cm[0], y - ob.center_cm[1]
    lx, ly = c * dx + s * dy, -s * dx + c * dy
    qx = max(abs(lx) - ob.size_cm[0] / 2, 0.0)
    qy = max(abs(ly) - ob.size_cm[1] / 2, 0.0)
    return math.hypot(qx, qy) > r


def draw_start_poses(arena: Arena, radii_cm: tuple[float, float], clearance_cm: float,
                     rng: np.random.Generator, tries: int = 2000) -> tuple[Pose, Pose]:
    """Uniform positions and headings; outlines clear of walls, obstacles and each other.

    Raises:
        ConfigError: when the robots do not fit (after `tries` draws).
    """
    poses: list[Pose] = []
    for _ in range(tries):
        poses.clear()
        for r in radii_cm:
            m = r + clearance_cm
            if arena.width_cm <= 2 * m or arena.height_cm <= 2 * m:
                raise ConfigError(f"arena {arena.width_cm:g} x {arena.height_cm:g} cm is too small "
                                  f"for a robot of radius {r:.1f} cm")
            x = float(rng.uniform(m, arena.width_cm - m))
            y = float(rng.uniform(m, arena.height_cm - m))
            poses.append(Pose(x_cm=x, y_cm=y, yaw_deg=float(rng.uniform(-180.0, 180.0))))
        ok = all(_clear_of_obstacle(p.x_cm, p.y_cm, r + clearance_cm, ob)
                 for p, r in zip(poses, radii_cm) for ob in arena.obstacles)
        a, b = poses
        if ok and math.hypot(a.x_cm - b.x_cm, a.y_cm - b.y_cm) > sum(radii_cm) + clearance_cm:
            return a, b
    raise ConfigError(f"cannot place both robots in a {arena.width_cm:g} x {arena.height_cm:g} cm arena "
                      f"with the configured obstacles and start_clearance_cm")


@dataclass(frozen=True, kw_only=True)
class RobotLog:
    """What one robot saw and did.

    Attributes:
        role: "pred" or "prey".
        draw: the per-trial envelope draws.
        update_t_s: time of each controller update (s).
        raw: readings as delivered to the controller at each update, (U, 9) int in the
            channel order IR1..IR4, Brush1..Brush4, Hall (IR 0..255).
        commands: motor commands chosen at each update, (U, 2) int codes [left, right]
            (-1 slowreverse, 0 stop, 2 fastforward, ... see sim.controller).
        ir_distance_cm: beam distance each IR reading was drawn from (U, 4); inf = nothing hit.
        broken_bricks: build steps of bricks that broke off (breakage option).
    """

    role: str
    draw: TrialDraw
    update_t_s: np.ndarray
    raw: np.ndarray
    commands: np.ndarray
    ir_distance_cm: np.ndarray
    broken_bricks: tuple[int, ...] = ()


@dataclass(frozen=True, kw_only=True)
class ContestResult:
    """One contest: outcome, trajectories on the control-step grid, sensor/motor logs, fitness.

    Attributes:
        seed: the contest's seed.
        arena: the trial's arena.
        t_s: control-step times (s), (N,), from 0; the last sample is at the catch if any.
        poses: (N, 2, 3) [x_cm, y_cm, yaw_deg] of pred (index 0) and prey (index 1).
        caught: whether predator and prey touched.
        catch_time_s: when they first touched (s), or None.
        steps: control steps simulated.
        fitness: the thesis's scores from the trajectories and the catch.
        robots: (pred log, prey log).
    """

    seed: int
    arena: Arena
    t_s: np.ndarray
    poses: np.ndarray
    caught: bool
    catch_time_s: float | None
    steps: int
    fitness: FitnessBreakdown
    robots: tuple[RobotLog, RobotLog]

    def summary(self) -> dict[str, Any]:
        """The outcome as JSON-ready data (the `contest --json` object)."""
        f = self.fitness
        return {
            "caught": self.caught,
            "catch_time_s": None if self.catch_time_s is None else round(self.catch_time_s, 6),
            "steps": self.steps,
            "fitness": {"predator": f.predator, "prey": f.prey},
            "seed": self.seed,
            "arena_cm": [round(self.arena.width_cm, 3), round(self.arena.height_cm, 3)],
            "start": {role: {"x_cm": round(float(self.poses[0, i, 0]), 3), "y_cm": round(float(self.poses[0, i, 1]), 3),
                             "yaw_deg": round(float(self.poses[0, i, 2]), 3)} for i, role in enumerate(ROLES)},
            "terms": {"stalking_seconds": f.stalking_seconds, "avoiding_seconds": f.avoiding_seconds,
                      "predator_moving_seconds": f.predator_moving_seconds,
                      "prey_moving_seconds": f.prey_moving_seconds, "seconds": f.seconds},
            "draws": {log.role: {"actuation_latency_s": log.draw.actuation_latency_s,
                                 "ir_latency_s": log.draw.ir_latency_s, "brush_latency_s": log.draw.brush_latency_s,
                                 "ir_max_range_cm": log.draw.ir_max_range_cm,
                                 "control_period_s": log.draw.control_period_s,
                                 **_extension_draws(log.draw)}
                      for log in self.robots},
            "broken_bricks": {log.role: list(log.broken_bricks) for log in self.robots},
        }

    def trajectory_csv(self) -> str:
        """`t_s,robot,x_cm,y_cm,yaw_deg` per control step and robot."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["t_s", "robot", "x_cm", "y_cm", "yaw_deg"])
        for k, t in enumerate(self.t_s):
            for i, role in enumerate(ROLES):
                x, y, yaw = self.poses[k, i]
                w.writerow([f"{t:.4f}", role, f"{x:.4f}", f"{y:.4f}", f"{yaw:.4f}"])
        return buf.getvalue()

    def write_trajectory(self, path: str) -> None:
        """Write the trajectory CSV atomically."""
        write_atomic(path, self.trajectory_csv().encode("utf-8"))


def wrap_deg(a: np.ndarray) -> np.ndarray:
    """Angles into [-180, 180)."""
    return (np.asarray(a) + 180.0) % 360.0 - 180.0


def _extension_draws(d: TrialDraw) -> dict[str, Any]:
    """The draws of the envelope's extensions, when it gave them (docs/envelope.md)."""
    out: dict[str, Any] = {}
    if d.actuation_time_constant_s > 0:
        out["actuation_time_constant_s"] = d.actuation_time_constant_s
    if math.isfinite(d.actuation_accel_cm_s2):
        out["actuation_accel_cm_s2"] = d.actuation_accel_cm_s2
    if d.motor_speed_scale != 1.0:
        out["motor_speed_scale"] = d.motor_speed_scale
    if d.ir_delay_s is not None:
        out.update(ir_delay_s=d.ir_delay_s, ir_refresh_s=d.ir_refresh_s, ir_phase_s=list(d.ir_phase_s))
    if d.ir_robot_factor != 1.0:
        out["ir_robot_factor"] = d.ir_robot_factor
    if d.ir_robot_max_range_cm is not None:
        out["ir_robot_max_range_cm"] = d.ir_robot_max_range_cm
    if d.ir_incidence_exponent > 0:
        out["ir_incidence_exponent"] = d.ir_incidence_exponent
    if d.ir_beam_half_angle_deg is not None:
        out["ir_beam_half_angle_deg"] = d.ir_beam_half_angle_deg
    return out
