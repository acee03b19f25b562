"""How much of its wheels' turn a robot keeps while it presses against a wall.

A robot that drives into a wall and turns its wheels differentially slides along the wall if
the contact is slippery, and barely turns if it grips: where real tyres, bricks and boards fall
between the two is a property of the lab, and the simulator's answer is set by its yaw servo's
gain (`ContestConfig.drive_kv_turn`, docs/simulator.md). This module measures it from where the
robots went, the same way for tracked recordings and for simulated contests, so the two can be
compared.

Every steady stretch of one command pair (its start plus the actuation latency and a settling
time, to its end less a guard, as the motor fit takes them) that asks for a turn rate of at least
`MIN_TURN_RAD_S` is a sample: the turn rate the wheels ask for, (v_right - v_left) / wheel base
from the envelope's speeds, and the turn rate the robot made, the slope of its heading. A sample
is at a wall when a corner of the robot's footprint stays within `WALL_GAP_CM` of an arena wall
for the whole stretch while the robot drives forward into that wall; it is free when every corner
stays at least `FREE_GAP_CM` from the walls and the other robot's centre stays `FREE_OTHER_CM`
away. Stretches near an obstacle count as neither.

The turn kept is the median of made / asked over the samples, a stretch a vote (a median: at walls
a few stretches pivot on a corner or are knocked by the other robot, and in the simulator some
turn the wrong way, so a least-squares slope follows its tails); the figure is its ratio at walls
to that in free space, so a common error of the speeds (a battery that ran down, a wrong speed
table) cancels out. 1 means the walls do not hold the robot's turn; 0 that they hold it still.

The slide (`slide_samples`) is measured the same way on the stretches that drive forward: at a
wall, the robot's speed along it against its wheels' forward speed along it; in open space, its
speed along its heading against its wheels' forward speed. 1 means a pressed robot slides along
the wall as freely as it drives; 0 that the wall holds it where it met it.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from calibration.fit_motion import END_GUARD_S, MIN_STEADY_S, SETTLE_S, RobotRun, command_segments
from sim.envelope import COMMANDS

WALL_GAP_CM = 1.5  # a corner this close to a wall all through the stretch: touching it (tracking noise ~0.3 cm)
FREE_GAP_CM = 5.0  # every corner at least this far from the walls: in open space
FREE_OTHER_CM = 40.0  # and the other robot's centre at least this far away
MIN_TURN_RAD_S = 0.3  # stretches asking for less turn say little about how much of it is kept
MIN_FORWARD_CM_S = 5.0  # and at a wall, the wheels drive the robot forward at least this fast
MIN_SLIDE_CM_S = 2.0  # and at a wall, their forward speed along it is at least this
WALL_NORMALS = ((-1.0, 0.0), (1.0, 0.0), (0.0, -1.0), (0.0, 1.0))  # outward, walls -x, +x, -y, +y
MIN_SAMPLES = 8  # fewer stretches at walls (or in open space) than this: not measured
MIN_POSES = 4  # pose samples in a stretch


@dataclass(frozen=True)
class TurnSample:
    """One steady stretch: where it was, how long, the turn rate asked for and made (rad/s)."""

    place: str  # "wall", "free" or "" (neither)
    seconds: float
    asked: float
    made: float


@dataclass(frozen=True)
class WallTurn:
    """The turn kept at walls against that in open space, over a set of samples."""

    free: float | None  # turn kept in open space (made / asked); None without MIN_SAMPLES
    wall: float | None
    ratio: float | None  # wall / free
    ci95: tuple[float, float] | None  # of the ratio, bootstrap over the samples of each place
    n_free: int
    n_wall: int
    seconds_wall: float

    def to_dict(self) -> dict[str, object]:
        def r(v: float | None) -> float | None:
            return None if v is None else round(v, 4)

        return {"free": r(self.free), "wall": r(self.wall), "ratio": r(self.ratio),
                "ci95": None if self.ci95 is None else [round(self.ci95[0], 4), round(self.ci95[1], 4)],
                "n_free": self.n_free, "n_wall": self.n_wall, "seconds_wall": round(self.seconds_wall, 2)}


def _corners(pose: np.ndarray, footprint: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World x and y (n, k) of the footprint's k corners at n poses (x, y, yaw rad)."""
    c, s = np.cos(pose[:, 2])[:, None], np.sin(pose[:, 2])[:, None]
    px = pose[:, 0:1] + c * footprint[None, :, 0] - s * footprint[None, :, 1]
    py = pose[:, 1:2] + s * footprint[None, :, 0] + c * footprint[None, :, 1]
    return px, py


def _stretches(cmd_t: np.ndarray, left: np.ndarray, right: np.ndarray, t: np.ndarray, pose: np.ndarray,
               speeds: dict[str, dict[str, float]],
               latency_s: float) -> Iterator[tuple[float, float, np.ndarray, np.ndarray, float, float]]:
    """Each steady stretch of one command pair with enough poses: (start, end, pose mask, poses,
    left speed, right speed) (cm/s from the envelope's table)."""
    for seg in command_segments(cmd_t, np.asarray(left, int), np.asarray(right, int))[1:]:  # first: start unknown
        a, b = seg.start + latency_s + SETTLE_S, seg.end - END_GUARD_S
        if b - a < MIN_STEADY_S:
            continue
        m = (t >= a) & (t <= b) & np.isfinite(pose).all(axis=1)
        if m.sum() < MIN_POSES:
            continue
        yield a, b, m, pose[m], speeds["left"][COMMANDS[seg.left]], speeds["right"][COMMANDS[seg.right]]


def _place(x: np.ndarray, forward: float, *, footprint: np.ndarray, arena_cm: tuple[float, float],
           other_xy: np.ndarray | None, obstacles: tuple[tuple[float, float, float], ...]) -> tuple[str, int]:
    """Where a stretch's poses `x` were: "wall" (pressed against wall k, driving into it at
    `forward` cm/s), "free" or "" (neither), and the nearest wall's index (-x, +x, -y, +y)."""
    w, h = arena_cm
    px, py = _corners(x, footprint)
    gaps = np.stack([px.min(1), w - px.max(1), py.min(1), h - py.max(1)])  # (4 walls, n)
    wall = int(np.argmin(gaps.min(axis=1)))
    if any(float(np.min(np.hypot(px - ox, py - oy))) < r + FREE_GAP_CM for ox, oy, r in obstacles):
        return "", wall
    nx, ny = WALL_NORMALS[wall]
    into = math.cos(float(x[0, 2])) * nx + math.sin(float(x[0, 2])) * ny
    far = other_xy is None or bool(np.all(np.hypot(*(x[:, :2] - other_xy).T) >= FREE_OTHER_CM))
    if gaps[wall].max() <= WALL_GAP_CM and forward >= MIN_FORWARD_CM_S and into > 0 and far:
        return "wall", wall
    if gaps.min() >= FREE_GAP_CM and far:
        return "free", wall
    return "", wall


def turn_samples(cmd_t: np.ndarray, left: np.ndarray, right: np.ndarray, t: np.ndarray, pose: np.ndarray, *,
                 footprint: np.ndarray, arena_cm: tuple[float, float], wheel_base_cm: float,
                 speeds: dict[str, dict[str, float]], latency_s: float, other_xy: np.ndarray | None = None,
                 obstacles: tuple[tuple[float, float, float], ...] = ()) -> list[TurnSample]:
    """The samples of one robot. `cmd_t`, `left`, `right`: the times of its command lines and the
    commands (indices into `sim.envelope.COMMANDS`); `t`, `pose`: its poses (x, y cm, yaw rad);
    `footprint`: its outline in its own frame (cm); `other_xy`: the other robot's centre at `t`;
    `obstacles`: (x, y, radius cm) discs that cover the arena's obstacles."""
    cmd_t, t, pose = np.asarray(cmd_t, float), np.asarray(t, float), np.asarray(pose, float)
    out = []
    for a, b, m, x, vl, vr in _stretches(cmd_t, left, right, t, pose, speeds, latency_s):
        asked = (vr - vl) / wheel_base_cm
        if abs(asked) < MIN_TURN_RAD_S:
            continue
        made = float(np.polyfit(t[m], np.unwrap(x[:, 2]), 1)[0])
        place, _ = _place(x, (vl + vr) / 2, footprint=footprint, arena_cm=arena_cm,
                          other_xy=None if other_xy is None else other_xy[m], obstacles=obstacles)
        out.append(TurnSample(place, float(b - a), float(asked), made))
    return out


def slide_samples(cmd_t: np.ndarray, left: np.ndarray, right: np.ndarray, t: np.ndarray, pose: np.ndarray, *,
                  footprint: np.ndarray, arena_cm: tuple[float, float], wheel_base_cm: float,
                  speeds: dict[str, dict[str, float]], latency_s: float, other_xy: np.ndarray | None = None,
                  obstacles: tuple[tuple[float, float, float], ...] = ()) -> list[TurnSample]:
    """The slide samples of one robot (arguments as `turn_samples`): the steady stretches whose
    wheels drive it forward at least `MIN_FORWARD_CM_S`. At a wall (pressed into it, as for the
    turn) `asked` is the wheels' forward speed along the wall, v |cos(heading, wall)| averaged
    over the stretch, at least `MIN_SLIDE_CM_S` and to one side all through it (a robot driving
    head-on, or turning through the wall's normal, has no one direction to slide in), and `made`
    the robot's speed along the wall in that direction; in open space `asked` is the forward
    speed and `made` the speed along its heading. Speeds in cm/s."""
    cmd_t, t, pose = np.asarray(cmd_t, float), np.asarray(t, float), np.asarray(pose, float)
    out = []
    for a, b, m, x, vl, vr in _stretches(cmd_t, left, right, t, pose, speeds, latency_s):
        forward = (vl + vr) / 2
        if forward < MIN_FORWARD_CM_S:
            continue
        place, wall = _place(x, forward, footprint=footprint, arena_cm=arena_cm,
                             other_xy=None if other_xy is None else other_xy[m], obstacles=obstacles)
        tm = t[m]
        if place == "wall":
            tx, ty = (0.0, 1.0) if wall < 2 else (1.0, 0.0)  # along the wall
            along = np.cos(x[:, 2]) * tx + np.sin(x[:, 2]) * ty
            sign = 1.0 if float(np.mean(along)) >= 0 else -1.0
            asked = forward * float(np.mean(np.abs(along)))
            if asked < MIN_SLIDE_CM_S or not np.all(sign * along > 0):
                continue  # head-on, or turning through the wall's normal: no one direction to slide in
            made = sign * float(np.polyfit(tm, x[:, 0] * tx + x[:, 1] * ty, 1)[0])
        elif place == "free":
            yaw = np.unwrap(x[:, 2])  # a heading through +-pi averages to its own side
            mid = 0.5 * (yaw[1:] + yaw[:-1])
            step = np.diff(x[:, 0]) * np.cos(mid) + np.diff(x[:, 1]) * np.sin(mid)
            asked = forward
            made = float(np.polyfit(tm, np.concatenate(([0.0], np.cumsum(step))), 1)[0])
        else:
            asked, made = forward, float("nan")
        out.append(TurnSample(place, float(b - a), float(asked), made))
    return out


def run_turn_samples(run: RobotRun, speeds: dict[str, dict[str, float]], latency_s: float,
                     other: RobotRun | None = None, kind: str = "turn") -> list[TurnSample]:
    """The samples of a tracked robot in a recording (its telemetry's commands on the host clock):
    `kind` "turn" (`turn_samples`) or "slide" (`slide_samples`)."""
    take = SAMPLERS[kind]
    rec = run.rec
    sm = run.tracks.smoothed[run.robot]
    other_xy = None if other is None else other.tracks.at(other.robot, sm.t)[0][:, :2]
    return take(run.sample_t, run.tel.motor_left, run.tel.motor_right, sm.t, sm.x[:, :3],
                        footprint=np.array(rec.robots[run.robot].footprint_cm, float), arena_cm=rec.arena_cm,
                        wheel_base_cm=run.wheel_base, speeds=speeds, latency_s=latency_s, other_xy=other_xy,
                        obstacles=obstacle_discs(rec.obstacles))


SAMPLERS = {"turn": turn_samples, "slide": slide_samples}


def obstacle_discs(obstacles: Any) -> tuple[tuple[float, float, float], ...]:
    """(x, y, radius cm) discs that cover boxes with `center_cm` and `size_cm`."""
    return tuple((o.center_cm[0], o.center_cm[1], 0.5 * math.hypot(*o.size_cm)) for o in obstacles)


def _kept(s: np.ndarray) -> float:
    """The median of made / asked; s (n, 3): seconds, asked, made."""
    return float(np.median(s[:, 2] / s[:, 1]))


def wall_turn(samples: list[TurnSample], seed: int = 0, boot: int = 2000) -> WallTurn:
    """The turn kept at walls and in open space, their ratio and its bootstrap 95 % interval."""
    by = {p: np.array([(s.seconds, s.asked, s.made) for s in samples if s.place == p], float).reshape(-1, 3)
          for p in ("free", "wall")}
    nf, nw = len(by["free"]), len(by["wall"])
    free = _kept(by["free"]) if nf >= MIN_SAMPLES else None
    wall = _kept(by["wall"]) if nw >= MIN_SAMPLES else None
    ratio = ci = None
    if free is not None and wall is not None and free > 0:
        ratio = wall / free
        rng = np.random.default_rng(seed)
        reps = []
        for _ in range(boot):
            f = _kept(by["free"][rng.integers(0, nf, nf)])
            if f > 0:
                reps.append(_kept(by["wall"][rng.integers(0, nw, nw)]) / f)
        ci = (float(np.percentile(reps, 2.5)), float(np.percentile(reps, 97.5)))
    return WallTurn(free, wall, ratio, ci, nf, nw, float(by["wall"][:, 0].sum()) if nw else 0.0)
