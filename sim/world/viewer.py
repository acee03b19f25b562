"""MuJoCo's interactive viewer on a contest's start (needs a display)."""

from __future__ import annotations

import math

from sim.config import ContestConfig
from sim.contest import Arena, Pose
from sim.phenotype import Phenotype
from sim.world.mjcf import CM, contest_xml


def view_start(arena: Arena, phenos: tuple[Phenotype, Phenotype], start: tuple[Pose, Pose],
               cfg: ContestConfig) -> None:
    """Open the viewer (blocks until it is closed); group 3 shows the floor."""
    import mujoco
    import mujoco.viewer

    model = mujoco.MjModel.from_xml_string(contest_xml(arena, phenos[0], phenos[1], cfg))
    data = mujoco.MjData(model)
    data.qpos[:] = [v for p in start for v in (p.x_cm * CM, p.y_cm * CM, math.radians(p.yaw_deg))]
    mujoco.viewer.launch(model, data)
