"""The turn kept at walls (calibration.fit_walls) and the gain fit on top of it (bench.walls).

Truth: differential-drive kinematics written out here. A robot's poses are made in closed form:
in open space it turns at the rate its wheels ask, (v_r - v_l) / base; pressed against a wall it
turns at a known fraction of it, held against the wall by its corner. Nothing of the estimator,
the tracker, the simulator or the twin makes these poses."""

from __future__ import annotations

import math
import subprocess

import numpy as np
import pytest

from bench.walls import fit_gain, verdict
from calibration.fit_walls import WallTurn, turn_samples, wall_turn
from sim.envelope import COMMANDS

from ..conftest import gapbench_cmd

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)

SPEEDS = {"left": {"fastforward": 30.0, "slowforward": 12.0, "stop": 0.0, "slowreverse": -12.0, "fastreverse": -30.0},
          "right": {"fastforward": 30.0, "slowforward": 12.0, "stop": 0.0, "slowreverse": -12.0, "fastreverse": -30.0}}
BASE = 11.0
FOOT = np.array([[-6.0, -5.0], [6.0, -5.0], [6.0, 5.0], [-6.0, 5.0]])
ARENA = (300.0, 250.0)
LATENCY = 0.1
SEG_S = 1.5
DT = 1 / 30
PAIRS = (("slowforward", "fastforward"), ("fastforward", "slowforward"), ("stop", "fastforward"))


def _pressed_x(yaw: float, gap: float) -> float:
    """The centre's x that leaves the footprint's leftmost corner `gap` cm from the wall x = 0."""
    c, s = math.cos(yaw), math.sin(yaw)
    return gap - min(c * px - s * py for px, py in FOOT)


def _track(kept_at_wall: float, n_pairs: int = 12, noise: float = 0.0, seed: int = 0):
    """Commands and poses: stretches alternating between open space (centre of the arena) and
    pressed against the wall x = 0 facing it, each turning left or right (`PAIRS` in turn), the
    robot placed at each stretch's start."""
    rng = np.random.default_rng(seed)
    cmd_t, left, right, t, pose = [], [], [], [], []
    now = 0.0
    for c in np.arange(-1.0, 0.0, 0.1):  # standing still before and after: no samples
        cmd_t.append(c)
        left.append(COMMANDS.index("stop"))
        right.append(COMMANDS.index("stop"))
    for k in range(2 * n_pairs):
        at_wall = k % 2 == 1
        lw, rw = PAIRS[k % len(PAIRS)]  # neighbours differ: each stretch is a command segment of its own
        asked = (SPEEDS["right"][rw] - SPEEDS["left"][lw]) / BASE
        rate = asked * (kept_at_wall if at_wall else 1.0)
        yaw0 = math.pi + 0.2 * ((k // 2) % 3 - 1) if at_wall else 0.3 * k
        for c in np.arange(now, now + SEG_S, 0.1):  # telemetry lines every 0.1 s
            cmd_t.append(c)
            left.append(COMMANDS.index(lw))
            right.append(COMMANDS.index(rw))
        for ts in np.arange(now, now + SEG_S, DT):
            since = max(0.0, ts - now - LATENCY)
            yaw = yaw0 + rate * since
            if at_wall:
                x, y = _pressed_x(yaw, 0.5), 125.0
            else:
                x, y = 150.0, 125.0
            t.append(ts)
            pose.append((x + rng.normal(0, noise), y + rng.normal(0, noise), yaw + rng.normal(0, noise / 20)))
        now += SEG_S
    for c in np.arange(now, now + 1.0, 0.1):
        cmd_t.append(c)
        left.append(COMMANDS.index("stop"))
        right.append(COMMANDS.index("stop"))
    return (np.array(cmd_t), np.array(left), np.array(right), np.array(t), np.array(pose))


def _samples(kept: float, **kw):
    cmd_t, left, right, t, pose = _track(kept, **kw)
    return turn_samples(cmd_t, left, right, t, pose, footprint=FOOT, arena_cm=ARENA, wheel_base_cm=BASE,
                        speeds=SPEEDS, latency_s=LATENCY)


@pytest.mark.parametrize("kept", [1.0, 0.5, 0.1, -0.3])
def test_the_turn_kept_at_a_wall_is_the_fraction_the_kinematics_turned(kept):
    """Half the wheels' turn at the wall and all of it in open space: the ratio is 0.5 (and 1,
    0.1, a wrong-way -0.3), with tracking noise of 0.3 cm and 0.9 deg; the interval holds it."""
    s = _samples(kept, noise=0.3)
    w = wall_turn(s)
    # a noisy corner may leave the 1.5 cm band for a frame: that stretch is then no wall sample
    assert w.n_free == 12 and w.n_wall >= 11
    assert w.free == pytest.approx(1.0, abs=0.03)
    assert w.ratio == pytest.approx(kept, abs=0.04)
    assert w.ci95[0] - 0.02 <= kept <= w.ci95[1] + 0.02


def test_stretches_near_the_other_robot_or_an_obstacle_and_short_or_straight_ones_do_not_count():
    """The other robot's centre within 40 cm, or an obstacle's disc within 5 cm, makes a stretch
    neither free nor at a wall; a straight command asks no turn and is no sample."""
    cmd_t, left, right, t, pose = _track(0.5)
    common = dict(footprint=FOOT, arena_cm=ARENA, wheel_base_cm=BASE, speeds=SPEEDS, latency_s=LATENCY)
    near = pose[:, :2] + np.array([30.0, 0.0])  # the other robot 30 cm away all the time
    assert {x.place for x in turn_samples(cmd_t, left, right, t, pose, other_xy=near, **common)} == {""}
    far = pose[:, :2] + np.array([0.0, 100.0])
    assert {x.place for x in turn_samples(cmd_t, left, right, t, pose, other_xy=far, **common)} == {"wall", "free"}
    disc = ((150.0, 125.0, 10.0),)  # over the open-space stretches
    places = [x.place for x in turn_samples(cmd_t, left, right, t, pose, obstacles=disc, **common)]
    assert places.count("free") == 0 and places.count("wall") == 12
    straight = np.full_like(left, COMMANDS.index("fastforward"))
    assert turn_samples(cmd_t, straight, straight, t, pose, **common) == []
    assert wall_turn(_samples(0.5, n_pairs=4)).ratio is None  # 4 stretches of each: not measured


def _wt(ratio: float | None, ci: tuple[float, float] | None = None) -> WallTurn:
    return WallTurn(1.0, ratio, ratio, ci, 50, 20, 30.0)


def test_the_gain_is_read_off_the_simulated_ratios_between_the_gains_that_bracket_the_bench():
    """Truth: linear interpolation in log gain, done by hand. The bench's 0.6 between 0.4 at 8 and
    0.8 at 32 is half-way in log gain: 16. A bench above every gain tried says so."""
    sims = {4.0: _wt(0.1), 8.0: _wt(0.4), 32.0: _wt(0.8)}
    fit = fit_gain(_wt(0.6, (0.35, 0.85)), sims)
    assert fit.estimate == pytest.approx(16.0) and fit.consistent == (8.0, 32.0)
    assert "drive_kv_turn 16 matches it" in verdict(fit, 4.0) and "keeps 0.10: outside" in verdict(fit, 4.0)
    high = fit_gain(_wt(1.0, (0.95, 1.05)), sims)
    assert high.estimate is None and high.bound == "above" and high.consistent == ()
    assert "more than every gain tried (32)" in verdict(high, 32.0)
    assert "not measured" in verdict(fit_gain(_wt(None), sims), 4.0)


def test_the_walls_grid_names_the_frictions_and_gains_that_keep_both_the_turn_and_the_slide():
    """Truth: the intervals, compared by hand. The bench kept 0.9 (0.8-1.0) of its turn and 1.0
    (0.95-1.1) of its slide; of the four walls simulated only friction 0 at gain 40 has both
    inside; without it the line names the pairs that keep each."""
    from bench.walls import grid_verdict, wall_grid

    turns = {0.4: {4.0: _wt(0.7), 40.0: _wt(0.92)}, 0.0: {4.0: _wt(0.85), 40.0: _wt(0.97)}}
    slides = {0.4: {4.0: _wt(-1.3), 40.0: _wt(0.5)}, 0.0: {4.0: _wt(1.2), 40.0: _wt(1.02)}}
    grid = wall_grid(_wt(0.9, (0.8, 1.0)), _wt(1.0, (0.95, 1.1)), turns, slides)
    assert [(r["wall_friction"], r["drive_kv_turn"], r["turn_consistent"], r["slide_consistent"]) for r in grid] == [
        (0.4, 4.0, False, False), (0.4, 40.0, True, False), (0.0, 4.0, True, False), (0.0, 40.0, True, True)]
    assert grid_verdict(grid) == ("walls: both the bench's turn and its slide are kept by wall_friction 0 with "
                                  "drive_kv_turn 40")
    slides[0.0][40.0] = _wt(0.6)
    line = grid_verdict(wall_grid(_wt(0.9, (0.8, 1.0)), _wt(1.0, (0.95, 1.1)), turns, slides))
    assert line.startswith("walls: no wall friction and gain tried keeps both") and line.endswith("the slide by none")
    assert "not both measured" in grid_verdict(wall_grid(_wt(0.9, (0.8, 1.0)), _wt(None), turns, slides))


def test_walls_refuses_bad_gains_and_scripts_in_one_line(tmp_path):
    """The house rule for bad input: one line naming the option or the file and field, no traceback."""
    from sim.envelope import thesis_preset, write_envelope

    env = tmp_path / "env.json"
    write_envelope(thesis_preset(), env)
    rec = tmp_path / "rec"
    r = subprocess.run(gapbench_cmd() + ["synth-recording", str(rec), "--seconds", "1", "--quiet"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    for args, needle in [
        (["--gains", "4,x"], "--gains 4,x: expected comma-separated numbers"),
        (["--gains", "0,4"], "--gains 0,4: every gain must be a positive number"),
        (["--config", "nosuch.toml"], "nosuch.toml: no such file or preset"),
        (["--wall-frictions", "0.4,y"], "--wall-frictions 0.4,y: expected comma-separated numbers"),
        (["--wall-frictions", "0.0001"], "--wall-frictions 0.0001: every friction must be 0 or between 0.001"),
        ([], "field protocol: 'motor-steps': a contest recording is needed"),
    ]:
        r = subprocess.run(gapbench_cmd() + ["walls", str(rec), "--envelope", str(env), *args],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode != 0 and needle in r.stderr, (args, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr


def _slide_track(kept: float, n_pairs: int = 12, angle: float = 0.5, noise: float = 0.0, seed: int = 0):
    """Commands and poses of straight driving: stretches alternating between open space, where the
    robot goes ahead at its wheels' speed, and pressed against the wall x = 0, heading into it
    `angle` rad off its normal (to one side or the other in turn), where it slides along the wall
    at `kept` times the wheels' speed along it, v |sin(angle)|."""
    rng = np.random.default_rng(seed)
    cmd_t, left, right, t, pose = [], [], [], [], []
    for c in np.arange(-1.0, 0.0, 0.1):
        cmd_t.append(c)
        left.append(COMMANDS.index("stop"))
        right.append(COMMANDS.index("stop"))
    now = 0.0
    for k in range(2 * n_pairs):
        at_wall = k % 2 == 1
        word = ("slowforward", "fastforward")[k % 2]  # neighbours differ: a command segment each
        v = SPEEDS["left"][word]
        side = 1.0 if (k // 2) % 2 == 0 else -1.0
        yaw = math.pi - side * angle if at_wall else (math.pi if k % 4 == 0 else 0.4 * k)  # some facing -x
        for c in np.arange(now, now + SEG_S, 0.1):
            cmd_t.append(c)
            left.append(COMMANDS.index(word))
            right.append(COMMANDS.index(word))
        for ts in np.arange(now, now + SEG_S, DT):
            since = max(0.0, ts - now - LATENCY)
            if at_wall:  # sin(pi - a) = sin(a): the heading's part along +y is side * sin(angle)
                x, y = _pressed_x(yaw, 0.5), 125.0 + side * kept * v * abs(math.sin(angle)) * since
            else:
                x, y = 150.0 + v * math.cos(yaw) * since, 125.0 + v * math.sin(yaw) * since
            t.append(ts)
            seen = yaw + rng.normal(0, noise / 20)
            # headings as a tracker gives them, in (-pi, pi]: one facing -x jitters across the cut
            wrapped = math.atan2(math.sin(seen), math.cos(seen))
            pose.append((x + rng.normal(0, noise), y + rng.normal(0, noise), wrapped))
        now += SEG_S
    return (np.array(cmd_t), np.array(left), np.array(right), np.array(t), np.array(pose))


@pytest.mark.parametrize("kept", [1.0, 0.5, 0.0])
def test_the_slide_kept_at_a_wall_is_the_fraction_of_the_wheels_motion_along_it(kept):
    """A robot driving straight into a wall 0.5 rad off its normal keeps `kept` of its wheels'
    speed along the wall (1: it slides freely, 0: the wall holds it), and all of its speed in
    open space; with 0.3 cm tracking noise the measure gives `kept` and its interval holds it.
    A robot driving into the wall head-on asks for no slide and is no sample."""
    from calibration.fit_walls import slide_samples

    common = dict(footprint=FOOT, arena_cm=ARENA, wheel_base_cm=BASE, speeds=SPEEDS, latency_s=LATENCY)
    s = slide_samples(*_slide_track(kept, noise=0.3), **common)
    w = wall_turn(s)
    assert w.n_free == 12 and w.n_wall >= 11
    assert w.free == pytest.approx(1.0, abs=0.03)
    assert w.ratio == pytest.approx(kept, abs=0.04)
    assert w.ci95[0] - 0.02 <= kept <= w.ci95[1] + 0.02
    head_on = slide_samples(*_slide_track(kept, angle=0.0), **common)
    assert [x.place for x in head_on] == ["free"] * 12
