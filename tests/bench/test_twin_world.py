"""The twin's world obeys its reality profile: speeds, dead time, IR sample-and-hold and delay, walls."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from bench.realities import read_reality
from bench.twin.world import TwinRobot, TwinWorld
from calibration.recording import SensorMount
from calibration.synth import default_robot


def world(reality_name: str = "thesis-like", **unmodelled: float) -> tuple[TwinWorld, dict[str, tuple[str, str]]]:
    real = read_reality(reality_name)
    if unmodelled:
        real = dataclasses.replace(real, unmodelled={**real.unmodelled, **unmodelled})
    spec = dataclasses.replace(default_robot("pred", 10), sensors=(SensorMount("IR1", "ir", (8.0, 0.0), 0.0),))
    words = {"pred": ("stop", "stop")}
    robot = TwinRobot(spec, np.array([100.0, 140.0, 0.0]), motors=lambda: words["pred"])
    return TwinWorld(real, [robot], (325.0, 280.0), seed=1), words


def run(w: TwinWorld, t0: float, t1: float, dt: float = 0.005) -> float:
    t = t0
    while t < t1:
        w.step(t)
        t += dt
    return t


def test_wheels_follow_commands_after_the_dead_time_at_the_profiles_speed() -> None:
    w, words = world(motor_time_constant_s=0.0)
    real = w.env
    run(w, 0.0, 1.0)
    words["pred"] = ("fastforward", "fastforward")
    run(w, 1.0, 1.0 + real.actuation_latency_s.estimate - 0.01)
    assert abs(w.poses()["pred"][0] - 100.0) < 0.05  # not yet moving
    x0 = w.poses()["pred"][0]
    run(w, 1.0 + real.actuation_latency_s.estimate + 0.05, 2.0 + real.actuation_latency_s.estimate + 0.05)
    p = w.poses()["pred"]
    ff = real.motor_speed_cm_s
    v = (ff["left"]["fastforward"].estimate + ff["right"]["fastforward"].estimate) / 2
    assert abs(math.hypot(p[0] - 100, p[1] - 140) - (x0 - 100) - v * 1.05) < 1.0  # ~1 s of driving more


def test_ir_readings_are_held_and_delayed() -> None:
    w, words = world()
    real = w.env
    w.place({"pred": (325.0 - 8 - 20.0, 140.0, 0.0)})  # the sensor 20 cm from the wall: in range
    t = run(w, 0.0, 1.0)
    seen = []
    while t < 3.0:
        w.step(t)
        seen.append((t, w.readings("pred")[0][0]))
        t += 0.005
    vals = np.array([v for _, v in seen])
    assert (vals > 0).all()
    changes = np.flatnonzero(np.diff(vals) != 0)
    gaps = np.diff(np.array([seen[i + 1][0] for i in changes]))
    assert abs(np.median(gaps) - real.unmodelled["ir_refresh_s"]) <= 0.006
    # move out of range: the reading drops to 0 only after the delay
    w.place({"pred": (150.0, 140.0, 0.0)})
    t_move = t
    while w.readings("pred")[0][0] != 0:
        w.step(t)
        t += 0.005
    delay, refresh = real.ir_latency_s.estimate, real.unmodelled["ir_refresh_s"]
    assert delay - 0.01 <= t - t_move <= delay + refresh + 0.02


def test_walls_stop_the_robot_and_slip_slows_it() -> None:
    w, words = world(motor_time_constant_s=0.0)
    words["pred"] = ("fastforward", "fastforward")
    run(w, 0.0, 12.0)
    x = w.poses()["pred"][0]
    assert x < 325.0 - 8.0  # its nose stays inside the wall
    slow, words2 = world(motor_time_constant_s=0.0, wheel_slip=0.4)
    fast, words3 = world(motor_time_constant_s=0.0)
    for ww, wd in ((slow, words2), (fast, words3)):
        wd["pred"] = ("slowforward", "slowforward")
        run(ww, 0.0, 3.0)
    assert slow.poses()["pred"][0] - 100 < 0.9 * (fast.poses()["pred"][0] - 100)


def test_a_robot_driving_into_a_wall_at_an_angle_slides_along_it() -> None:
    w, words = world(motor_time_constant_s=0.0)
    w.place({"pred": (100.0, 200.0, 70.0)})
    words["pred"] = ("slowforward", "slowforward")
    run(w, 0.0, 4.0)
    p0 = w.poses()["pred"].copy()
    run(w, 4.0, 8.0)
    p1 = w.poses()["pred"]
    assert p1[1] < 280.0 and p0[1] > 250.0 and abs(p1[0] - p0[0]) > 5.0  # at the top wall, still moving along it
