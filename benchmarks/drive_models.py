"""Drive model choice: the planar servo base against a wheeled free body, at several time steps.

    .venv/bin/python benchmarks/drive_models.py

For each model and time step, drives the standard predator's chassis straight at 33 cm/s on
both wheels for 10 s, then spins it (left wheel -33, right +33 cm/s: 6 rad/s) for 5 s, and
prints the measured speed and spin rate, whether the simulation stayed sane (no MuJoCo
instability warning, finite, upright, on the floor) and the cost in ms per simulated minute (one
robot, no walls). Last line: one JSON object.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import mujoco
import numpy as np

from sim.config import ContestConfig
from sim.genome.xmlio import read_genome
from sim.phenotype import phenotype
from sim.world.mjcf import robot_xml

DATA = Path(__file__).resolve().parent.parent / "tests" / "data"
V = 0.33  # m/s
BASE = 0.11  # m


def wheeled_xml(dt: float) -> str:
    """The chassis as a free body on two velocity-driven hinge wheels and a dolly sphere, contacts on the floor."""
    return f"""<mujoco><option timestep="{dt}" integrator="implicitfast"/>
<worldbody><geom type="plane" size="5 5 0.1" friction="1 0.005 0.0001"/>
<body name="r" pos="0 0 0.05"><freejoint/>
 <geom type="box" size="0.08 0.04 0.03" pos="0 0 0.02" density="700"/>
 <geom type="box" size="0.08 0.14 0.005" pos="0 0 0.055" density="500"/>
 <geom type="sphere" size="0.015" pos="-0.155 0 -0.035" friction="0 0 0" density="500"/>
 <body name="wl" pos="0 0.055 0"><joint name="jl" type="hinge" axis="0 1 0"/>
  <geom type="cylinder" size="0.05 0.01" zaxis="0 1 0" density="900" friction="1 0.005 0.0001"/></body>
 <body name="wr" pos="0 -0.055 0"><joint name="jr" type="hinge" axis="0 1 0"/>
  <geom type="cylinder" size="0.05 0.01" zaxis="0 1 0" density="900" friction="1 0.005 0.0001"/></body>
</body></worldbody>
<actuator><velocity joint="jl" kv="2"/><velocity joint="jr" kv="2"/></actuator></mujoco>"""


def run(model: mujoco.MjModel, set_speed, dt: float, pose, yaw_rate_of) -> dict:
    data = mujoco.MjData(model)
    n1, n2 = round(10 / dt), round(5 / dt)
    t0 = time.perf_counter()
    set_speed(data, V, V)
    for _ in range(n1):
        mujoco.mj_step(model, data)
    x1, y1, _ = pose(data)
    set_speed(data, -V, V)
    rates = []
    for i in range(n2):
        mujoco.mj_step(model, data)
        if i >= round(1 / dt):
            rates.append(yaw_rate_of(data))
    wall = time.perf_counter() - t0
    z = pose(data)[2]
    unstable = data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0
    upright = data.xmat[1][8] > 0.9  # the robot body's z axis still points up
    sane = bool(not unstable and upright and np.all(np.isfinite(data.qpos)) and abs(z) < 0.02)
    yaw_rate = float(np.mean(rates))
    return {"speed_cm_s": round(math.hypot(x1, y1) / 10 * 100, 2), "spin_rad_s": round(yaw_rate, 3),
            "sane": sane, "ms_per_sim_minute": round(wall / 15 * 60 * 1000, 1)}


def main() -> None:
    ph = phenotype(read_genome(DATA / "standard-predator-20.xml"))
    rows = {}
    for dt in (0.02, 0.01):
        m = mujoco.MjModel.from_xml_string(robot_xml(ph, ContestConfig(physics_dt_s=dt)))

        def planar_speed(d, vl, vr):
            d.ctrl[:] = [(vl + vr) / 2, 0.0, (vr - vl) / BASE]

        rows[f"planar servo base, dt {dt}"] = run(m, planar_speed, dt, lambda d: (d.qpos[0], d.qpos[1], 0.0),
                                                  lambda d: d.qvel[2])
    for dt in (0.02, 0.005, 0.002):
        m = mujoco.MjModel.from_xml_string(wheeled_xml(dt))

        def wheel_speed(d, vl, vr):
            d.ctrl[:] = [vl / 0.05, vr / 0.05]

        rows[f"wheels with floor contacts, dt {dt}"] = run(
            m, wheel_speed, dt, lambda d: (d.qpos[0], d.qpos[1], d.qpos[2] - 0.05), lambda d: d.qvel[5])
    for name, r in rows.items():
        print(f"{name:40s} speed {r['speed_cm_s']:>6} cm/s (33)  spin {r['spin_rad_s']:>6} rad/s (6.0)  "
              f"sane {r['sane']!s:5}  "
              f"{r['ms_per_sim_minute']:>7} ms per simulated minute")
    print(json.dumps(rows))


if __name__ == "__main__":
    main()
