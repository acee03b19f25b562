"""Fitting the drive: wheel ground speed per command from steady segments, and the actuation latency."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from calibration.clock import BoardClock
from calibration.recording import Recording, Telemetry
from calibration.track import Tracks
from sim.envelope import COMMANDS

LATENCY_GRID_S = np.round(np.arange(0.0, 0.6001, 0.005), 4)
SETTLE_S = 0.25  # after the latency, let the wheels settle before a segment counts as steady
END_GUARD_S = 0.05  # and stop using it this long before the next command
MIN_STEADY_S = 0.3


@dataclass
class RobotRun:
    """One robot in one recording: its telemetry and tracks, with the board clock mapped to the host's."""

    rec: Recording
    robot: str
    tel: Telemetry
    tracks: Tracks
    clock: BoardClock = field(default_factory=lambda: BoardClock(offset_s=0.0))  # board clock -> host clock
    label: str = ""

    @property
    def sample_t(self) -> np.ndarray:
        """Host time at which each telemetry line was sampled on the board."""
        return self.clock.to_host(self.tel.board_ms)

    @property
    def wheel_base(self) -> float:
        return self.rec.robots[self.robot].wheel_base_cm


def make_run(rec: Recording, robot: str, tracks: Tracks) -> RobotRun:
    """Pair a robot's telemetry with its tracks, placed on the host clock by the recording's board
    clock (`Recording.board_clock`: the trial's ping estimate, else the arrivals' lower envelope)."""
    return RobotRun(rec, robot, rec.telemetry[robot], tracks, rec.board_clock(robot), f"{rec.path.name}:{robot}")


@dataclass
class Segment:
    """A run of one command pair: host times of its start and end, command indices, blocked flag."""

    start: float
    end: float
    left: int
    right: int
    rows: slice  # its telemetry lines


def blocked(run: RobotRun, seg: Segment, a: float, b: float) -> bool:
    """Whether the Hall sensor reported the robot stuck between host times a and b of a segment
    that commands motion (pushing against a wall: the speed is not the wheels')."""
    if seg.left == COMMANDS.index("stop") and seg.right == COMMANDS.index("stop"):
        return False
    st = run.sample_t[seg.rows]
    return bool(run.tel.hall[seg.rows][(st >= a) & (st <= b)].any())


def segments(run: RobotRun) -> list[Segment]:
    """Command segments from telemetry; a change is placed midway between the last line with the old
    command and the first with the new one (the lines' board times, so serial jitter does not count)."""
    return command_segments(run.sample_t, run.tel.motor_left, run.tel.motor_right)


def command_segments(st: np.ndarray, left: np.ndarray, right: np.ndarray) -> list[Segment]:
    """`segments` of command lines given as arrays: their times and command indices."""
    if len(st) == 0:
        return []
    pair = np.asarray(left) * len(COMMANDS) + np.asarray(right)
    change = np.flatnonzero(np.diff(pair) != 0) + 1
    bounds = np.concatenate([[st[0]], (st[change - 1] + st[change]) / 2, [st[-1]]])
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [len(st)]])
    out = []
    for i, (a, b) in enumerate(zip(starts, ends, strict=True)):
        out.append(
            Segment(
                float(bounds[i]),
                float(bounds[i + 1]),
                int(left[a]),
                int(right[a]),
                slice(int(a), int(b)),
            )
        )
    return out


def speed_table(env: Any) -> dict[str, dict[str, float]]:
    """An envelope's wheel speed estimates per wheel and command word (cm/s)."""
    return {w: {c: env.speed(w, c) for c in COMMANDS} for w in ("left", "right")}


def wheel_speeds(v: np.ndarray, w: np.ndarray, base: float) -> tuple[np.ndarray, np.ndarray]:
    """Left and right wheel ground speeds from speed (cm/s) and turn rate (rad/s)."""
    return v - w * base / 2, v + w * base / 2


@dataclass
class MotorSample:
    """One steady segment's measured wheel speeds."""

    run: str
    start: float
    left_cmd: int
    right_cmd: int
    left: float
    right: float
    n: int
    uptime_s: float = math.nan  # the board's clock at the segment's start: how long it has been running
    protocol: str = ""  # its recording's protocol (a script, or "contest")


@dataclass
class MotorFit:
    samples: list[MotorSample] = field(default_factory=list)
    skipped_blocked: int = 0
    skipped_short: int = 0

    def per_command(self) -> dict[str, dict[str, list[float]]]:
        out: dict[str, dict[str, list[float]]] = {"left": {c: [] for c in COMMANDS}, "right": {c: [] for c in COMMANDS}}
        for s in self.samples:
            out["left"][COMMANDS[s.left_cmd]].append(s.left)
            out["right"][COMMANDS[s.right_cmd]].append(s.right)
        return out


def steady_motion(t: np.ndarray, x: np.ndarray) -> tuple[float, float]:
    """Speed (cm/s, signed) and turn rate (rad/s) over a steady stretch of smoothed states (n, 5),
    from where the robot went rather than from the per-frame velocities: the turn rate is the
    slope of the heading, the speed the arc through the end positions with that turn. Averaging
    per-frame velocities is biased when frame times jitter against what the frames show.

    A stretch that turns more than half a revolution has end points too close on its circle
    for the chord to say the arc (a whole turn ends where it began): its speed is the fitted
    circle's radius times the turn rate instead."""
    th = np.unwrap(x[:, 2])
    w = float(np.polyfit(t, th, 1)[0])
    span = float(t[-1] - t[0])
    d = x[-1, :2] - x[0, :2]
    chord = float(np.hypot(d[0], d[1]))
    mid = (th[0] + th[-1]) / 2
    half = abs(w) * span / 2
    if half <= math.pi / 2:
        sign = 1.0 if d[0] * math.cos(mid) + d[1] * math.sin(mid) >= 0 else -1.0
        arc = chord if half < 1e-6 else chord * half / math.sin(half)
        return sign * arc / span, w
    # more than half a turn: the circle through the positions (algebraic least squares)
    px, py = x[:, 0] - x[:, 0].mean(), x[:, 1] - x[:, 1].mean()
    a = np.stack([px, py, np.ones(len(px))], 1)
    (cx, cy, c0), *_ = np.linalg.lstsq(a, (px**2 + py**2) / 2, rcond=None)
    radius = math.sqrt(max(2 * c0 + cx * cx + cy * cy, 0.0))
    # forward or backward: the motion along the heading, frame to frame
    step = np.diff(x[:, :2], axis=0)
    ahead = step[:, 0] * np.cos(th[:-1]) + step[:, 1] * np.sin(th[:-1])
    sign = 1.0 if float(ahead.sum()) >= 0 else -1.0
    return sign * radius * abs(w), w


def fit_motor_speeds(runs: list[RobotRun], latency_s: float) -> MotorFit:
    """Mean smoothed wheel speeds over the steady part of every segment."""
    fit = MotorFit()
    for run in runs:
        sm = run.tracks.smoothed[run.robot]
        for seg in segments(run)[1:]:  # the first segment has no known start
            a, b = seg.start + latency_s + SETTLE_S, seg.end - END_GUARD_S
            if b - a < MIN_STEADY_S:
                fit.skipped_short += 1
                continue
            if blocked(run, seg, a, b):
                fit.skipped_blocked += 1
                continue
            m = (sm.t >= a) & (sm.t <= b) & np.isfinite(sm.x[:, 3])
            if m.sum() < 5:
                fit.skipped_short += 1
                continue
            v, w = steady_motion(sm.t[m], sm.x[m])
            left, right = wheel_speeds(np.array(v), np.array(w), run.wheel_base)
            fit.samples.append(
                MotorSample(run.label, seg.start, seg.left, seg.right, float(left), float(right), int(m.sum()),
                            uptime_s=float(seg.start - run.clock.offset_s), protocol=run.rec.protocol)
            )
    return fit


DRIFT_MIN_SPEED_CM_S = 5.0  # wheels slower than this (stop) say nothing about a fall in speed
DRIFT_MIN_SPAN_S = 60.0  # uptimes spread at least this far before a drift is judged
DRIFT_T = 4.0  # the slope this many standard errors from zero
DRIFT_MIN_CHANGE = 0.03  # and a change of at least 3 % over the span


@dataclass(frozen=True)
class SpeedDrift:
    """How the wheels' speeds change with the board's uptime: every moving wheel's speed over its
    command's median, against uptime in minutes (a battery running down shows as a fall)."""

    per_min: float  # fractional change per minute (-0.02: 2 % slower each minute)
    se_per_min: float
    uptime_min: tuple[float, float]  # the span of segment starts, board clock (min)
    samples: int
    ref_min: float = math.nan  # the mean uptime of the segments: where the fitted (median) speeds hold

    @property
    def significant(self) -> bool:
        span = self.uptime_min[1] - self.uptime_min[0]
        return (span * 60 >= DRIFT_MIN_SPAN_S and abs(self.per_min) >= DRIFT_T * self.se_per_min
                and abs(self.per_min) * span >= DRIFT_MIN_CHANGE)

    def factor(self, uptime_min: Any) -> Any:
        """The speeds at `uptime_min` over those at the segments' mean uptime (arrays broadcast)."""
        return 1.0 + self.per_min * (np.asarray(uptime_min, dtype=float) - self.ref_min)

    @property
    def factor_span(self) -> tuple[float, float]:
        """(lowest, highest) factor over the segments' uptimes."""
        ends = [float(self.factor(u)) for u in self.uptime_min]
        return min(ends), max(ends)

    def verdict(self) -> str | None:
        if not self.significant:
            return None
        lo, hi = self.uptime_min
        f_lo, f_hi = self.factor_span
        word = "fall" if self.per_min < 0 else "rise"
        return (f"motor_speed_cm_s: the wheels' speeds {word} {abs(self.per_min) * 100:.1f} % of their median per "
                f"minute of the boards' uptime (+-{self.se_per_min * 100:.2f}; {self.samples} segments, uptime "
                f"{lo:.1f}-{hi:.1f} min: {abs(self.per_min) * (hi - lo) * 100:.0f} % over the span), as a battery "
                f"running down does; the envelope holds the speeds at {self.ref_min:.1f} min and the change as one "
                f"factor on all of a robot's speeds, {f_lo:.3f}-{f_hi:.3f} over the span (motor_speed_scale), so "
                "both wheels slow together; trials at a charge outside the span move outside it (charge or swap "
                "batteries before trials, or calibrate at the charge they run at)")


def at_reference_charge(fit: MotorFit, drift: SpeedDrift) -> MotorFit:
    """The segments' speeds as they would be at the drift's reference uptime: each divided by the
    drift's factor at its own uptime (a segment without a known uptime is kept as measured)."""
    out = MotorFit(skipped_blocked=fit.skipped_blocked, skipped_short=fit.skipped_short)
    for s in fit.samples:
        f = float(drift.factor(s.uptime_s / 60.0)) if math.isfinite(s.uptime_s) else 1.0
        f = f if f > 0.05 else 0.05  # a line extrapolated past a flat battery
        out.samples.append(replace(s, left=s.left / f, right=s.right / f))
    return out


def speed_drift(fit: MotorFit) -> SpeedDrift | None:
    """The least-squares slope of moving wheels' speeds against the board's uptime, within groups
    of one protocol, wheel and command (each speed over its group's median, uptime about the
    group's mean). Each calibration script moves differently (its own transients, walls,
    approaches), so its segments are compared only with each other, while contests compare with
    contests across recordings. None without enough moving segments with a known uptime."""
    groups: dict[tuple[str, str, int], list[tuple[float, float]]] = {}
    for s in fit.samples:
        if not math.isfinite(s.uptime_s):
            continue
        for wheel, cmd, speed in (("left", s.left_cmd, s.left), ("right", s.right_cmd, s.right)):
            if abs(speed) >= DRIFT_MIN_SPEED_CM_S:
                groups.setdefault((s.protocol, wheel, cmd), []).append((s.uptime_s / 60.0, speed))
    xs: list[np.ndarray] = []
    ys: list[np.ndarray] = []
    span: list[np.ndarray] = []
    n_groups = 0
    for vals in groups.values():
        if len(vals) < 3:
            continue
        t = np.array([u for u, _ in vals])
        v = np.array([w for _, w in vals])
        med = float(np.median(v))
        if abs(med) < DRIFT_MIN_SPEED_CM_S:
            continue
        keep = (v / med > 0.5) & (v / med < 1.5)  # a wheel pushing a wall or a tracking slip is not a battery
        if keep.sum() < 3:
            continue
        r = v[keep] / med
        xs.append(t[keep] - t[keep].mean())
        ys.append(r - r.mean())
        span.append(t[keep])
        n_groups += 1
    if not xs or sum(len(x) for x in xs) < 10:
        return None
    xc, yc = np.concatenate(xs), np.concatenate(ys)
    sxx = float((xc**2).sum())
    if sxx <= 0:
        return None
    slope = float((xc * yc).sum() / sxx)
    resid = yc - slope * xc
    dof = max(len(xc) - 1 - n_groups, 1)
    se = float(math.sqrt((resid**2).sum() / dof / sxx))
    t_all = np.concatenate(span)
    return SpeedDrift(slope, se, (float(t_all.min()), float(t_all.max())), len(xc), float(t_all.mean()))


TIME_CONSTANT_GRID_S = np.round(np.arange(0.0, 0.2001, 0.01), 4)


def commanded(
    run: RobotRun, speeds: dict[str, dict[str, float]], t: np.ndarray, latency_s: float, tau_s: float = 0.0,
    accel_cm_s2: float = math.inf,
) -> tuple[np.ndarray, np.ndarray]:
    """Left and right wheel speeds the commands ask for at host times t: each command takes effect
    `latency_s` after it was issued and is approached with time constant `tau_s` (first order) and,
    when `accel_cm_s2` is finite, no faster than that acceleration."""
    segs = segments(run)
    starts = np.array([s.start for s in segs])
    lut_l = np.array([speeds["left"][COMMANDS[s.left]] for s in segs])
    lut_r = np.array([speeds["right"][COMMANDS[s.right]] for s in segs])
    if math.isfinite(accel_cm_s2) and len(t):
        return _limited(starts, lut_l, lut_r, np.asarray(t, float), latency_s, tau_s, accel_cm_s2)
    idx = np.clip(np.searchsorted(starts, t - latency_s, side="right") - 1, 0, len(segs) - 1)
    left, right = lut_l[idx], lut_r[idx]
    if tau_s > 0:
        prev = np.clip(idx - 1, 0, None)
        since = np.clip(t - latency_s - starts[idx], 0, None)
        decay = np.exp(-since / tau_s)
        left = left + (lut_l[prev] - left) * decay
        right = right + (lut_r[prev] - right) * decay
    return left, right


def _gap_left(gap: np.ndarray, s: np.ndarray, tau_s: float, accel: float) -> np.ndarray:
    """How much of a speed gap `gap` (>= 0, cm/s) is left `s` seconds later for wheels with
    dv/dt = clip(gap / tau, -accel, accel): a ramp at `accel` while the gap is above accel * tau,
    then a first-order decay with tau (tau 0: a ramp to the end)."""
    if tau_s <= 0:
        return np.maximum(gap - accel * s, 0.0)
    knee = accel * tau_s
    s1 = np.maximum(gap - knee, 0.0) / accel  # the ramp's length (0 when the gap starts below the knee)
    with np.errstate(over="ignore"):
        return np.where(s < s1, gap - accel * s, np.minimum(gap, knee) * np.exp(-(s - s1) / tau_s))


def _limited(starts: np.ndarray, lut_l: np.ndarray, lut_r: np.ndarray, t: np.ndarray, latency_s: float,
             tau_s: float, accel_cm_s2: float) -> tuple[np.ndarray, np.ndarray]:
    """`commanded` for acceleration-limited wheels, in closed form segment by segment: the wheels
    start at the first command's speed; each command, from its effect on, moves them from where
    the one before left them (`_gap_left`)."""
    eff = starts + latency_s
    idx = np.clip(np.searchsorted(eff, t, side="right") - 1, 0, len(eff) - 1)
    since = np.clip(t - eff[idx], 0.0, None)
    lengths = np.diff(eff)
    out = []
    for lut in (lut_l, lut_r):
        v0 = np.empty(len(lut))  # each segment's wheel speed when it takes effect
        v0[0] = lut[0]
        for k in range(1, len(lut)):
            g = lut[k - 1] - v0[k - 1]
            left = _gap_left(np.array([abs(g)]), np.array([lengths[k - 1]]), tau_s, accel_cm_s2)[0]
            v0[k] = lut[k - 1] - math.copysign(left, g)
        g = lut[idx] - v0[idx]
        out.append(lut[idx] - np.sign(g) * _gap_left(np.abs(g), since, tau_s, accel_cm_s2))
    return out[0], out[1]


# wheel accelerations a ramp is fitted with: 5 % apart from 20 to about 3,000 cm/s^2 (a wheel at
# 30 cm/s reaches its speed within 1.5 s at the low end and 10 ms, half a tick, at the high end)
ACCEL_GRID_CM_S2 = np.round(20.0 * 1.05 ** np.arange(0, 104), 3)


@dataclass
class TransientShape:
    """One model of the wheels' response after the dead time, at its best parameters: `rms` is
    the wheel-speed residual (cm/s) over the windows after command changes."""

    model: str  # "step" (no transient), "lag" (first order) or "ramp" (acceleration limit)
    latency_s: float
    parameter: float  # lag: time constant (s); ramp: acceleration (cm/s^2); step: 0
    rms: float


@dataclass
class LatencyFit:
    """The dead time (latency) and first-order time constant that best explain the tracked wheel
    speeds after command changes; `objective` is the curve over `grid` at the best time constant.
    `shapes` compares the transient models the data were fitted with (the envelope holds the lag)."""

    grid: np.ndarray
    objective: np.ndarray  # mean squared wheel-speed error over the windows after changes
    estimate: float
    per_change: list[float]
    time_constant_s: float = 0.0
    shapes: dict[str, TransientShape] = field(default_factory=dict)
    # the ramp's dead time refined on its curve, and each change's own (as `estimate`, `per_change`)
    ramp_estimate: float = 0.0
    ramp_per_change: list[float] = field(default_factory=list)
    # how clearly the ramp beats the lag change by change: the paired t statistic of each change's
    # lag error minus its ramp error (both at their pooled best parameters; positive: the ramp better)
    ramp_t: float = 0.0
    # each robot run's own dead time (lag, ramp), at the pooled time constant or acceleration, for
    # runs with at least PER_RUN_MIN_CHANGES changes: a trial's dead time, not one change's
    per_run: list[float] = field(default_factory=list)
    ramp_per_run: list[float] = field(default_factory=list)

    def best_shape(self) -> TransientShape | None:
        return min(self.shapes.values(), key=lambda sh: sh.rms) if self.shapes else None

    @property
    def ramp(self) -> bool:
        """True when a ramp (acceleration limit) explains the transients better than the first-order
        lag: the lag's residual at least 10 % above the ramp's, or above it and the ramp better
        change by change beyond chance (paired t at least RAMP_T over at least RAMP_MIN_CHANGES
        changes). Contest recordings need the second: their pushes, slips and the castor's drag
        are in both residuals and bring their ratio near 1 although the ramp wins clearly over
        hundreds of changes. The envelope then holds the ramp (`actuation_accel_cm_s2`)."""
        lag, ramp = self.shapes.get("lag"), self.shapes.get("ramp")
        if lag is None or ramp is None or ramp.rms <= 0:
            return False
        paired = len(self.per_change) >= RAMP_MIN_CHANGES and self.ramp_t >= RAMP_T
        return lag.rms >= RAMP_PREFERRED * ramp.rms or (lag.rms > ramp.rms and paired)

    @property
    def held_dead_time(self) -> tuple[float, list[float], str]:
        """The dead time of the model the envelope holds (the ramp's or the lag's), the estimates
        its interval spans, and which they are: the robot runs' own when at least PER_RUN_MIN_RUNS
        runs have them (a trial draws one dead time for all its changes, and on contest
        recordings one change's estimate is mostly its noise), else single changes'."""
        dead, changes, runs = ((self.ramp_estimate, self.ramp_per_change, self.ramp_per_run) if self.ramp
                               else (self.estimate, self.per_change, self.per_run))
        return (dead, runs, "runs") if len(runs) >= PER_RUN_MIN_RUNS else (dead, changes, "changes")

    @property
    def accel_cm_s2(self) -> float:
        """The ramp's acceleration (cm/s^2), when the ramp is preferred; inf otherwise."""
        return self.shapes["ramp"].parameter if self.ramp else math.inf

    def verdict(self) -> str | None:
        """A line when the ramp is preferred to the lag (`ramp`)."""
        if not self.ramp:
            return None
        lag, ramp = self.shapes["lag"], self.shapes["ramp"]
        return (f"acceleration-limited motors: first-order-lag residual {lag.rms / ramp.rms:.2f}x the ramp's "
                f"({lag.rms:.2f} vs {ramp.rms:.2f} cm/s, the ramp better by paired t {self.ramp_t:.1f} over "
                f"{len(self.per_change)} changes; the closest lag: {lag.latency_s:.3f} s, tau "
                f"{lag.parameter:g} s); the envelope holds the ramp, {ramp.parameter:g} cm/s^2 after a "
                f"{ramp.latency_s:.3f} s dead time (actuation_accel_cm_s2)")


# the lag's residual must be this many times the ramp's for the envelope to hold the ramp, or
# above it with the ramp better change by change by a paired t of RAMP_T over RAMP_MIN_CHANGES
RAMP_PREFERRED = 1.1
RAMP_T = 4.0
RAMP_MIN_CHANGES = 30
PER_RUN_MIN_CHANGES = 10  # a run's own dead time needs this many changes
PER_RUN_MIN_RUNS = 6  # the dead time's interval spans the runs' own dead times when this many have them


def _refine(grid: np.ndarray, obj: np.ndarray) -> float:
    """The minimum of a sampled curve, refined by a parabola through its neighbours."""
    i = int(np.argmin(obj))
    if 0 < i < len(grid) - 1:
        y0, y1, y2 = obj[i - 1], obj[i], obj[i + 1]
        den = y0 - 2 * y1 + y2
        if den > 0:
            step = grid[1] - grid[0]
            return float(grid[i] + 0.5 * step * (y0 - y2) / den)
    return float(grid[i])


def _change_errors(
    t: np.ndarray, tl: np.ndarray, tr: np.ndarray, start: float, before: tuple[float, float], after: tuple[float, float]
) -> np.ndarray:
    """Mean squared wheel-speed error (latency grid x time-constant grid) around one change."""
    L = LATENCY_GRID_S[:, None, None]
    tau = TIME_CONSTANT_GRID_S[None, :, None]
    since = t[None, None, :] - start - L
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        frac = np.where(
            since <= 0, 0.0, np.where(tau > 0, 1 - np.exp(-np.clip(since, 0, None) / np.maximum(tau, 1e-9)), 1.0)
        )
    pl = before[0] + (after[0] - before[0]) * frac
    pr = before[1] + (after[1] - before[1]) * frac
    return np.mean((tl[None, None, :] - pl) ** 2 + (tr[None, None, :] - pr) ** 2, axis=2)


def _ramp_errors(
    t: np.ndarray, tl: np.ndarray, tr: np.ndarray, start: float, before: tuple[float, float], after: tuple[float, float]
) -> np.ndarray:
    """Mean squared wheel-speed error (latency grid x acceleration grid) around one change, for
    wheels that move toward the new speed at a constant acceleration after the dead time."""
    L = LATENCY_GRID_S[:, None, None]
    acc = ACCEL_GRID_CM_S2[None, :, None]
    since = np.clip(t[None, None, :] - start - L, 0, None)
    out = 0.0
    for seen, a, b in ((tl, before[0], after[0]), (tr, before[1], after[1])):
        step = np.sign(b - a) * np.minimum(abs(b - a), acc * since)
        out = out + (seen[None, None, :] - (a + step)) ** 2
    return np.mean(out, axis=2)


# a change counts only between two commands held at least this long: before it the wheels are
# at the old command's speed, and the new one lasts past any dead time and transient the grids
# allow. A contest controller switches every few ticks; judged as steps from steady speeds, its
# changes pulled the dead time to 0 (the wheels were still answering the change before)
MIN_STEP_S = 0.4


def fit_actuation_latency(
    runs: list[RobotRun], speeds: dict[str, dict[str, float]], window_s: float = 0.8
) -> LatencyFit | None:
    """Dead time and time constant that best explain the tracked wheel speeds after each command
    change (each change judged on the frames from just before it until the next one or window_s)."""
    total = np.zeros((len(LATENCY_GRID_S), len(TIME_CONSTANT_GRID_S)))
    ramp_total = np.zeros((len(LATENCY_GRID_S), len(ACCEL_GRID_CM_S2)))
    count = 0
    per_change: list[float] = []
    per_ramp: list[np.ndarray] = []  # each change's ramp errors (latency x acceleration)
    per_lag: list[np.ndarray] = []  # and its lag errors (latency x time constant)
    run_sums: list[tuple[np.ndarray, np.ndarray]] = []  # per run with enough changes: (lag, ramp) sums
    for run in runs:
        sm = run.tracks.smoothed[run.robot]
        tl, tr = wheel_speeds(sm.x[:, 3], sm.x[:, 4], run.wheel_base)
        segs = segments(run)
        run_lag, run_ramp, run_n = np.zeros_like(total), np.zeros_like(ramp_total), 0
        for prev, seg in zip(segs[:-1], segs[1:], strict=True):
            if min(prev.end - prev.start, seg.end - seg.start) < MIN_STEP_S:
                continue  # a controller's quick switching: the wheels are still on their way, not steady
            m = (sm.t >= seg.start - 0.1) & (sm.t <= min(seg.start + window_s, seg.end))
            m &= np.isfinite(tl) & np.isfinite(tr)
            if m.sum() < 5:
                continue
            before = (speeds["left"][COMMANDS[prev.left]], speeds["right"][COMMANDS[prev.right]])
            after = (speeds["left"][COMMANDS[seg.left]], speeds["right"][COMMANDS[seg.right]])
            if abs(before[0] - after[0]) + abs(before[1] - after[1]) < 5.0:
                continue  # a change the wheels barely show: no information on timing
            errs = _change_errors(sm.t[m], tl[m], tr[m], seg.start, before, after)
            total += errs
            per_lag.append(errs)
            r_errs = _ramp_errors(sm.t[m], tl[m], tr[m], seg.start, before, after)
            ramp_total += r_errs
            per_ramp.append(r_errs)
            run_lag += errs
            run_ramp += r_errs
            run_n += 1
            count += 1
            j = int(np.unravel_index(np.argmin(errs), errs.shape)[1])
            per_change.append(_refine(LATENCY_GRID_S, errs[:, j]))
        if run_n >= PER_RUN_MIN_CHANGES:
            run_sums.append((run_lag, run_ramp))
    if count == 0:
        return None
    obj = total / count
    j = int(np.unravel_index(np.argmin(obj), obj.shape)[1])
    ramp = ramp_total / count
    i_s = int(np.argmin(obj[:, 0]))
    i_l, j_l = np.unravel_index(np.argmin(obj), obj.shape)
    i_r, j_r = np.unravel_index(np.argmin(ramp), ramp.shape)
    shapes = {
        "step": TransientShape("step", float(LATENCY_GRID_S[i_s]), 0.0, float(np.sqrt(obj[i_s, 0]))),
        "lag": TransientShape("lag", float(LATENCY_GRID_S[i_l]), float(TIME_CONSTANT_GRID_S[j_l]),
                              float(np.sqrt(obj[i_l, j_l]))),
        "ramp": TransientShape("ramp", _refine(LATENCY_GRID_S, ramp[:, j_r]), float(ACCEL_GRID_CM_S2[j_r]),
                               float(np.sqrt(ramp[i_r, j_r]))),
    }
    ramp_per_change = [_refine(LATENCY_GRID_S, e[:, int(np.argmin(e.min(axis=0)))]) for e in per_ramp]
    d = np.array([lg[i_l, j_l] - rp[i_r, j_r] for lg, rp in zip(per_lag, per_ramp, strict=True)])
    sd = float(d.std(ddof=1)) if len(d) > 1 else 0.0
    ramp_t = float(d.mean() / (sd / math.sqrt(len(d)))) if sd > 0 else 0.0
    per_run = [_refine(LATENCY_GRID_S, lg[:, j]) for lg, _ in run_sums]
    ramp_per_run = [_refine(LATENCY_GRID_S, rp[:, j_r]) for _, rp in run_sums]
    return LatencyFit(
        LATENCY_GRID_S, obj[:, j], _refine(LATENCY_GRID_S, obj[:, j]), per_change, float(TIME_CONSTANT_GRID_S[j]),
        shapes, shapes["ramp"].latency_s, ramp_per_change, round(ramp_t, 3), per_run, ramp_per_run,
    )
