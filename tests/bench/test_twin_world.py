"""The twin's world obeys its reality profile: speeds, dead time, IR sample-and-hold and delay, walls."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from bench.realities import read_reality
from bench.twin.world import TwinRobot, TwinWorld
from calibration.recording import SensorMount
from calibration.synth import default_robot

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)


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
    lat = real.actuation_latency_s.estimate
    run(w, 0.0, 1.0)
    words["pred"] = ("fastforward", "fastforward")
    run(w, 1.0, 1.0 + lat - 0.015)
    assert abs(w.poses()["pred"][0] - 100.0) < 0.05  # not yet moving
    t = run(w, 1.0 + lat - 0.015, 1.0 + lat + 0.05)
    assert w.poses()["pred"][0] - 100.0 > 0.3  # moving soon after the dead time
    run(w, t, 1.5 + lat)  # up to speed
    path, last = 0.0, w.poses()["pred"]
    t = 1.5 + lat
    while t < 2.5 + lat - 1e-9:
        t += 0.005
        w.step(t)
        p = w.poses()["pred"]
        path += math.hypot(*(p[:2] - last[:2]))
        last = p
    ff = real.motor_speed_cm_s
    v = (ff["left"]["fastforward"].estimate + ff["right"]["fastforward"].estimate) / 2
    assert abs(path - v * 1.0) < 0.3  # 1 s of driving at the profile's speed (its mean wheel speed)


def test_a_profiles_acceleration_limit_ramps_the_wheels() -> None:
    """A profile's `actuation_accel_cm_s2`: after the dead time each wheel's speed rises at that
    acceleration. Truth: the limit's definition, a speed linear in time at slope A from the dead
    time until the command's speed (v = 32.5 cm/s reached after 0.65 s at A = 50). The drive's
    servos follow such a slow ramp with a constant delay, so the slope of the tracked speed is A;
    without the limit the speed is up within 0.25 s."""
    from sim.envelope import Interval

    spec = dataclasses.replace(default_robot("pred", 10), sensors=(SensorMount("IR1", "ir", (8.0, 0.0), 0.0),))
    base = dataclasses.replace(read_reality("thesis-like"), actuation_time_constant_s=None)
    lat, accel = base.actuation_latency_s.estimate, 50.0
    speeds = {}
    limited = dataclasses.replace(base, actuation_accel_cm_s2=Interval.fixed(accel))
    for name, real in (("free", base), ("ramp", limited)):
        words = {"pred": ("stop", "stop")}
        w = TwinWorld(real, [TwinRobot(spec, np.array([100.0, 140.0, 0.0]), motors=lambda words=words: words["pred"])],
                      (325.0, 280.0), seed=1)
        run(w, 0.0, 1.0)
        words["pred"] = ("fastforward", "fastforward")
        t, xs = 1.0, []
        while t < 2.5:
            t = run(w, t, t + 0.02)
            xs.append((t - 1.0 - lat, w.poses()["pred"][0]))
        a = np.array(xs)
        speeds[name] = (a[1:, 0], np.diff(a[:, 1]) / np.diff(a[:, 0]))
    ts, v = speeds["ramp"]
    ramp = (ts > 0.15) & (ts < 0.5)
    assert np.polyfit(ts[ramp], v[ramp], 1)[0] == pytest.approx(accel, rel=0.06)
    ff = base.motor_speed_cm_s
    top = (ff["left"]["fastforward"].estimate + ff["right"]["fastforward"].estimate) / 2
    assert np.median(v[ts > 1.0]) == pytest.approx(top, rel=0.03)  # the same speed once up
    tf, vf = speeds["free"]
    assert np.median(vf[(tf > 0.25) & (tf < 0.5)]) == pytest.approx(top, rel=0.03)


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
    assert abs(np.median(gaps) - real.ir_timing()[1]) <= 0.006
    # move out of range: the reading drops to 0 only after the delay
    w.place({"pred": (150.0, 140.0, 0.0)})
    t_move = t
    while w.readings("pred")[0][0] != 0:
        w.step(t)
        t += 0.005
    delay, refresh = real.ir_timing()
    assert delay - 0.01 <= t - t_move <= delay + refresh + 0.02


def test_a_sample_or_command_due_exactly_a_delay_ago_is_shown_on_time() -> None:
    """The worlds' timelines (`bench.twin.timeline`): at world step k (time t0 + k / 100, as the
    worlds are stepped) the sample taken 150 ms before, at step k - 15, is the one shown, and the
    command given 120 ms before is in force. Truth: the definition, "at or before t", on the steps'
    nominal times. Before the tolerance, rounding in t - delay held 6-30 % of them a step late."""
    from collections import deque

    from bench.twin.timeline import command_at, delayed

    for t0 in (-2.0, 0.0, 100.0):
        times = [t0 + k / 100 for k in range(2000)]
        samples = deque((t, np.array([k])) for k, t in enumerate(times))
        commands = deque((t, f"w{k}", "stop") for k, t in enumerate(times))
        late_ir = [k for k in range(15, 2000) if int(delayed(samples, times[k] - 0.15, np.array([-1]))[0]) != k - 15]
        late_cmd = [k for k in range(12, 2000) if command_at(commands, times[k] - 0.12)[0] != f"w{k - 12}"]
        assert late_ir == [] and late_cmd == [], (t0, late_ir[:5], late_cmd[:5])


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


def test_a_robot_at_a_wall_stays_in_the_arena_while_it_pushes() -> None:
    w, words = world(motor_time_constant_s=0.0)
    w.place({"pred": (100.0, 200.0, 70.0)})
    words["pred"] = ("slowforward", "slowforward")
    run(w, 0.0, 8.0)
    p = w.poses()["pred"]
    assert 250.0 < p[1] < 280.0 - 6.0  # at the top wall, inside it


def test_the_twin_drives_its_robots_as_the_simulator_does() -> None:
    """Both robots of a simulated contest (perfect world), replayed from their command logs on a
    twin of a perfect reality, follow the simulated paths, contacts included, and read what the
    simulated robots read."""
    from bench.lab import LabRobot, robot_spec
    from sim.config import ContestConfig
    from sim.controller import COMMAND_WORDS
    from sim.envelope import perfect_preset
    from sim.genome.xmlio import read_genome
    from sim.world.engine import run_contests

    data = Path(__file__).resolve().parent.parent / "data"
    genomes = [read_genome(data / f"standard-{s}-20.xml") for s in ("predator", "prey")]
    cfg = ContestConfig(steps=300)
    env = perfect_preset()
    res = run_contests([(genomes[0], genomes[1])], cfg, (env, env), [12])[0]
    names = ("pred", "prey")
    logs = {n: res.robots[k] for k, n in enumerate(names)}

    def words(name: str, t: float) -> tuple[str, str]:
        log = logs[name]
        u = int(np.searchsorted(log.update_t_s, t + 1e-9, side="right")) - 1
        left, right = log.commands[max(u, 0)]
        return COMMAND_WORDS[int(left)], COMMAND_WORDS[int(right)]

    clock = {"t": 0.0}
    robots = []
    for k, n in enumerate(names):
        spec = robot_spec(n, LabRobot(marker_id=10 + k), genomes[k])
        robots.append(TwinRobot(spec, res.poses[0, k].copy() * [1, 1, math.pi / 180],
                                motors=lambda n=n: words(n, clock["t"]), genome=genomes[k]))
    twin = TwinWorld(env, robots, (res.arena.width_cm, res.arena.height_cm), seed=0)
    t_end = float(res.t_s[-1])
    gaps, ir_diff, brush_diff, seen = [], [], [], 0
    while clock["t"] <= t_end + 1e-9:
        twin.step(clock["t"])
        i = int(round(clock["t"] / cfg.step_s))
        if abs(i * cfg.step_s - clock["t"]) < 1e-9 and i < len(res.t_s):
            p = twin.poses()
            gaps.append(max(math.hypot(*(p[n][:2] - res.poses[i, k, :2])) for k, n in enumerate(names)))
            for n in names:
                u = int(np.searchsorted(logs[n].update_t_s, clock["t"] - 1e-9))
                if u < len(logs[n].update_t_s) and abs(logs[n].update_t_s[u] - clock["t"]) < 1e-9 and u > 0:
                    ir, brush, _ = twin.readings(n)
                    raw = logs[n].raw[u]
                    ir_diff.append(int(np.abs(np.array(ir) - raw[:4]).max()))
                    brush_diff.append(int(np.abs(np.array(brush) - raw[4:8]).max()))
                    seen += int(raw[:4].max() > 0)
        clock["t"] = round(clock["t"] + 0.005, 6)
    gaps_a = np.array(gaps)
    # what the boards are told: the engine's own readings, update for update
    assert seen > 20 and max(ir_diff) == 0 and max(brush_diff) == 0, (seen, max(ir_diff), max(brush_diff))
    moved = max(float(np.hypot(*(res.poses[-1, k, :2] - res.poses[0, k, :2]))) for k in range(2))
    assert moved > 50.0  # the robots went somewhere
    assert res.caught and gaps_a.max() < 1e-6, gaps_a.max()  # the same physics, step for step, up to the catch


def test_the_camera_sees_poses_between_the_world_steps() -> None:
    """`poses_at` (what the twin's camera renders) interpolates between the world's steps and
    carries on past the newest, so a frame shows the world at its own time, not the last step's.
    Truth: a robot moving at a constant 30 cm/s and turning at 2 rad/s through yaw = pi, sampled
    every 10 ms, whose pose at any time is known in closed form."""
    from collections import deque

    from bench.twin.timeline import EXTRAPOLATE_S, _pose_at

    def truth(t: float) -> np.ndarray:
        yaw = (math.pi - 0.3 + 2.0 * t + math.pi) % (2 * math.pi) - math.pi
        return np.array([10.0 + 30.0 * t, 5.0, yaw])

    hist = deque((k * 0.01, truth(k * 0.01)) for k in range(31))  # 0 .. 0.30 s, crossing yaw = pi at 0.15 s
    for t in (0.004, 0.155, 0.2999, 0.31, 0.33):
        got = _pose_at(hist, t, hist[-1][1])
        want = truth(t)
        assert abs(got[0] - want[0]) < 1e-9, t
        assert abs((got[2] - want[2] + math.pi) % (2 * math.pi) - math.pi) < 1e-9, t
    far = _pose_at(hist, 0.30 + 10 * EXTRAPOLATE_S, hist[-1][1])  # carried on at most EXTRAPOLATE_S
    assert abs(far[0] - truth(0.30 + EXTRAPOLATE_S)[0]) < 1e-9
    assert np.allclose(_pose_at(hist, -1.0, hist[-1][1]), truth(0.0))


def test_a_profile_with_the_robots_own_table_reads_the_other_robot_from_it() -> None:
    """The engine twin reads the other robot from the profile's `ir.robot_response` (a flat 77 here,
    noise-free) and 0 beyond `ir.robot_max_range_cm`, and walls from `ir.response` as before.
    Truth: the two tables' own numbers, set here; the other robot 40 cm ahead of IR1."""
    from sim.envelope import Interval, ResponseRow

    real = read_reality("thesis-like")
    real = dataclasses.replace(real, ir_response=tuple(dataclasses.replace(r, low=r.estimate, high=r.estimate)
                                                       for r in real.ir_response),
                               ir_robot_response=(ResponseRow(0.0, 77.0, 77.0, 77.0),
                                                  ResponseRow(100.0, 77.0, 77.0, 77.0)),
                               ir_robot_max_range_cm=Interval.fixed(60.0))

    def reading(reality, other_x: float, x: float = 100.0) -> int:
        spec = dataclasses.replace(default_robot("pred", 10), sensors=(SensorMount("IR1", "ir", (8.0, 0.0), 0.0),))
        other = dataclasses.replace(default_robot("prey", 11), sensors=())
        robots = [TwinRobot(spec, np.array([x, 140.0, 0.0]), motors=lambda: ("stop", "stop")),
                  TwinRobot(other, np.array([other_x, 140.0, math.pi]), motors=lambda: ("stop", "stop"))]
        w = TwinWorld(reality, robots, (325.0, 280.0), seed=1)
        run(w, 0.0, 1.0)
        return int(w.readings("pred")[0][0])

    assert reading(real, 160.0) == 77  # the other robot's front about 40 cm from the sensor: its table
    cut = dataclasses.replace(real, ir_robot_max_range_cm=Interval.fixed(20.0))
    assert reading(cut, 160.0) == 0  # beyond the robot's own range
    # facing a wall 25 cm from the sensor, the other robot behind: the walls' table, either way
    rows = real.ir_response
    wall = int(np.rint(np.interp(25.0, [r.distance_cm for r in rows], [r.estimate for r in rows])))
    assert reading(real, 100.0, x=292.0) == wall == reading(cut, 100.0, x=292.0)


@pytest.mark.parametrize("theta", [0.0, 40.0, 70.0])
def test_a_profile_with_an_incidence_exponent_reads_slanted_walls_dimmer_and_nearer(theta: float) -> None:
    """A reality profile's `ir.incidence_exponent` (here 1, noise-free table): IR1 meets the east
    wall 25 cm along its axis at theta from the wall's normal, and reads cos(theta) times what the
    same pose reads without the exponent (within rounding), or 0 where that signal is below the
    table's estimate at the range (the threshold on the signal; at 70 deg, 0.34 of ~147 is below
    the ~60 at 45 cm). Truth: the extension's definition, against this world's own plain reading."""
    from sim.envelope import Interval

    real = read_reality("thesis-like")
    real = dataclasses.replace(real, ir_response=tuple(dataclasses.replace(r, low=r.estimate, high=r.estimate)
                                                       for r in real.ir_response))
    slant = dataclasses.replace(real, ir_incidence_exponent=Interval.fixed(1.0))
    a = math.radians(theta)
    x = 325.0 - 25.0 * math.cos(a) - 8.0 * math.cos(a)  # the sensor 8 cm ahead of the centre, 25 cm to the wall

    def reading(reality) -> int:
        spec = dataclasses.replace(default_robot("pred", 10), sensors=(SensorMount("IR1", "ir", (8.0, 0.0), 0.0),))
        w = TwinWorld(reality, [TwinRobot(spec, np.array([x, 140.0, a]), motors=lambda: ("stop", "stop"))],
                      (325.0, 280.0), seed=1)
        run(w, 0.0, 1.0)
        return int(w.readings("pred")[0][0])

    plain, slanted = reading(real), reading(slant)
    assert plain > 100
    f = math.cos(a)
    rows = real.ir_response
    edge = float(np.interp(real.ir_max_range_cm.estimate, [r.distance_cm for r in rows], [r.estimate for r in rows]))
    if plain * f >= edge + 1:
        assert abs(slanted - plain * f) <= 1.0, (plain, slanted)
    else:
        assert slanted == 0 and theta == 70.0


def test_the_engine_worlds_yaw_gain_at_walls_is_the_profiles_unmodelled_drive_kv_turn(tmp_path: Path) -> None:
    """A robot driven head-on into the east wall with its right wheel faster (thesis-like: 31 and
    34 cm/s). Truth for the high gain: differential-drive kinematics, (v_r - v_l) / wheel base, the
    turn a wall that takes none of it leaves; at the simulator's default of 4 the contact holds
    most of it (tests/sim/test_world.py shows the same in the contest engine). A gain that is
    not a positive number is refused when the profile is read, naming the file and the field."""
    import json

    from bench.errors import BenchError

    free = (34.0 - 31.0) / 11.0  # rad/s
    turned = {}
    for kv in (None, 40.0):
        w, words = world(**({} if kv is None else {"drive_kv_turn": kv}))
        w.place({"pred": (300.0, 140.0, 0.0)})
        words["pred"] = ("fastforward", "fastforward")
        run(w, 0.0, 2.0)  # at the wall by then
        yaw0 = float(w.poses()["pred"][2])
        run(w, 2.0, 5.0)
        p = w.poses()["pred"]
        assert p[0] > 325.0 - 15.0, p  # still pressed against it
        turned[kv] = ((float(p[2]) - yaw0 + math.pi) % (2 * math.pi) - math.pi) / 3.0
    assert turned[40.0] > 0.75 * free and turned[None] < 0.35 * free, turned
    doc = json.loads(Path(read_reality.__code__.co_filename).with_name("thesis-like.json").read_text())
    for bad in (0, -4, "x", True):
        doc["unmodelled"]["drive_kv_turn"] = bad
        f = tmp_path / f"kv-{bad}.json"
        f.write_text(json.dumps(doc))
        with pytest.raises(BenchError, match=f"{f}: field unmodelled.drive_kv_turn"):
            read_reality(str(f))


@pytest.mark.parametrize("half", [None, 0.0])
def test_a_profile_with_a_beam_half_angle_reads_along_that_beam(half) -> None:
    """A reality profile's `ir.beam_half_angle_deg` (noise-free table), one robot (the twin's own
    beams, not the engine's): IR1 meets the east wall at 40 deg from its normal, its axis 25 cm
    long. Truth: plane geometry and the profile's table. The simulator's cone (no beam in the
    profile) reads at its edge ray's distance, 25 cos(40) / cos(30) = 22.1 cm; with 0, the axis
    alone, at 25 cm."""
    from sim.envelope import Interval

    real = read_reality("thesis-like")
    real = dataclasses.replace(real, ir_response=tuple(dataclasses.replace(r, low=r.estimate, high=r.estimate)
                                                       for r in real.ir_response))
    if half is not None:
        real = dataclasses.replace(real, ir_beam_half_angle_deg=Interval.fixed(half))
    a = math.radians(40.0)
    x = 325.0 - 25.0 * math.cos(a) - 8.0 * math.cos(a)
    spec = dataclasses.replace(default_robot("pred", 10), sensors=(SensorMount("IR1", "ir", (8.0, 0.0), 0.0),))
    w = TwinWorld(real, [TwinRobot(spec, np.array([x, 140.0, a]), motors=lambda: ("stop", "stop"))],
                  (325.0, 280.0), seed=1)
    run(w, 0.0, 1.0)
    d = 25.0 if half == 0.0 else 25.0 * math.cos(a) / math.cos(math.radians(30.0))
    rows = real.ir_response
    want = int(np.rint(np.interp(d, [r.distance_cm for r in rows], [r.estimate for r in rows])))
    assert int(w.readings("pred")[0][0]) == want
