"""The fits' beams against the simulator's (issue 18's "one beam model").

Truth: the simulator's own sensing (`sim.world.live.EngineSensing`: walls analytically, obstacles
through MuJoCo's ray casts, the cone's axis and edge rays), a separate implementation from the
fits' 2-D ray casts (`calibration.geometry.beam_distances`). Where they mean the same thing, the
arena's walls and obstacles, they must agree to a micrometre on every IR channel, so the ranges
and response tables the fits measure are the distances the simulator will compute. (The other
robot is a footprint outline to the fits and 3-D parts to the simulator: those differ, see
docs/calibration.md, and are not compared here.) With seed 4 about 200 readings are compared,
23 of them on the box."""

from __future__ import annotations

import math

import numpy as np

from bench.lab import LabRobot, robot_spec
from bench.realities import read_reality
from bench.twin.world import TwinRobot, TwinWorld
from calibration.geometry import beam_distances
from sim.config import Obstacle
from sim.genome import read_genome
from tests.conftest import DATA


def test_walls_and_obstacles_are_at_the_same_distance_to_both_beam_models() -> None:
    gp, gq = read_genome(DATA / "standard-predator-20.xml"), read_genome(DATA / "standard-prey-20.xml")
    spec = {"pred": robot_spec("pred", LabRobot(marker_id=10), gp),
            "prey": robot_spec("prey", LabRobot(marker_id=11), gq)}
    box = Obstacle(center_cm=(160.0, 140.0), size_cm=(40.0, 25.0), yaw_deg=30.0)
    world = TwinWorld(read_reality("thesis-like"),
                      [TwinRobot(spec["pred"], np.array([60.0, 60.0, 0.0]), genome=gp),
                       TwinRobot(spec["prey"], np.array([260.0, 220.0, 0.0]), genome=gq)], (325.0, 280.0),
                      obstacles=(box,))
    assert world.engine is not None
    rng = np.random.default_rng(4)
    compared = 0
    for _ in range(150):
        pose = np.array([rng.uniform(25, 300), rng.uniform(25, 255), rng.uniform(-math.pi, math.pi)])
        if abs(pose[0] - 160) < 45 and abs(pose[1] - 140) < 40:
            continue  # inside or against the box
        far = np.array([5000.0, 5000.0, 0.0])  # the other robot out of every beam
        engine, _ = world.engine.distances({"pred": pose, "prey": far})
        for s in spec["pred"].sensors_of("ir"):
            ours = float(beam_distances(world.scene, "pred", s, {"pred": pose[None, :], "prey": far[None, :]})[0])
            theirs = float(engine["pred"][s.channel])
            if theirs < 90.0:  # the engine's beams end at the reality's range and a margin
                assert abs(ours - theirs) < 1e-4, (pose, s.id, ours, theirs)
                compared += 1
    assert compared >= 100
