"""The simulator's MuJoCo model of arena, bodies and drives, stepped live (the reality twin's physics).

It is here because the world subpackage is the only place that imports MuJoCo; the twin
(`bench.twin.world`) drives it.

Each robot is the engine's planar body (x, y, yaw joints) with its collision prism, its
parts' mass and inertia, and the engine's velocity servos (forward, sideways held at 0, yaw
rate), so pushing, blocking and contact with walls, obstacles and the other robot are the
simulator's. The twin sets the drive set-points from what the boards say (after the reality
profile's dead time, lag and slip) and steps MuJoCo up to the wall-clock time.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import mujoco
import numpy as np

from sim.config import ContestConfig, Obstacle
from sim.contest import Arena
from sim.envelope import Envelope
from sim.genome.model import Controller, Genome
from sim.phenotype import Phenotype, phenotype
from sim.world.engine import ContestBatch
from sim.world.mjcf import CM, driven_world_xml


def bare_chassis(species: str = "predator") -> Phenotype:
    """The body of a robot with no bricks: the chassis alone."""
    return phenotype(Genome(species=species, chassis=(), controller=Controller(hidden=(), outputs=())))


class TwinPhysics:
    """One MuJoCo world; not thread-safe (the twin's world holds its lock around every call)."""

    def __init__(
        self,
        arena_cm: tuple[float, float],
        obstacles: Sequence[Obstacle],
        robots: Sequence[tuple[str, Phenotype, tuple[tuple[float, float], ...]]],
        cfg: ContestConfig | None = None,
    ):
        self.cfg = cfg or ContestConfig()  # the contest's physics step: the twin moves exactly as the engine
        arena = Arena(width_cm=arena_cm[0], height_cm=arena_cm[1], obstacles=tuple(obstacles))
        self.xml = driven_world_xml(arena, robots, self.cfg)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.qadr: dict[str, int] = {}
        self.dadr: dict[str, int] = {}
        self.act: dict[str, tuple[int, int, int]] = {}
        for name, _, _ in robots:
            j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"{name}_x")
            self.qadr[name] = int(m.jnt_qposadr[j])  # x, y, yaw are consecutive
            self.dadr[name] = int(m.jnt_dofadr[j])
            act = mujoco.mjtObj.mjOBJ_ACTUATOR
            ids = [mujoco.mj_name2id(m, act, f"{name}_{a}") for a in ("forward", "side", "turn")]
            self.act[name] = (ids[0], ids[1], ids[2])
        self.t: float | None = None  # wall-clock time of the physics state
        mujoco.mj_forward(m, self.data)

    def place(self, name: str, pose: np.ndarray, speed_cm_s: float = 0.0, yaw_rate_rad_s: float = 0.0) -> None:
        """Put a robot at (x cm, y cm, yaw rad), at rest or moving ahead at a speed and turn rate."""
        q, d = self.qadr[name], self.dadr[name]
        self.data.qpos[q : q + 3] = [pose[0] * CM, pose[1] * CM, pose[2]]
        v = speed_cm_s * CM
        self.data.qvel[d : d + 3] = [v * math.cos(pose[2]), v * math.sin(pose[2]), yaw_rate_rad_s]
        mujoco.mj_forward(self.model, self.data)

    def drive(self, name: str, forward_cm_s: float, yaw_rate_rad_s: float) -> None:
        """The drive set-points (robot frame) from now on."""
        f, s, y = self.act[name]
        self.data.ctrl[f] = forward_cm_s * CM
        self.data.ctrl[s] = 0.0
        self.data.ctrl[y] = yaw_rate_rad_s

    def advance(self, t: float) -> None:
        """Step MuJoCo to the physics step nearest time t (s; the first call only sets the clock).

        Set-points given after this call act from that step on, so a command's timing is off by
        at most half a step either way (the engine resolves its latencies to steps too)."""
        if self.t is None:
            self.t = t
            return
        dt = self.cfg.physics_dt_s
        n = int(math.floor((t - self.t) / dt + 0.5))
        if n > 200:  # the world thread stalled (a paused process): do not replay seconds at once
            self.t = t - 200 * dt
            n = 200
        for _ in range(max(n, 0)):
            mujoco.mj_step(self.model, self.data)
        self.t += max(n, 0) * dt

    def pose(self, name: str, t: float | None = None) -> np.ndarray:
        """(x cm, y cm, yaw rad in [-pi, pi)) at time t: the physics state carried by its velocity
        over the (under half a step) difference from the state's time, so motion looks smooth."""
        q, d = self.qadr[name], self.dadr[name]
        x, y, yaw = self.data.qpos[q : q + 3]
        if t is not None and self.t is not None:
            vx, vy, w = self.data.qvel[d : d + 3]
            h = t - self.t
            x, y, yaw = x + vx * h, y + vy * h, yaw + w * h
        return np.array([x / CM, y / CM, (yaw + math.pi) % (2 * math.pi) - math.pi])


class EngineSensing:
    """The simulator's own beams for a predator and a prey: what each IR beam (axis and cone rays)
    and each brush wire meets, walls analytically, obstacles through MuJoCo, the other robot's
    parts through the engine's ray tests. Distances only; the twin applies its reality's timing,
    response and noise."""

    ROLES = ("pred", "prey")

    def __init__(
        self,
        arena_cm: tuple[float, float],
        obstacles: Sequence[Obstacle],
        genomes: dict[str, Genome],
        reality: Envelope,
        cfg: ContestConfig | None = None,
    ):
        base = cfg or ContestConfig()
        w, h = arena_cm
        self.cfg = dataclasses.replace(
            base, arena_width_cm=(w, w), arena_height_cm=(h, h), obstacles=tuple(obstacles), steps=1
        )
        # the reality's own range sets the beams' length (its envelope has low == high)
        self.batch = ContestBatch([(genomes["pred"], genomes["prey"])], self.cfg, (reality, reality), [0])

    def distances(self, poses: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """Per role: IR distances (4,) and brush distances (4,) in cm (inf: nothing within reach),
        channel order IR1..IR4 and Brush1..Brush4, for poses (x cm, y cm, yaw rad)."""
        p = np.array([[[poses[r][0] * CM, poses[r][1] * CM, poses[r][2]] for r in self.ROLES]])
        ir, br = self.batch.sense_at(p)
        return ({r: ir[0, k] for k, r in enumerate(self.ROLES)}, {r: br[0, k] for k, r in enumerate(self.ROLES)})

    def surfaces(self, poses: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], ...]:
        """As `distances`, plus per role whether each IR sensor's nearest ray meets the other robot (4,)
        and the cosine of its angle of incidence where it meets an arena wall (4,; 1 elsewhere)."""
        p = np.array([[[poses[r][0] * CM, poses[r][1] * CM, poses[r][2]] for r in self.ROLES]])
        ir, br, robot, cos_walls = self.batch.sense_surfaces_at(p)
        return tuple({r: a[0, k] for k, r in enumerate(self.ROLES)} for a in (ir, br, robot, cos_walls))
