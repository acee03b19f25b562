"""The fits' beams against the simulator's (issue 18's "one beam model").

Truth: the simulator's own sensing (`sim.world.live.EngineSensing`: walls analytically, obstacles
through MuJoCo's ray casts, the other robot's parts through the contest engine's compiled ray
tests, the cone's axis and edge rays), a separate implementation of everything but the ray-part
tests from the fits' casts (`calibration.geometry.beam_distances`). Walls and obstacles must be at
the same distance to a micrometre on every IR channel (with seed 4 about 200 readings, 23 of them
on the box), and so must the other robot when the recording names both genotypes (the fits then
cast the cone's 3-D rays from the sensor's height at its parts, `sim.beams`, the code the engine
casts with); without them the fits meet its footprint outline, a different model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.lab import LabRobot, robot_spec
from bench.realities import read_reality
from bench.twin.world import TwinRobot, TwinWorld
from calibration.geometry import beam_distances
from sim.config import Obstacle
from sim.genome import read_genome
from tests.conftest import DATA

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)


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


def _standard_pair() -> tuple[dict, TwinWorld]:  # type: ignore[type-arg]
    """The standard predator and prey on the twin (their specs and the world with them)."""
    gp, gq = read_genome(DATA / "standard-predator-20.xml"), read_genome(DATA / "standard-prey-20.xml")
    spec = {"pred": robot_spec("pred", LabRobot(marker_id=10), gp),
            "prey": robot_spec("prey", LabRobot(marker_id=11), gq)}
    world = TwinWorld(read_reality("thesis-like"),
                      [TwinRobot(spec["pred"], np.array([60.0, 60.0, 0.0]), genome=gp),
                       TwinRobot(spec["prey"], np.array([260.0, 220.0, 0.0]), genome=gq)], (325.0, 280.0))
    return spec, world


def test_the_other_robot_is_at_the_same_distance_to_both_beam_models(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """With both robots' genotypes in the recording, the fits meet the other robot as the
    simulator does (its 3-D parts, the cone's 3-D rays from the sensor's height): the same
    distance on every IR channel and the same brush contacts. Truth: the simulator's own sensing
    (`EngineSensing`, which runs the contest engine's batch). Line-ups with the prey 8-60 cm
    ahead of the predator, facing anywhere; without the genotypes the fits fall back to the
    footprint outline, which differs (as docs/calibration.md measured before the change)."""
    import dataclasses
    import shutil

    from calibration.geometry import brush_touching

    spec, world = _standard_pair()
    assert world.engine is not None
    shutil.copy(DATA / "standard-predator-20.xml", tmp_path / "predator.xml")
    shutil.copy(DATA / "standard-prey-20.xml", tmp_path / "prey.xml")
    rec = dataclasses.replace(world.scene, path=tmp_path, robots={
        "pred": dataclasses.replace(spec["pred"], genotype="predator.xml"),
        "prey": dataclasses.replace(spec["prey"], genotype="prey.xml")})
    rng = np.random.default_rng(5)
    compared = differ_outline = touching = 0
    for _ in range(300):
        me = np.array([rng.uniform(100, 225), rng.uniform(90, 190), rng.uniform(-math.pi, math.pi)])
        ahead, side = rng.uniform(8, 60), rng.uniform(-25, 25)
        c, s = math.cos(me[2]), math.sin(me[2])
        other = np.array([me[0] + c * ahead - s * side, me[1] + s * ahead + c * side, rng.uniform(-math.pi, math.pi)])
        engine_ir, engine_br = world.engine.distances({"pred": me, "prey": other})
        if np.hypot(*(other[:2] - me[:2])) < 26:  # bodies overlapping: not a line-up a contest has
            continue
        poses = {"pred": me[None, :], "prey": other[None, :]}
        for sm in spec["pred"].sensors_of("ir"):
            theirs = float(engine_ir["pred"][sm.channel])
            if theirs < 90.0:
                ours = float(beam_distances(rec, "pred", sm, poses)[0])
                assert abs(ours - theirs) < 1e-4, (me, other, sm.id, ours, theirs)
                outline = float(beam_distances(world.scene, "pred", sm, poses)[0])
                differ_outline += abs(outline - theirs) > 3.0
                compared += 1
        for sm in spec["pred"].sensors_of("brush"):
            theirs_touch = bool(engine_br["pred"][sm.channel] <= sm.length_cm)
            assert bool(brush_touching(rec, "pred", sm, poses)[0]) == theirs_touch, (me, other, sm.id)
            touching += theirs_touch
    assert compared >= 200 and touching >= 10, (compared, touching)
    assert differ_outline > 0.1 * compared  # the outline was a different model


def test_a_genotype_the_recording_names_but_cannot_read_is_an_error_naming_it(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import dataclasses

    import pytest

    from calibration.errors import RecordingError

    spec, world = _standard_pair()
    (tmp_path / "prey.xml").write_text("<genome>not one</genome>")
    rec = dataclasses.replace(world.scene, path=tmp_path, robots={
        "pred": dataclasses.replace(spec["pred"], genotype="missing.xml"),
        "prey": dataclasses.replace(spec["prey"], genotype="prey.xml")})
    poses = {"pred": np.array([[100.0, 100.0, 0.0]]), "prey": np.array([[140.0, 100.0, 0.0]])}
    sm = spec["pred"].sensors_of("ir")[0]
    with pytest.raises(RecordingError, match=r"field robots\.pred\.genotype = 'missing.xml'"):
        beam_distances(rec, "pred", sm, poses)
    rec = dataclasses.replace(rec, robots={**rec.robots, "pred": dataclasses.replace(spec["pred"], genotype=None)})
    assert np.isfinite(beam_distances(rec, "pred", sm, poses)).all()  # no own body: the outline, not an error
    rec = dataclasses.replace(rec, robots={**rec.robots, "pred": dataclasses.replace(spec["pred"],
                                                                                   genotype="../prey.xml")})
    (tmp_path.parent / "prey.xml").write_text("<genome>not one</genome>")
    with pytest.raises(RecordingError, match=r"field robots\.pred\.genotype = '\.\./prey\.xml'"):
        beam_distances(rec, "pred", sm, poses)


def test_the_ray_part_tests_against_closed_form_distances() -> None:
    """`sim.beams.cast_local`, which both the engine and calibration cast with, on shapes whose
    distances are known by hand: a box face met square on and at 30 degrees (d / cos), a
    cylinder along y met through its axis, a sphere, a ray starting inside a box (its exit), and
    a ray passing over a box (a miss)."""
    from sim.beams import cast_local

    box = np.array([[0.10, 0.20, -0.05, 0.05, 0.0, 0.10]])  # metres
    none = np.zeros((0, 6))
    cyl = np.array([[0.5, 0.0, 0.05, 0.05, 0.01]])  # centre, radius 5 cm, half width 1 cm
    sph = np.array([[0.0, 0.5, 0.05, 0.02]])
    a = math.radians(30)
    org = np.array([[0.0, 0.0, 0.05], [0.0, 0.0, 0.05], [0.15, 0.0, 0.05], [0.0, 0.0, 0.2]])
    vec = np.array([[1.0, 0.0, 0.0], [math.cos(a), math.sin(a) * 0.5, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    vec[1] /= np.linalg.norm(vec[1])
    d = cast_local(org, vec, box, np.zeros((0, 5)), np.zeros((0, 4)))
    assert d[0] == pytest.approx(0.10)
    assert d[1] == pytest.approx(0.10 / vec[1][0])
    assert d[2] == pytest.approx(0.05)  # inside: the far face
    assert math.isinf(d[3])  # 20 cm up, over a 10 cm box
    dc = cast_local(np.array([[0.0, 0.0, 0.05]]), np.array([[1.0, 0.0, 0.0]]), none, cyl, np.zeros((0, 4)))
    assert dc[0] == pytest.approx(0.45)
    ds = cast_local(np.array([[0.0, 0.0, 0.05]]), np.array([[0.0, 1.0, 0.0]]), none, np.zeros((0, 5)), sph)
    assert ds[0] == pytest.approx(0.48)
