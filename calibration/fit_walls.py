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
"""

from __future__ import annotations

import math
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


def turn_samples(cmd_t: np.ndarray, left: np.ndarray, right: np.ndarray, t: np.ndarray, pose: np.ndarray, *,
                 footprint: np.ndarray, arena_cm: tuple[float, float], wheel_base_cm: float,
                 speeds: dict[str, dict[str, float]], latency_s: float, other_xy: np.ndarray | None = None,
                 obstacles: tuple[tuple[float, float, float], ...] = ()) -> list[TurnSample]:
    """The samples of one robot. `cmd_t`, `left`, `right`: the times of its command lines and the
    commands (indices into `sim.envelope.COMMANDS`); `t`, `pose`: its poses (x, y cm, yaw rad);
    `footprint`: its outline in its own frame (cm); `other_xy`: the other robot's centre at `t`;
    `obstacles`: (x, y, radius cm) discs that cover the arena's obstacles."""
    cmd_t, t, pose = np.asarray(cmd_t, float), np.asarray(t, float), np.asarray(pose, float)
    w, h = arena_cm
    out = []
    for seg in command_segments(cmd_t, np.asarray(left, int), np.asarray(right, int))[1:]:  # first: start unknown
        a, b = seg.start + latency_s + SETTLE_S, seg.end - END_GUARD_S
        if b - a < MIN_STEADY_S:
            continue
        m = (t >= a) & (t <= b) & np.isfinite(pose).all(axis=1)
        if m.sum() < MIN_POSES:
            continue
        x = pose[m]
        vl = speeds["left"][COMMANDS[seg.left]]
        vr = speeds["right"][COMMANDS[seg.right]]
        asked = (vr - vl) / wheel_base_cm
        if abs(asked) < MIN_TURN_RAD_S:
            continue
        made = float(np.polyfit(t[m], np.unwrap(x[:, 2]), 1)[0])
        px, py = _corners(x, footprint)
        gaps = np.stack([px.min(1), w - px.max(1), py.min(1), h - py.max(1)])  # (4 walls, n)
        near_obstacle = any(float(np.min(np.hypot(px - ox, py - oy))) < r + FREE_GAP_CM for ox, oy, r in obstacles)
        place = ""
        if not near_obstacle:
            wall = int(np.argmin(gaps.min(axis=1)))
            # the wall's outward normal: -x, +x, -y, +y
            nx, ny = ((-1.0, 0.0), (1.0, 0.0), (0.0, -1.0), (0.0, 1.0))[wall]
            into = math.cos(float(x[0, 2])) * nx + math.sin(float(x[0, 2])) * ny
            far = other_xy is None or bool(np.all(np.hypot(*(x[:, :2] - other_xy[m]).T) >= FREE_OTHER_CM))
            if gaps[wall].max() <= WALL_GAP_CM and (vl + vr) / 2 >= MIN_FORWARD_CM_S and into > 0 and far:
                place = "wall"
            elif gaps.min() >= FREE_GAP_CM and far:
                place = "free"
        out.append(TurnSample(place, float(b - a), float(asked), made))
    return out


def run_turn_samples(run: RobotRun, speeds: dict[str, dict[str, float]], latency_s: float,
                     other: RobotRun | None = None) -> list[TurnSample]:
    """The samples of a tracked robot in a recording (its telemetry's commands on the host clock)."""
    rec = run.rec
    sm = run.tracks.smoothed[run.robot]
    other_xy = None if other is None else other.tracks.at(other.robot, sm.t)[0][:, :2]
    return turn_samples(run.sample_t, run.tel.motor_left, run.tel.motor_right, sm.t, sm.x[:, :3],
                        footprint=np.array(rec.robots[run.robot].footprint_cm, float), arena_cm=rec.arena_cm,
                        wheel_base_cm=run.wheel_base, speeds=speeds, latency_s=latency_s, other_xy=other_xy,
                        obstacles=obstacle_discs(rec.obstacles))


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
