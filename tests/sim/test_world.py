"""The MuJoCo world and contest engine: physics sanity, sensor geometry, latency, catches, determinism."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from sim.config import ContestConfig
from sim.contest import Arena, Pose
from sim.controller import FASTFORWARD, SLOWREVERSE, STOP
from sim.envelope import Interval, ResponseRow, draw_trial, perfect_preset, thesis_preset
from sim.genome.model import Controller, Genome, HiddenNode, OutputNode
from sim.genome.xmlio import read_genome
from sim.phenotype import phenotype
from sim.world.engine import ContestBatch, run_contest, run_contests
from sim.world.mjcf import contest_xml, robot_xml
from tests.conftest import DATA

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)

PRED = read_genome(DATA / "standard-predator-20.xml")
PREY = read_genome(DATA / "standard-prey-20.xml")
ARENA = ContestConfig(arena_width_cm=(400.0, 400.0), arena_height_cm=(300.0, 300.0), steps=50)
FAR = Pose(x_cm=350.0, y_cm=250.0, yaw_deg=0.0)


def constant(genome: Genome, left: int, right: int) -> Genome:
    """The genome with a network that always outputs (left, right), whatever it senses."""
    inputs = genome.controller.inputs

    def out(name: str, cmd: int) -> OutputNode:
        # the weighted sum is always 0: FastForward needs 0 > upper, SlowReverse 0 < lower
        lower, upper = {FASTFORWARD: (-2.0, -1.0), SLOWREVERSE: (1.0, 2.0), STOP: (-1.0, 1.0)}[cmd]
        return OutputNode(name=name, lower=lower, upper=upper, weights=(("h1", 0.0),))

    hidden = (HiddenNode(name="h1", threshold=0.5, weights=tuple((i, 0.0) for i in inputs)),)
    return dataclasses.replace(genome, controller=Controller(hidden=hidden, outputs=(out("left", left),
                                                                                     out("right", right))))


def drive(left: int, right: int, start: Pose, *, cfg: ContestConfig = ARENA, prey_start: Pose = FAR,
          env=None, seed: int = 0):
    env = env or perfect_preset()
    return run_contests([(constant(PRED, left, right), constant(PREY, STOP, STOP))], cfg, (env, env), [seed],
                        starts=[(start, prey_start)])[0]


# --- physics sanity ------------------------------------------------------------------------------------
def test_fastforward_covers_33_cm_per_second() -> None:
    res = drive(FASTFORWARD, FASTFORWARD, Pose(x_cm=100.0, y_cm=150.0, yaw_deg=0.0))
    i1, i3 = 10, 30  # 1 s and 3 s
    speed = (res.poses[i3, 0, 0] - res.poses[i1, 0, 0]) / 2.0
    assert speed == pytest.approx(33.0, abs=0.3)
    assert abs(res.poses[i3, 0, 1] - 150.0) < 0.05  # straight: no sideways drift
    assert abs(res.poses[i3, 0, 2]) < 0.05


def test_heading_sets_the_direction_of_travel() -> None:
    res = drive(FASTFORWARD, FASTFORWARD, Pose(x_cm=200.0, y_cm=100.0, yaw_deg=90.0))
    assert res.poses[20, 0, 1] - res.poses[0, 0, 1] == pytest.approx(66.0, abs=1.5)
    assert abs(res.poses[20, 0, 0] - 200.0) < 0.1


def test_one_wheel_forward_turns_about_the_other_wheel() -> None:
    # left stopped, right fast forward: yaw rate 33 / 11 = 3 rad/s about the left wheel's contact point
    start = Pose(x_cm=200.0, y_cm=150.0, yaw_deg=0.0)
    res = drive(STOP, FASTFORWARD, start)
    yaw = np.unwrap(np.radians(res.poses[:, 0, 2]))
    rate = (yaw[20] - yaw[10]) / 1.0
    assert rate == pytest.approx(33.0 / 11.0, rel=0.02)
    pivot = np.array([200.0, 150.0 + 5.5])  # the left wheel
    radius = np.hypot(*(res.poses[5:, 0, :2] - pivot).T)
    assert np.allclose(radius, 5.5, atol=0.3)


def test_opposite_wheels_spin_in_place() -> None:
    env = perfect_preset()
    # wire the left wheel's "fastforward" to -33 cm/s: left -33, right +33 is a spin on the spot
    speeds = {w: {c: (Interval.fixed(-33.0) if (w == "left" and c == "fastforward") else iv)
                  for c, iv in d.items()} for w, d in env.motor_speed_cm_s.items()}
    env = dataclasses.replace(env, motor_speed_cm_s=speeds)
    res = drive(FASTFORWARD, FASTFORWARD, Pose(x_cm=200.0, y_cm=150.0, yaw_deg=0.0), env=env)
    centre_moves = np.hypot(*(res.poses[:, 0, :2] - res.poses[0, 0, :2]).T)
    assert centre_moves.max() < 0.05
    yaw = np.unwrap(np.radians(res.poses[:, 0, 2]))
    assert (yaw[20] - yaw[10]) == pytest.approx(66.0 / 11.0, rel=0.02)  # counter-clockwise


def test_a_wall_stops_the_robot() -> None:
    cfg = dataclasses.replace(ARENA, steps=60)
    res = drive(FASTFORWARD, FASTFORWARD, Pose(x_cm=300.0, y_cm=150.0, yaw_deg=0.0), cfg=cfg)
    front = max(x for x, _ in phenotype(PRED).footprint)
    x = res.poses[:, 0, 0]
    assert x[-1] + front == pytest.approx(400.0, abs=1.0)  # resting against the east wall's inner face
    assert np.ptp(x[-20:]) < 1.0  # stalled (a contact jitter under 1 cm), not creeping through
    assert np.all(x + front < 400.0 + 1.0)


# --- sensors ---------------------------------------------------------------------------------------------
OUTSIDE = Pose(x_cm=-300.0, y_cm=-300.0, yaw_deg=0.0)  # beyond the walls: beams meet a wall first


def _pose_array(start: Pose, other: Pose = OUTSIDE) -> np.ndarray:
    return np.array([[[start.x_cm / 100, start.y_cm / 100, math.radians(start.yaw_deg)],
                      [other.x_cm / 100, other.y_cm / 100, math.radians(other.yaw_deg)]]])


def _batch(start: Pose, rays: int = 1) -> ContestBatch:
    """A world to place robots in and read their beams."""
    cfg = dataclasses.replace(ARENA, ir_cone_rays=rays)
    env = perfect_preset()
    b = ContestBatch([(PRED, PREY)], cfg, (env, env), [0], starts=[(start, FAR)])
    return b


def _wall_distance(x: float, y: float, yaw_deg: float, w: float = 400.0, h: float = 300.0) -> float:
    dx, dy = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    ts = []
    if dx > 1e-9:
        ts.append((w - x) / dx)
    if dx < -1e-9:
        ts.append(-x / dx)
    if dy > 1e-9:
        ts.append((h - y) / dy)
    if dy < -1e-9:
        ts.append(-y / dy)
    return min(ts)


@pytest.mark.parametrize("yaw", [0.0, 37.0, 90.0, 180.0, -120.0])
def test_ir_reads_the_distance_to_the_wall(yaw: float) -> None:
    start = Pose(x_cm=150.0, y_cm=120.0, yaw_deg=yaw)
    ir, _ = _batch(start).sense_at(_pose_array(start))
    ph = phenotype(PRED)
    for j, sid in enumerate(("IR1", "IR2", "IR3", "IR4")):
        s = ph.sensor(sid)
        c, si = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
        x = start.x_cm + c * s.position[0] - si * s.position[1]
        y = start.y_cm + si * s.position[0] + c * s.position[1]
        expect = _wall_distance(x, y, yaw + s.yaw_deg)
        assert ir[0, 0, j] == pytest.approx(expect, abs=1e-6), sid


def test_cone_sees_no_further_than_its_axis_and_sees_a_low_robot() -> None:
    start = Pose(x_cm=150.0, y_cm=120.0, yaw_deg=20.0)
    axis, _ = _batch(start, 1).sense_at(_pose_array(start))
    cone, _ = _batch(start, 5).sense_at(_pose_array(start))
    assert np.all(cone <= axis + 1e-9)


def test_ir_sees_the_other_robot_in_front() -> None:
    ph = phenotype(PRED)
    s = ph.sensor("IR1")
    yaw = -s.yaw_deg  # turn the robot so that IR1 looks along +x
    start = Pose(x_cm=100.0, y_cm=150.0, yaw_deg=yaw)
    c, si = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
    sx = start.x_cm + c * s.position[0] - si * s.position[1]
    sy = start.y_cm + si * s.position[0] + c * s.position[1]
    prey = Pose(x_cm=sx + 60.0, y_cm=sy, yaw_deg=90.0)  # prey centred 60 cm ahead on the beam
    ir, _ = _batch(start, 5).sense_at(_pose_array(start, prey))
    assert 40.0 < ir[0, 0, 0] < 60.0  # its near side, well before the east wall (~290 cm)


@pytest.mark.parametrize("gap, touching", [(12.0, True), (19.5, True), (20.5, False), (30.0, False)])
def test_brush_touches_within_its_20_cm_wire(gap: float, touching: bool) -> None:
    ph = phenotype(PRED)
    s = ph.sensor("Brush1")
    yaw = -s.yaw_deg  # the brush points along +x
    c, si = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
    x_local = c * s.position[0] - si * s.position[1]
    y_local = si * s.position[0] + c * s.position[1]
    start = Pose(x_cm=400.0 - gap - x_local, y_cm=150.0 - y_local, yaw_deg=yaw)
    _, br = _batch(start).sense_at(_pose_array(start))
    assert bool(br[0, 0, 0] <= 20.0) is touching


def test_ir_raw_is_zero_beyond_the_drawn_range_and_full_close_up() -> None:
    res = drive(STOP, STOP, Pose(x_cm=200.0, y_cm=150.0, yaw_deg=0.0))
    log = res.robots[0]
    far = np.isinf(log.ir_distance_cm) | (log.ir_distance_cm > 90.0)
    assert np.all(log.raw[:, :4][far] == 0)
    env = perfect_preset()
    lo = np.interp(log.ir_distance_cm[~far], [r.distance_cm for r in env.ir_response],
                   [r.low for r in env.ir_response])
    assert np.array_equal(log.raw[:, :4][~far], np.rint(lo).astype(int))


def test_hall_reads_one_when_stuck_and_zero_when_moving() -> None:
    moving = drive(FASTFORWARD, FASTFORWARD, Pose(x_cm=100.0, y_cm=150.0, yaw_deg=0.0)).robots[0]
    still = drive(STOP, STOP, Pose(x_cm=100.0, y_cm=150.0, yaw_deg=0.0)).robots[0]
    assert np.all(still.raw[:, 8] == 1)
    assert np.all(moving.raw[11:, 8] == 0)  # after the first second (window 1 s)
    assert moving.raw[0, 8] == 1  # not moved yet at the start


# --- latency --------------------------------------------------------------------------------------------
def _with_latency(ir: float = 0.0, brush: float = 0.0, act: float = 0.0):
    env = perfect_preset()
    return dataclasses.replace(env, ir_latency_s=Interval.fixed(ir), brush_latency_s=Interval.fixed(brush),
                               actuation_latency_s=Interval.fixed(act))


def test_ir_readings_arrive_exactly_after_the_drawn_latency() -> None:
    start = Pose(x_cm=100.0, y_cm=150.0, yaw_deg=0.0)
    now = drive(FASTFORWARD, FASTFORWARD, start, env=_with_latency()).robots[0]
    late = drive(FASTFORWARD, FASTFORWARD, start, env=_with_latency(ir=0.3)).robots[0]
    assert late.draw.ir_latency_s == 0.3
    assert np.array_equal(late.ir_distance_cm[3:], now.ir_distance_cm[:-3])
    assert np.array_equal(late.ir_distance_cm[:4], np.repeat(now.ir_distance_cm[:1], 4, 0))
    # 0.06 s is 3 physics steps of 20 ms, between control steps: at constant speed the reading is the
    # world 0.6 of the way from the previous control step to this one
    mid = drive(FASTFORWARD, FASTFORWARD, start, env=_with_latency(ir=0.06)).robots[0]
    assert np.allclose(mid.ir_distance_cm[3:], 0.6 * now.ir_distance_cm[2:-1] + 0.4 * now.ir_distance_cm[3:],
                       atol=0.02)
    assert not np.allclose(mid.ir_distance_cm[3:], now.ir_distance_cm[3:], atol=0.1)


def test_brush_step_change_arrives_after_its_latency() -> None:
    start = Pose(x_cm=330.0, y_cm=150.0, yaw_deg=0.0)  # driving into the east wall
    now = drive(FASTFORWARD, FASTFORWARD, start, env=_with_latency()).robots[0]
    late = drive(FASTFORWARD, FASTFORWARD, start, env=_with_latency(brush=0.5)).robots[0]
    first_now = np.argmax(now.raw[:, 4:8].any(1))
    first_late = np.argmax(late.raw[:, 4:8].any(1))
    assert now.raw[:, 4:8].any() and first_late - first_now == 5


def test_commands_reach_the_wheels_after_the_actuation_latency() -> None:
    start = Pose(x_cm=100.0, y_cm=150.0, yaw_deg=0.0)
    now = drive(FASTFORWARD, FASTFORWARD, start, env=_with_latency())
    late = drive(FASTFORWARD, FASTFORWARD, start, env=_with_latency(act=0.2))
    assert np.all(late.poses[:3, 0, 0] == 100.0)
    assert np.allclose(late.poses[2:40, 0, 0], now.poses[:38, 0, 0], atol=1e-9)


def test_a_common_speed_factor_slows_both_wheels_alike() -> None:
    """`motor_speed_scale` fixed at 0.8: fast-forward covers 0.8 of its 33 cm/s, still straight; a
    one-wheel turn keeps its radius (half the wheel base: the ratio of the wheels is unchanged)
    and turns at 0.8 of the rate. Truth: the definition, and differential-drive kinematics."""
    slow = dataclasses.replace(perfect_preset(), motor_speed_scale=Interval.fixed(0.8))
    res = drive(FASTFORWARD, FASTFORWARD, Pose(x_cm=100.0, y_cm=150.0, yaw_deg=0.0), env=slow)
    assert res.robots[0].draw.motor_speed_scale == 0.8
    speed = (res.poses[30, 0, 0] - res.poses[10, 0, 0]) / 2.0
    assert speed == pytest.approx(0.8 * 33.0, abs=0.3)
    assert abs(res.poses[30, 0, 1] - 150.0) < 0.05 and abs(res.poses[30, 0, 2]) < 0.05
    start = Pose(x_cm=200.0, y_cm=150.0, yaw_deg=0.0)
    full, part = drive(STOP, FASTFORWARD, start), drive(STOP, FASTFORWARD, start, env=slow)
    turned = [np.unwrap(np.radians(r.poses[:21, 0, 2]))[-1] for r in (full, part)]
    assert turned[1] == pytest.approx(0.8 * turned[0], rel=0.03)
    radius = []
    for r in (full, part):  # the circle through the positions (algebraic least squares)
        x, y = r.poses[:30, 0, 0] - r.poses[:30, 0, 0].mean(), r.poses[:30, 0, 1] - r.poses[:30, 0, 1].mean()
        (cx, cy, c0), *_ = np.linalg.lstsq(np.stack([x, y, np.ones(len(x))], 1), (x**2 + y**2) / 2, rcond=None)
        radius.append(math.sqrt(2 * c0 + cx * cx + cy * cy))
    assert radius[1] == pytest.approx(radius[0], rel=0.01)


# --- contests -------------------------------------------------------------------------------------------
def test_robots_driving_at_each_other_end_the_contest_with_a_catch() -> None:
    cfg = dataclasses.replace(ARENA, steps=100)
    env = perfect_preset()
    res = run_contests([(constant(PRED, FASTFORWARD, FASTFORWARD), constant(PREY, FASTFORWARD, FASTFORWARD))],
                       cfg, (env, env), [0], starts=[(Pose(x_cm=100.0, y_cm=150.0, yaw_deg=0.0),
                                                      Pose(x_cm=300.0, y_cm=150.0, yaw_deg=180.0))])[0]
    ph, pq = phenotype(PRED), phenotype(PREY)
    gap = 200.0 - max(x for x, _ in ph.footprint) - max(x for x, _ in pq.footprint)
    assert res.caught and res.catch_time_s == pytest.approx(gap / 66.0, abs=0.06)
    assert res.t_s[-1] == pytest.approx(res.catch_time_s)
    assert res.fitness.caught and res.fitness.predator >= 10.0
    assert res.summary()["fitness"] == {"predator": res.fitness.predator, "prey": res.fitness.prey}


def test_same_seed_same_contest_bit_for_bit_alone_or_in_company() -> None:
    env = thesis_preset()
    cfg = dataclasses.replace(ContestConfig(), steps=80)
    rng = np.random.default_rng(4)
    from sim.genome.generate import random_genome

    others = [(random_genome(rng, "predator"), random_genome(rng, "prey")) for _ in range(3)]
    together = run_contests([others[0], (PRED, PREY), others[1], others[2]], cfg, (env, env), [7, 11, 7, 8])
    alone = run_contest(PRED, PREY, cfg, (env, env), 11)
    again = run_contest(PRED, PREY, cfg, (env, env), 11)
    for r in (together[1], again):
        assert np.array_equal(r.poses, alone.poses)
        assert np.array_equal(r.robots[0].raw, alone.robots[0].raw)
        assert np.array_equal(r.robots[1].commands, alone.robots[1].commands)
        assert r.summary() == alone.summary()
    assert not np.array_equal(run_contest(PRED, PREY, cfg, (env, env), 12).poses, alone.poses)


def test_noise_draws_stay_inside_the_envelope() -> None:
    env = thesis_preset()
    cfg = dataclasses.replace(ContestConfig(), steps=100)
    results = run_contests([(PRED, PREY)] * 6, cfg, (env, env), list(range(6)))
    for res in results:
        for log in res.robots:
            for wheel in ("left", "right"):
                for cmd, v in log.draw.wheel_speed_cm_s[wheel].items():
                    iv = env.motor_speed_cm_s[wheel][cmd]
                    assert iv.low <= v <= iv.high
            d = log.ir_distance_cm
            ok = np.isfinite(d) & (d <= 90.0)
            lo = np.interp(d[ok], [r.distance_cm for r in env.ir_response], [r.low for r in env.ir_response])
            hi = np.interp(d[ok], [r.distance_cm for r in env.ir_response], [r.high for r in env.ir_response])
            raw = log.raw[:, :4][ok]
            assert np.all((raw >= np.floor(lo)) & (raw <= np.ceil(hi)))


def test_models_compile_and_robot_bodies_do_not_collide_with_themselves() -> None:
    ph = phenotype(PRED)
    m = mujoco.MjModel.from_xml_string(robot_xml(ph, ContestConfig()))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    assert d.ncon == 0  # overlapping bricks and the chassis are one body
    from sim.contest import Arena

    m2 = mujoco.MjModel.from_xml_string(contest_xml(Arena(width_cm=300, height_cm=200), ph, phenotype(PREY),
                                                    ContestConfig()))
    assert m2.nu == 6 and m2.nq == 6


def _outward(x: np.ndarray, poly: np.ndarray) -> float:
    """How far a point lies outside a convex counter-clockwise polygon (negative: inside)."""
    e = np.roll(poly, -1, axis=0) - poly
    n = np.stack([e[:, 1], -e[:, 0]], 1) / np.hypot(e[:, 0], e[:, 1])[:, None]
    return float(np.max(np.einsum("ij,ij->i", x[None, :] - poly, n)))


def test_the_collision_solid_is_the_outline_within_millimetres_with_one_layout_for_every_body() -> None:
    """Every body's collision prism has the same vertex count and face structure (MuJoCo's batch
    runs contests of different bodies only on models of one layout), stays within 3 mm of the
    body's outline both ways, and is strictly convex enough that no faces merge."""
    from mujoco.batch import Batch

    from sim.contest import Arena
    from sim.genome.generate import random_genome
    from sim.world.mjcf import HULL_VERTICES, hull_outline_of

    rng = np.random.default_rng(7)
    bodies = [phenotype(PRED), phenotype(PREY)]
    bodies += [phenotype(random_genome(rng, sp)) for sp in ("predator", "prey") * 15]
    models = []
    for ph in bodies:
        hull, solid = np.asarray(ph.footprint, float), hull_outline_of(ph)
        assert solid.shape == (HULL_VERTICES, 2)
        cut = max(_outward(v, solid) for v in hull)  # outline corners the solid leaves out
        grow = max(_outward(v, hull) for v in solid)  # how far the solid reaches past the outline
        assert cut <= 0.3 and grow <= 0.3, (cut, grow)
        e = np.roll(solid, -1, axis=0) - solid
        f = np.roll(e, -1, axis=0)
        turn = np.degrees(np.arctan2(e[:, 0] * f[:, 1] - e[:, 1] * f[:, 0], np.einsum("ij,ij->i", e, f)))
        assert turn.min() >= 2.0
        xml = contest_xml(Arena(width_cm=300, height_cm=200), ph, ph, ContestConfig(), parts="inertial")
        models.append(mujoco.MjModel.from_xml_string(xml))  # the engine's physics model
    assert {m.npolygonmax for m in models} == {HULL_VERTICES}
    Batch(models[0], len(models)).set_models(models)  # raises unless every model has the batch's layout


# --- breakage -------------------------------------------------------------------------------------------
def test_contact_breakage_knocks_off_the_bricks_that_hit_the_wall() -> None:
    start = Pose(x_cm=300.0, y_cm=150.0, yaw_deg=0.0)
    intact = drive(FASTFORWARD, FASTFORWARD, start, cfg=dataclasses.replace(ARENA, steps=60))
    cfg = dataclasses.replace(ARENA, steps=60, breakage="contact")
    broken = drive(FASTFORWARD, FASTFORWARD, start, cfg=cfg)
    steps = set(broken.robots[0].broken_bricks)
    ph = phenotype(PRED)
    assert intact.robots[0].broken_bricks == () and steps
    front = max(b.box[1][0] for b in ph.bricks)
    assert any(b.box[1][0] == front for b in ph.bricks if b.step in steps)  # the foremost bricks went
    for b in ph.bricks:  # whatever was built on a broken brick went with it
        if b.parent_step in steps:
            assert b.step in steps
    assert broken.poses[-1, 0, 0] > intact.poses[-1, 0, 0] + 1.0  # the robot now gets closer to the wall
    channels = ("IR1", "IR2", "IR3", "IR4", "Brush1", "Brush2", "Brush3", "Brush4")
    for sn in ph.sensors:  # sensors on broken bricks read nothing from then on
        if sn.host_step in steps:
            assert broken.robots[0].raw[-1, channels.index(sn.id)] == 0
    again = drive(FASTFORWARD, FASTFORWARD, start, cfg=cfg)
    assert np.array_equal(again.poses, broken.poses) and again.robots[0].broken_bricks == broken.robots[0].broken_bricks


def test_force_breakage_needs_enough_force() -> None:
    start = Pose(x_cm=300.0, y_cm=150.0, yaw_deg=0.0)
    strong = drive(FASTFORWARD, FASTFORWARD, start,
                   cfg=dataclasses.replace(ARENA, steps=60, breakage="force", breakage_force_n=1000.0))
    weak = drive(FASTFORWARD, FASTFORWARD, start,
                 cfg=dataclasses.replace(ARENA, steps=60, breakage="force", breakage_force_n=1.0))
    assert strong.robots[0].broken_bricks == () and weak.robots[0].broken_bricks


def _on_ir1_beam(prey_x_cm: float) -> tuple[Pose, Pose]:
    """Start poses with the predator's IR1 looking along +x and the prey on that beam at x."""
    s = phenotype(PRED).sensor("IR1")
    yaw = -s.yaw_deg
    start = Pose(x_cm=80.0, y_cm=150.0, yaw_deg=yaw)
    c, si = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
    return start, Pose(x_cm=prey_x_cm, y_cm=start.y_cm + si * s.position[0] + c * s.position[1], yaw_deg=0.0)


def test_latency_applies_to_the_other_robot_seen_in_the_beam() -> None:
    start, prey = _on_ir1_beam(150.0)  # on the beam, driving away along it
    cfg = dataclasses.replace(ARENA, steps=30)

    def run(latency: float):
        env = _with_latency(ir=latency)
        return run_contests([(constant(PRED, STOP, STOP), constant(PREY, FASTFORWARD, FASTFORWARD))], cfg,
                            (env, env), [0], starts=[(start, prey)])[0].robots[0].ir_distance_cm[:, 0]

    now, late = run(0.0), run(0.3)
    assert now[-1] - now[0] > 30.0  # the beam follows the prey as it leaves
    assert np.allclose(late[3:], now[:-3], atol=1e-9)


def test_sample_and_hold_ir_shows_each_sensors_last_sample_after_the_delay() -> None:
    """With the envelope's IR delay and refresh, a reading is the world at the sensor's last sample
    that the delay lets show: held for a refresh, each sensor on its own phase."""
    start, prey = _on_ir1_beam(150.0)
    cfg = dataclasses.replace(ARENA, steps=40)

    def run(env):
        res = run_contests([(constant(PRED, STOP, STOP), constant(PREY, FASTFORWARD, FASTFORWARD))], cfg,
                           (env, env), [3], starts=[(start, prey)])[0]
        return res.robots[0]

    far = Interval.fixed(300.0)  # the beam follows the prey all the way
    now = run(dataclasses.replace(_with_latency(), ir_max_range_cm=far)).ir_distance_cm[:, 0]
    env = dataclasses.replace(_with_latency(ir=0.25), ir_delay_s=Interval.fixed(0.1),
                              ir_refresh_s=Interval.fixed(0.3), ir_max_range_cm=far)
    log = run(env)
    held, d = log.ir_distance_cm[:, 0], log.draw
    assert d.ir_delay_s == 0.1 and d.ir_refresh_s == 0.3 and 0 <= d.ir_phase_s[0] < 0.3
    t_now = np.arange(len(now)) * 0.1
    for c_ in range(8, len(held)):  # the prey drives away along the beam at full speed: linear in time
        age = round(d.ir_age_s(c_ * 0.1, 0) / 0.02) * 0.02
        assert held[c_] == pytest.approx(np.interp(c_ * 0.1 - age, t_now, now), abs=0.05)
    changes = np.count_nonzero(np.diff(held[5:]) != 0)
    assert 10 <= changes <= 13  # one new sample every third update, not one per update
    assert np.count_nonzero(np.diff(now[5:]) != 0) == len(now) - 6
    # without the extension the same envelope's ir.latency_s applies to every reading
    plain = run(dataclasses.replace(_with_latency(ir=0.3), ir_max_range_cm=far)).ir_distance_cm[:, 0]
    assert np.allclose(plain[3:], now[:-3], atol=1e-9)


def test_a_held_ir_sample_keeps_its_noisy_value_until_the_next_sample() -> None:
    """Under sample-and-hold a reading's noise is drawn once per sample, as a real sensor holds
    its noisy value: with a wide response band and a still target, the raw reading changes only
    when a new sample shows (every third update here), not at every update."""
    start, prey = _on_ir1_beam(125.0)
    cfg = dataclasses.replace(ARENA, steps=60)
    band = tuple(ResponseRow(distance_cm=d, estimate=150.0, low=50.0, high=250.0) for d in (5.0, 30.0, 60.0))
    base = dataclasses.replace(_with_latency(), ir_response=band)

    def raw(env):
        res = run_contests([(constant(PRED, STOP, STOP), constant(PREY, STOP, STOP))], cfg, (env, env), [4],
                           starts=[(start, prey)])[0]
        return res.robots[0].raw[:, 0], res.robots[0].ir_distance_cm[:, 0]

    fresh, d0 = raw(base)
    assert np.all(np.isfinite(d0)) and np.ptp(d0) < 1e-6  # the same distance at every update
    assert np.count_nonzero(np.diff(fresh) != 0) > 50  # independent noise at each update
    held, d1 = raw(dataclasses.replace(base, ir_delay_s=Interval.fixed(0.1), ir_refresh_s=Interval.fixed(0.3)))
    assert np.ptp(d1) < 1e-6
    changes = np.count_nonzero(np.diff(held[5:]) != 0)
    assert 10 <= changes <= 19  # at most one change per sample (a new sample may repeat a value)
    runs = np.diff(np.flatnonzero(np.diff(held[5:]) != 0))
    assert np.all(runs % 3 == 0)  # a value lasts a whole number of refreshes
    assert len(set(held[5:].tolist())) > 5  # and the samples are noisy


def test_the_wheels_follow_a_command_through_the_first_order_lag() -> None:
    start = Pose(x_cm=100.0, y_cm=150.0, yaw_deg=0.0)
    now = drive(FASTFORWARD, FASTFORWARD, start, env=_with_latency())
    tau = 0.04
    lagged = drive(FASTFORWARD, FASTFORWARD, start,
                   env=dataclasses.replace(_with_latency(), actuation_time_constant_s=Interval.fixed(tau)))
    assert lagged.robots[0].draw.actuation_time_constant_s == tau
    gap = now.poses[:, 0, 0] - lagged.poses[:, 0, 0]
    # a first-order lag loses v * tau of distance for good, whatever the physics step
    assert gap[10:40] == pytest.approx(33.0 * tau, abs=0.05)
    assert np.ptp(gap[10:40]) < 0.02  # the same top speed: the lag only delays
    assert gap[1] > 0.3


def test_acceleration_limited_wheels_lose_the_distance_and_heading_of_their_ramps() -> None:
    """The envelope's acceleration limit (extension `actuation_accel_cm_s2`). Truth: the closed-form
    kinematics of a wheel that starts from rest, not the simulator's stepping.
    - A ramp at A to speed v loses v^2 / (2A) of distance for good (A = 150: 3.63 cm; A = 60: 9.08).
    - With a lag tau as well (dv/dt = min(A, (v - u) / tau)), the ramp runs until the gap is A tau
      and then decays with tau: lost v t1 - A t1^2 / 2 + A tau^2, t1 = (v - A tau) / A (3.75 cm).
    - A spin (left +33, right -20 cm/s) loses (33^2 + 20^2) / (2A) / base of heading (25.9 deg)."""
    start = Pose(x_cm=100.0, y_cm=150.0, yaw_deg=0.0)
    now = drive(FASTFORWARD, FASTFORWARD, start, env=_with_latency())
    v = 33.0
    for accel, tau in ((150.0, 0.0), (60.0, 0.0), (150.0, 0.04)):
        env = dataclasses.replace(_with_latency(), actuation_accel_cm_s2=Interval.fixed(accel),
                                  actuation_time_constant_s=Interval.fixed(tau) if tau else None)
        res = drive(FASTFORWARD, FASTFORWARD, start, env=env)
        assert res.robots[0].draw.actuation_accel_cm_s2 == accel
        if tau == 0:
            lost = v * v / (2 * accel)
        else:
            t1 = (v - accel * tau) / accel
            lost = v * t1 - accel * t1**2 / 2 + accel * tau**2
        gap = now.poses[:, 0, 0] - res.poses[:, 0, 0]
        assert gap[10:40] == pytest.approx(lost, rel=0.02), (accel, tau)
        assert np.ptp(gap[10:40]) < 0.02  # the same top speed: the ramp only delays
    spin = {}
    for name, env in (("now", _with_latency()),
                      ("ramp", dataclasses.replace(_with_latency(), actuation_accel_cm_s2=Interval.fixed(150.0)))):
        spin[name] = np.unwrap(np.radians(drive(FASTFORWARD, SLOWREVERSE, start, env=env).poses[:, 0, 2]))
    w_now = (spin["now"][20] - spin["now"][10]) / 1.0  # rad/s once turning
    base = (-20.0 - 33.0) / w_now  # the wheel base the drive turns with, from its own yaw rate
    lost = (33.0**2 + 20.0**2) / (2 * 150.0) / base
    assert -(spin["now"][10:30] - spin["ramp"][10:30]) == pytest.approx(lost, rel=0.02)


def test_a_limited_wheel_is_given_the_exact_mean_of_its_ramp_over_every_physics_step() -> None:
    """The engine's drive filter (`kernels.limited_setpoints`, no lag) gives each physics step the
    mean speed of wheels that ramp at A towards set-points changing every control step. Truth: the
    ramp integrated by brute force, 4000 sub-steps a step, which shares no code with the kernel.
    Before the fix, a ramp's last step (the set-point reached within it) was given the set-point
    itself: a pulse's stop lost half a step of its area (spin pulses turned 2.3 % short at 20 ms)."""
    from sim.world import kernels

    dt, half_base, cm = 0.02, 5.5, 0.01
    rng = np.random.default_rng(3)
    for accel in (150.0, 140.0, 60.0):
        n = 120
        # set-points per step, robot and wheel, changing every control step (5 physics steps)
        targets = np.repeat(rng.choice([-33.0, -20.0, 0.0, 20.0, 33.0], size=(n // 5, 2, 2)), 5, axis=0)
        out = np.zeros((1, n, 6))
        out[0, :, 0::3] = (targets[..., 0] + targets[..., 1]) / 2 * cm  # forward, m/s
        out[0, :, 2::3] = (targets[..., 1] - targets[..., 0]) / (2 * half_base)  # yaw rate
        state = np.zeros((1, 6))
        kernels.limited_setpoints(np.array([0]), out, state, np.zeros((1, 2)), np.zeros((1, 2)),
                                  np.full((1, 2), accel * dt), half_base, cm)
        got = np.stack([out[0, :, 0::3] / cm - out[0, :, 2::3] * half_base,
                        out[0, :, 0::3] / cm + out[0, :, 2::3] * half_base], -1)  # step, robot, wheel
        sub = 4000
        h = dt / sub
        v = np.zeros((2, 2))
        want = np.zeros_like(got)
        for k in range(n):
            total = np.zeros((2, 2))
            for _ in range(sub):
                nxt = v + np.clip(targets[k] - v, -accel * h, accel * h)
                total += (v + nxt) / 2
                v = nxt
            want[k] = total / sub
        assert np.abs(got - want).max() < 0.01, accel  # cm/s; the old last step was off by up to A dt / 2
        ends = np.stack([state[0, 0::3] / cm - state[0, 2::3] * half_base,
                         state[0, 0::3] / cm + state[0, 2::3] * half_base], -1)
        assert np.abs(ends - v).max() < 1e-6


def test_an_envelope_without_the_acceleration_limit_draws_and_drives_as_before() -> None:
    """The extension is drawn last and only when given, so an envelope without it draws what it
    always did; an acceleration far above anything the wheels need changes nothing beyond what its
    ramp loses (v^2 / (2A): 5e-4 cm and 0.004 deg of heading at 1e6 cm/s^2)."""
    env = thesis_preset()
    plain = draw_trial(env, np.random.default_rng(5))
    limited = draw_trial(dataclasses.replace(env, actuation_accel_cm_s2=Interval(200.0, 100.0, 300.0)),
                         np.random.default_rng(5))
    assert math.isinf(plain.actuation_accel_cm_s2) and 100.0 <= limited.actuation_accel_cm_s2 <= 300.0
    assert dataclasses.replace(limited, actuation_accel_cm_s2=math.inf) == plain
    start = Pose(x_cm=100.0, y_cm=150.0, yaw_deg=0.0)
    free = drive(FASTFORWARD, SLOWREVERSE, start, env=_with_latency())
    huge = drive(FASTFORWARD, SLOWREVERSE, start,
                 env=dataclasses.replace(_with_latency(), actuation_accel_cm_s2=Interval.fixed(1e6)))
    assert np.allclose(free.poses, huge.poses, atol=0.01)


def test_compiled_part_rays_agree_with_mujoco_ray_casting() -> None:
    """The beams meet the other robot's parts where MuJoCo's mj_ray meets the same geoms."""
    from sim.contest import Arena
    from sim.world import kernels
    from sim.world.mjcf import PART_GROUP, part_shapes

    rng = np.random.default_rng(12)
    ph = phenotype(PREY)
    m = mujoco.MjModel.from_xml_string(contest_xml(Arena(width_cm=400, height_cm=300), phenotype(PRED), ph,
                                                   ContestConfig()))
    d = mujoco.MjData(m)
    group = np.zeros(6, np.uint8)
    group[PART_GROUP["prey"]] = 1
    boxes, _, cyl, sph = part_shapes(ph)
    geomid = np.zeros(1, np.int32)
    hits = 0
    for _ in range(400):
        x, y, yaw = 2.0, 1.5, rng.uniform(-np.pi, np.pi)
        d.qpos[:] = [0.5, 0.5, 0.0, x, y, yaw]
        mujoco.mj_kinematics(m, d)
        ang = rng.uniform(-np.pi, np.pi)
        origin = np.array([x + 0.45 * np.cos(ang), y + 0.45 * np.sin(ang), rng.uniform(0.0, 0.2)])
        aim = np.array([x, y, rng.uniform(0.0, 0.16)]) + rng.normal(0, 0.08, 3)
        vec = (aim - origin) / np.linalg.norm(aim - origin)
        expect = mujoco.mj_ray(m, d, origin, vec, group, 1, -1, geomid)
        c, s = np.cos(yaw), np.sin(yaw)
        rel = origin[:2] - [x, y]
        local_p = np.array([[[c * rel[0] + s * rel[1], -s * rel[0] + c * rel[1], origin[2]]]])
        local_v = np.array([[[c * vec[0] + s * vec[1], -s * vec[0] + c * vec[1], vec[2]]]])
        dist = np.full((1, 1), np.inf)
        kernels.cast_parts(np.ones((1, 1), np.bool_), np.array([0]), np.array([0]), local_p, local_v,
                           boxes[None, None].repeat(2, 1), np.array([[len(boxes)] * 2]), cyl[None, None].repeat(2, 1),
                           sph[None, None].repeat(2, 1), dist, 1.0)
        if expect < 0:
            assert np.isinf(dist[0, 0])
        else:
            hits += 1
            assert dist[0, 0] == pytest.approx(expect, abs=1e-9)
    assert hits > 100  # the comparison covered many hits (and misses)


def test_parts_inertial_is_what_mujoco_computes_from_the_part_geoms() -> None:
    from sim.world.mjcf import parts_inertial

    ph = phenotype(PRED)
    full = mujoco.MjModel.from_xml_string(robot_xml(ph, ContestConfig()))
    b = mujoco.mj_name2id(full, mujoco.mjtObj.mjOBJ_BODY, "pred_parts")
    doc = parts_inertial(ph)
    vals = {k: np.array([float(v) for v in doc.split(f'{k}="')[1].split('"')[0].split()])
            for k in ("pos", "mass", "diaginertia")}
    assert vals["mass"][0] == pytest.approx(full.body_mass[b], rel=1e-9)
    assert np.allclose(vals["pos"], full.body_ipos[b], atol=1e-9)
    assert np.allclose(np.sort(vals["diaginertia"]), np.sort(full.body_inertia[b]), rtol=1e-7)


def test_robot_factor_scales_readings_of_the_other_robot_and_of_nothing_else() -> None:
    """`ir.robot_factor` (envelope extension): a beam whose nearest surface is the other robot
    reads the factor times the response at its distance; beams that end on walls read as
    before. Truth: the response table interpolated here with numpy and scaled by hand, on a
    noise-free envelope (every row low == high), so each reading is a closed-form number."""
    start, prey = _on_ir1_beam(125.0)
    cfg = dataclasses.replace(ARENA, steps=20)
    base = _with_latency()

    def run(env):
        res = run_contests([(constant(PRED, STOP, STOP), constant(PREY, STOP, STOP))], cfg, (env, env), [5],
                           starts=[(start, prey)])[0]
        return res.robots[0]

    plain = run(base)
    dim = run(dataclasses.replace(base, ir_robot_factor=Interval.fixed(0.5)))
    assert dim.draw.ir_robot_factor == 0.5 and plain.draw.ir_robot_factor == 1.0
    rows = base.ir_response
    d = dim.ir_distance_cm[:, 0]
    assert np.all(np.isfinite(d)) and np.allclose(d, plain.ir_distance_cm[:, 0])
    table = np.interp(d, [r.distance_cm for r in rows], [r.estimate for r in rows])
    assert table.min() > 20  # the prey is well inside the range: the factor is visible
    assert np.array_equal(plain.raw[:, 0], np.rint(table))
    assert np.array_equal(dim.raw[:, 0], np.rint(0.5 * table))
    # with the prey far away every beam ends on a wall or nothing: the factor changes no reading
    # (here IR1 faces the wall from 30 cm, well inside the range)
    near_wall = dataclasses.replace(start, x_cm=370.0)
    facing = [run_contests([(constant(PRED, STOP, STOP), constant(PREY, STOP, STOP))], cfg, (env, env), [5],
                           starts=[(near_wall, FAR)])[0].robots[0] for env in (base, dataclasses.replace(
                               base, ir_robot_factor=Interval.fixed(0.5)))]
    assert np.array_equal(facing[0].raw, facing[1].raw) and (facing[0].raw[:, 0] > 20).all()
    alone = run_contests([(constant(PRED, STOP, STOP), constant(PREY, STOP, STOP))], cfg, (base, base), [5],
                         starts=[(start, FAR)])[0].robots
    # beside the prey, a sensor whose distance is the one it has without the prey meets a wall:
    # unchanged; one whose beam ends sooner meets the prey: scaled
    for k in range(1, 4):
        on_wall = np.isclose(plain.ir_distance_cm[:, k], alone[0].ir_distance_cm[:, k])  # the predator's, prey far
        t = np.interp(plain.ir_distance_cm[:, k], [r.distance_cm for r in rows], [r.estimate for r in rows])
        inside = plain.raw[:, k] > 0
        assert np.array_equal(dim.raw[on_wall, k], plain.raw[on_wall, k])
        assert np.array_equal(dim.raw[~on_wall & inside, k], np.rint(0.5 * t[~on_wall & inside]))


def test_the_other_robots_own_table_gives_its_readings_and_its_range_cuts_them() -> None:
    """`ir.robot_response` with `ir.robot_max_range_cm` (envelope extension): a beam whose nearest
    surface is the other robot reads from the robot's own table, 0 beyond the robot's range,
    whatever the walls' table and the factor say; beams that end on walls read as before.
    Truth: a flat robot table (77 at every distance) and a noise-free envelope, so each reading
    is a closed-form number; a robot range below the beam's distance reads 0."""
    from sim.envelope import ResponseRow

    start, prey = _on_ir1_beam(125.0)
    cfg = dataclasses.replace(ARENA, steps=20)
    base = _with_latency()
    flat = (ResponseRow(0.0, 77.0, 77.0, 77.0), ResponseRow(200.0, 77.0, 77.0, 77.0))

    def run(env, where=prey):
        res = run_contests([(constant(PRED, STOP, STOP), constant(PREY, STOP, STOP))], cfg, (env, env), [5],
                           starts=[(start, where)])[0]
        return res.robots[0]

    plain = run(base)
    d = plain.ir_distance_cm[:, 0]
    assert np.all(np.isfinite(d)) and plain.raw[:, 0].min() > 20
    own = dataclasses.replace(base, ir_robot_factor=Interval.fixed(0.5), ir_robot_response=flat,
                              ir_robot_max_range_cm=Interval.fixed(float(d.max()) + 1.0))
    seen = run(own)
    assert seen.draw.ir_robot_max_range_cm == float(d.max()) + 1.0
    assert np.array_equal(seen.raw[:, 0], np.full(len(d), 77))  # the table, not 0.5 x the walls'
    cut = run(dataclasses.replace(own, ir_robot_max_range_cm=Interval.fixed(float(d.min()) - 1.0)))
    assert np.array_equal(cut.raw[:, 0], np.zeros(len(d), np.int64))
    # the walls' readings do not change: the prey far away, the table and its range are ignored
    far_own = dataclasses.replace(own, ir_robot_max_range_cm=Interval.fixed(1.0))
    assert np.array_equal(run(base, FAR).raw, run(far_own, FAR).raw)


@pytest.mark.parametrize("theta", [0.0, 30.0, 50.0, 65.0, -65.0])
def test_a_slanted_wall_reads_the_cosine_power_of_the_response_and_is_cut_off_by_its_signal(theta: float) -> None:
    """`ir.incidence_exponent` (envelope extension): a wall met at angle theta from its normal
    reads cos(theta)^p times the response at its distance, and 0 where the response's estimate
    times that factor falls below the estimate at the range. Truth: the east wall's distance
    along IR1's axis from this test's own geometry ((400 - x) / cos theta), the noise-free
    table interpolated here with numpy, and the factor and threshold worked by hand; without the
    extension the same pose reads the plain table."""
    s = phenotype(PRED).sensor("IR1")
    yaw = -s.yaw_deg + theta  # IR1's axis theta from the east wall's normal
    c, si = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
    start = Pose(x_cm=100.0, y_cm=150.0, yaw_deg=yaw)
    sx = start.x_cm + c * s.position[0] - si * s.position[1]
    start = dataclasses.replace(start, x_cm=start.x_cm + (400.0 - 30.0 * math.cos(math.radians(theta))) - sx)
    cfg = dataclasses.replace(ARENA, steps=5, ir_cone_rays=1)
    base = dataclasses.replace(_with_latency(), ir_max_range_cm=Interval.fixed(50.0))

    def first_reading(env):
        log = run_contests([(constant(PRED, STOP, STOP), constant(PREY, STOP, STOP))], cfg, (env, env), [1],
                           starts=[(start, FAR)])[0].robots[0]
        return float(log.ir_distance_cm[0, 0]), int(log.raw[0, 0]), log.draw

    d, plain, _ = first_reading(base)
    d2, slanted, draw = first_reading(dataclasses.replace(base, ir_incidence_exponent=Interval.fixed(1.0)))
    assert draw.ir_incidence_exponent == 1.0
    assert d == pytest.approx(30.0, abs=1e-6) and d2 == d
    rows = base.ir_response
    table = float(np.interp(30.0, [r.distance_cm for r in rows], [r.estimate for r in rows]))  # 165.75
    edge = float(np.interp(50.0, [r.distance_cm for r in rows], [r.estimate for r in rows]))  # 89.25
    f = math.cos(math.radians(theta))
    assert plain == round(table)
    assert slanted == (round(table * f) if table * f >= edge else 0)
    if abs(theta) == 65.0:  # cos 65 deg = 0.42 < 89.25 / 165.75: the slanted wall is out of reach at 30 cm
        assert slanted == 0 and plain > 0


def test_the_engine_gives_each_sensors_angle_of_incidence_on_the_walls() -> None:
    """`sense_surfaces_at`'s cosines (the twin's engine world applies `ir.incidence_exponent` with
    them). Truth: the axis's direction against the normal of the wall it meets, from this test's
    geometry (`_wall_distance` finds which wall); 1 for a beam ending on the other robot."""
    start = Pose(x_cm=150.0, y_cm=120.0, yaw_deg=37.0)
    ir, _, robot, cos_walls = _batch(start).sense_surfaces_at(_pose_array(start))
    ph = phenotype(PRED)
    for j, sid in enumerate(("IR1", "IR2", "IR3", "IR4")):
        s = ph.sensor(sid)
        c, si = math.cos(math.radians(37.0)), math.sin(math.radians(37.0))
        x = start.x_cm + c * s.position[0] - si * s.position[1]
        y = start.y_cm + si * s.position[0] + c * s.position[1]
        a = math.radians(37.0 + s.yaw_deg)
        d = _wall_distance(x, y, 37.0 + s.yaw_deg)
        hx = x + d * math.cos(a)
        on_x_wall = min(abs(hx), abs(hx - 400.0)) < 1e-6
        expect = abs(math.cos(a)) if on_x_wall else abs(math.sin(a))
        assert not robot[0, 0, j] and cos_walls[0, 0, j] == pytest.approx(expect, abs=1e-9), sid
    start, prey = _on_ir1_beam(150.0)
    _, _, robot, cos_walls = _batch(start).sense_surfaces_at(_pose_array(start, prey))
    assert robot[0, 0, 0] and cos_walls[0, 0, 0] == 1.0


def test_a_yaw_gain_range_is_drawn_per_contest_log_uniformly_after_everything_else() -> None:
    """`ContestConfig.drive_kv_turn = [low, high]` is drawn per contest from the contest's world
    stream after its arena and starts, so those are what a number gives; a number draws nothing.
    Truth: the log-uniform law's own quantiles (the median of log kv is the mean of the bounds' logs,
    a quarter of the draws lie below low^(3/4) high^(1/4))."""
    from sim.world.engine import body_of, prepare

    pred, prey = (body_of(read_genome(DATA / f"standard-{s}-20.xml")) for s in ("predator", "prey"))
    env = thesis_preset()
    base = ContestConfig()
    ranged = dataclasses.replace(base, drive_kv_turn=(4.0, 40.0))
    kvs = []
    for seed in range(300):
        a = prepare(base, (env, env), (pred, prey), seed)
        b = prepare(ranged, (env, env), (pred, prey), seed)
        assert a.arena == b.arena and a.start == b.start and a.kv_turn == 4.0
        assert np.array_equal(a.noise_ir[0], b.noise_ir[0])
        assert b.kv_turn == prepare(ranged, (env, env), (pred, prey), seed).kv_turn  # reproducible
        kvs.append(b.kv_turn)
    logs = np.log(kvs)
    assert min(kvs) >= 4.0 and max(kvs) <= 40.0
    assert abs(float(np.median(logs)) - (math.log(4) + math.log(40)) / 2) < 0.15
    assert abs(float(np.mean(np.array(kvs) < 4 ** 0.75 * 40 ** 0.25)) - 0.25) < 0.08


def _pushed_into_the_east_wall(genomes: tuple, env, **config):
    """One contest in a large arena whose predator starts 20 cm from the east wall, facing it,
    with both wheels fast forward throughout (the prey stands still far away)."""

    class Pushing(ContestBatch):
        def _update(self, e: int, ids: np.ndarray, hist: np.ndarray, hall_window: int) -> None:
            super()._update(e, ids, hist, hall_window)
            c = e // int(self.rob.period[0, 0])
            if c < self.rob.cmd.shape[2]:
                self.rob.cmd[0, 0, c] = (2, 2)  # both wheels fast forward
                self.rob.cmd[0, 1, c] = (0, 0)

    cfg = ContestConfig(arena_width_cm=(425.0, 425.0), arena_height_cm=(380.0, 380.0), **config)
    start = (Pose(x_cm=405.0, y_cm=190.0, yaw_deg=0.0), Pose(x_cm=40.0, y_cm=40.0, yaw_deg=0.0))
    return Pushing([genomes], cfg, (env, env), [0], starts=[start]).run()[0]


def test_a_robot_pressed_against_a_wall_turns_with_its_wheels_at_a_high_yaw_gain_and_not_at_the_default() -> None:
    """The range's two ends, driven head-on into the east wall with the right wheel faster (the
    thesis-like speeds, 31 and 34 cm/s). Truth for the high end: differential-drive kinematics,
    (v_r - v_l) / wheel base, the turn a robot keeps when the wall takes none of it (the
    independent world's push-out gives exactly that). At the default gain the contact's friction
    holds the robot: it turns less than a third of that (`benchmarks/wall_contact.py`: 9 deg of 42
    in 3 s; at 40, 36 deg)."""
    from pathlib import Path

    from sim.envelope import read_envelope

    env = read_envelope(Path(__file__).resolve().parents[2] / "bench" / "realities" / "thesis-like.json")
    pred, prey = (read_genome(DATA / f"standard-{s}-20.xml") for s in ("predator", "prey"))
    free = math.degrees((34.0 - 31.0) / 11.0)  # deg/s with both wheels fast forward
    turned = {}
    for kv in (4.0, 40.0):
        res = _pushed_into_the_east_wall((pred, prey), env, steps=30, drive_kv_turn=kv)
        x = res.poses[:, 0, 0]
        k = int(np.argmax(x > x.max() - 1.0))  # the wall met (its face stops the robot)
        assert k <= 6 and x[k:].min() > x.max() - 3.0, (kv, x)  # and pressed against it to the end
        yaw = np.unwrap(np.radians(res.poses[:, 0, 2]))
        turned[kv] = math.degrees(yaw[-1] - yaw[k]) / (res.t_s[-1] - res.t_s[k])
    assert turned[40.0] > 0.75 * free, turned
    assert turned[4.0] < 0.35 * free, turned


def test_a_frictionless_wall_lets_a_pressed_robot_slide_as_the_kinematics_say() -> None:
    """`wall_friction` 0: the robot driven head-on into the east wall, turning left as it presses
    (the thesis-like speeds, right wheel faster; yaw gain 40, where it turns with its wheels). Truth:
    frictionless contact kinematics. The wall takes the normal part of the velocity the equal
    forward and sideways servos ask for, v along the heading, and leaves its tangent part,
    v sin(yaw), so the robot slides by the integral of that over its own heading, within 5 %. At
    the default friction (0.4) the wall holds it to less than 60 % of that. A wall friction of its
    own leaves the default model as it was: the XML differs only where it is set."""
    from pathlib import Path

    from sim.envelope import read_envelope
    from sim.world.mjcf import arena_xml

    env = read_envelope(Path(__file__).resolve().parents[2] / "bench" / "realities" / "thesis-like.json")
    pred, prey = (read_genome(DATA / f"standard-{s}-20.xml") for s in ("predator", "prey"))
    v = (31.0 + 34.0) / 2  # cm/s, both wheels fast forward
    share = {}
    for mu in (0.0, 0.4):
        res = _pushed_into_the_east_wall((pred, prey), env, steps=40, drive_kv_turn=40.0, wall_friction=mu)
        x, y, t = res.poses[:, 0, 0], res.poses[:, 0, 1], res.t_s
        k = int(np.argmax(x > x.max() - 1.0))  # the wall met
        # and pressed against it to the end (turned by 50 deg, the origin stands further off the wall)
        assert k <= 6 and x[k:].min() > x.max() - 6.0, (mu, x)
        yaw = np.unwrap(np.radians(res.poses[:, 0, 2]))
        free_slide = float(np.sum(v * np.sin(yaw[k:-1]) * np.diff(t[k:])))
        assert free_slide > 20.0  # the robot turned enough for the slide to be measured
        share[mu] = (y[-1] - y[k]) / free_slide
    assert abs(share[0.0] - 1.0) < 0.05, share
    assert share[0.4] < 0.6, share
    arena = Arena(width_cm=300.0, height_cm=250.0)
    assert arena_xml(arena, ContestConfig()) == arena_xml(arena, ContestConfig(wall_friction=0.4))
    assert 'condim="1" priority="1"' in arena_xml(arena, ContestConfig(wall_friction=0.0))
    assert 'friction="0.1 0.005 0.0001" priority="1"' in arena_xml(arena, ContestConfig(wall_friction=0.1))


@pytest.mark.parametrize("kv", [4.0, 40.0])
def test_frictionless_walls_keep_every_robot_inside_the_arena(kv: float) -> None:
    """Truth: a robot's origin lies inside its body, which the walls stop, so no origin can ever
    be outside the walls' inner faces. With `wall_friction` 0 given to MuJoCo as a frictional
    contact of zero width (condim 3), the standard pair's contests threw a robot through a wall
    (seed 21 at gain 40: the prey at x -90.6 cm after 52.4 s), and the contest raised
    `ContestPhysicsError`; as a frictionless contact (condim 1) none does. 24 contests at each
    end of the yaw-gain range, on the thesis-like numbers."""
    from pathlib import Path

    from sim.envelope import read_envelope

    env = read_envelope(Path(__file__).resolve().parents[2] / "bench" / "realities" / "thesis-like.json")
    pred, prey = (read_genome(DATA / f"standard-{s}-20.xml") for s in ("predator", "prey"))
    res = run_contests([(pred, prey)] * 24, ContestConfig(drive_kv_turn=kv, wall_friction=0.0), (env, env),
                       list(range(24)))
    for r in res:
        xy = r.poses[..., :2]
        assert np.isfinite(xy).all()
        assert (xy[..., 0] > 0).all() and (xy[..., 0] < r.arena.width_cm).all()
        assert (xy[..., 1] > 0).all() and (xy[..., 1] < r.arena.height_cm).all()


def test_a_contest_whose_robot_leaves_the_arena_is_refused() -> None:
    """The engine's own check, given poses by hand (truth: the arena's bounds): a robot origin
    outside them, or NaN, is refused in one line naming the contest's seed, the robot, where and
    when, and the set-up; poses inside pass."""
    from sim.world.engine import ContestPhysicsError

    pred, prey = (read_genome(DATA / f"standard-{s}-20.xml") for s in ("predator", "prey"))
    cfg = ContestConfig(arena_width_cm=(300.0, 300.0), arena_height_cm=(250.0, 250.0), wall_friction=0.0)
    batch = ContestBatch([(pred, prey)], cfg, (thesis_preset(), thesis_preset()), [7])
    t = np.array([0.0, 0.1, 0.2])
    poses = np.array([[[50.0, 50.0, 0.0], [200.0, 200.0, 0.0]]] * 3)
    batch._check_inside(0, t, poses)
    for k, r, value in ((2, 1, (-3.0, 100.0)), (1, 0, (120.0, 251.0)), (1, 0, (np.nan, 10.0))):
        bad = poses.copy()
        bad[k, r, :2] = value
        with pytest.raises(ContestPhysicsError) as e:
            batch._check_inside(0, t, bad)
        msg = str(e.value)
        assert "\n" not in msg and "seed 7" in msg and ("pred", "prey")[r] in msg and f"{t[k]:.2f} s" in msg
        assert "wall_friction 0" in msg and "300 x 250 cm" in msg


@pytest.mark.parametrize("half, prey_cone", [(0.0, False), (0.0, True), (5.0, False), (10.0, False), (None, False)])
def test_the_envelope_s_beam_half_angle_opens_the_cone_to_it(half, prey_cone) -> None:
    """`ir.beam_half_angle_deg` (envelope extension). Truth: plane geometry. A robot 20 cm from the
    east wall whose sensor's axis meets the wall at 40 deg of incidence: the axis ray travels
    h / cos(40), and of a cone of half-angle a the ray nearest the wall's normal travels
    h / cos(40 - a), the nearest of the beam's rays being the reading's distance. With no beam in
    the envelope the contest set-up's cone (10 deg) is cast; 0 casts the axis alone (as a cone of
    rays all on the axis, so exactly the distance `ir_cone_rays` 1 gives). A batch whose every
    beam is the axis casts the axis alone; with the prey on the set-up's cone (`prey_cone`) it
    casts five rays a beam, the predator's all on its axis."""
    from sim.envelope import Interval

    pred, prey = (read_genome(DATA / f"standard-{s}-20.xml") for s in ("predator", "prey"))
    env = thesis_preset()
    if half is not None:
        env = dataclasses.replace(env, ir_beam_half_angle_deg=Interval.fixed(half))
    cfg = ContestConfig(arena_width_cm=(300.0, 300.0), arena_height_cm=(250.0, 250.0))
    batch = ContestBatch([(pred, prey)], cfg, (env, thesis_preset() if prey_cone else env), [0])
    assert len(batch.offsets) == (1 if half == 0.0 and not prey_cone else 5)
    ph = phenotype(pred)
    sensor = next(sn for sn in ph.sensors if sn.type == "IR")
    k = ("IR1", "IR2", "IR3", "IR4").index(sensor.id)
    yaw = math.radians(40.0 - sensor.yaw_deg)  # the sensor's axis 40 deg off the east wall's normal
    c, s_ = math.cos(yaw), math.sin(yaw)
    sx, sy, _ = sensor.position
    ox, oy = sx * c - sy * s_, sx * s_ + sy * c
    h = 20.0  # the sensor's distance from the wall
    x = 300.0 - h - ox
    poses = np.array([[[x * 0.01, (125.0 - oy) * 0.01, yaw], [0.5, 0.5, 0.0]]])
    ir, _ = batch.sense_at(poses)
    a = 10.0 if half is None else half
    assert ir[0, 0, k] == pytest.approx(h / math.cos(math.radians(40.0 - a)), abs=0.05), (half, ir[0, 0])
