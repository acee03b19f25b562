"""Model adequacy: replay each calibration recording in the simulator with the fitted envelope and
see how far the simulated robots drift from the tracked ones.

From start times spread over each recording, every tracked robot is placed at its tracked pose in
the simulator's MuJoCo world (`sim.world.live`, the arena, its obstacles and the robots' bodies),
and driven by the commands its telemetry shows, through the envelope's wheel speeds, actuation
latency and lag. Where calibration measured the speeds drifting with the boards' uptime (a
battery running down), each robot's speeds are those at its charge in that recording, as a
trial is scored (`bench.score.at_charge`). The divergence at each horizon (1, 5 and 10 s by
default) is the distance and heading difference between the simulated and the tracked pose.
An envelope that explains the data keeps the 1 s divergence to a few centimetres; wrong
speeds, a wrong latency or an unmodelled transient show as growth with the horizon.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bench.score import at_charge
from calibration.calibrate import Calibration
from calibration.fit_motion import RobotRun, commanded, speed_table
from sim.envelope import Envelope

HORIZONS_S = (1.0, 5.0, 10.0)
STEP_S = 0.01
# median divergence beyond which the envelope does not explain a robot's motion, per horizon:
# (cm, degrees). Heuristics for LEGO-scale robots at up to ~35 cm/s, set from the independent
# world: in free motion a fitted envelope stayed within 0.3 cm / 2 deg at 1 s, 2.2 cm / 9 deg at
# 5 s and 2.6 cm / 19 deg at 10 s (pushing at walls, where bodies differ, up to 8.7 cm at 5 s);
# every wheel speed 30 % low broke them at 5 s (7-14 cm, 17-30 deg).
LIMITS = {1.0: (3.0, 10.0), 5.0: (10.0, 20.0), 10.0: (15.0, 35.0)}


@dataclass
class Divergence:
    """One robot's divergence at one horizon over the replays that reached it."""

    recording: str
    robot: str
    horizon_s: float
    replays: int
    median_cm: float
    p90_cm: float
    median_deg: float

    def row(self) -> dict[str, float | int | str]:
        return {"recording": self.recording, "robot": self.robot, "horizon_s": self.horizon_s,
                "replays": self.replays, "median_cm": round(self.median_cm, 2), "p90_cm": round(self.p90_cm, 2),
                "median_deg": round(self.median_deg, 2)}


def _wheels(env: Envelope, run: RobotRun, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    speeds = speed_table(env)
    return commanded(run, speeds, t, env.actuation_latency_s.estimate, env.lag_s, env.accel_cm_s2)


def replay(cal: Calibration, horizons: tuple[float, ...] = HORIZONS_S, every_s: float = 3.0,
           max_starts: int = 40) -> list[Divergence]:
    """Divergence of the envelope-driven simulator from the tracks, per recording, robot and horizon."""
    from sim.world.live import TwinPhysics, bare_chassis

    out: list[Divergence] = []
    longest = max(horizons)
    for rec, tracks in zip(cal.recordings, cal.tracks, strict=True):
        runs = {r.robot: r for r in cal.runs if r.rec is rec}
        if not runs:
            continue
        names = list(runs)
        # each robot's speeds at the charge its battery had in this recording, where calibration
        # measured the speeds' drift with uptime (as a trial is scored: bench.score.at_charge)
        charged = {n: at_charge(cal.envelope, rec, n)[0] for n in names}
        physics = TwinPhysics(rec.arena_cm, rec.obstacles,
                              [(n, bare_chassis(), tuple(rec.robots[n].footprint_cm)) for n in names])
        lo = max(float(np.nanmin(tracks.smoothed[n].t)) for n in names) + 0.5
        hi = min(float(np.nanmax(tracks.smoothed[n].t)) for n in names) - min(horizons)
        starts = np.arange(lo, hi, every_s)[:max_starts]
        errs: dict[str, dict[float, list[tuple[float, float]]]] = {n: {h: [] for h in horizons} for n in names}
        for t0 in starts:
            states = {n: tracks.at(n, np.array([t0]))[0][0] for n in names}
            if not all(np.isfinite(x).all() for x in states.values()):
                continue
            grid = np.arange(t0, min(t0 + longest, hi + min(horizons)) + STEP_S / 2, STEP_S)
            drive = {n: _wheels(charged[n], runs[n], grid) for n in names}
            for n in names:
                x = states[n]
                physics.place(n, x[:3], float(x[3]), float(x[4]))
            physics.t = None
            physics.advance(float(t0))
            due = sorted(h for h in horizons if t0 + h <= grid[-1] + 1e-9)
            for k, t in enumerate(grid):
                if due and t >= t0 + due[0] - 1e-9:
                    h = due.pop(0)
                    for n in names:
                        seen = tracks.at(n, np.array([t]))[0][0, :3]
                        if np.isfinite(seen).all():
                            sim = physics.pose(n, float(t))
                            dyaw = (sim[2] - seen[2] + math.pi) % (2 * math.pi) - math.pi
                            errs[n][h].append((float(np.hypot(*(sim[:2] - seen[:2]))), abs(math.degrees(dyaw))))
                    if not due:
                        break
                for n in names:
                    left, right = drive[n][0][k], drive[n][1][k]
                    base = rec.robots[n].wheel_base_cm
                    physics.drive(n, (left + right) / 2, (right - left) / base)
                physics.advance(float(t + STEP_S))
        for n in names:
            for h in horizons:
                e = np.array(errs[n][h])
                if len(e) == 0:
                    continue
                out.append(Divergence(rec.path.name, n, h, len(e), float(np.median(e[:, 0])),
                                      float(np.percentile(e[:, 0], 90)), float(np.median(e[:, 1]))))
    return out


def verdicts(rows: list[Divergence]) -> list[str]:
    """Lines for robots whose divergence at some horizon says the envelope does not explain their
    motion (the first horizon that breaks its limit, per robot)."""
    out = []
    said: set[tuple[str, str]] = set()
    for d in sorted(rows, key=lambda r: r.horizon_s):
        lim = LIMITS.get(d.horizon_s)
        if lim is None or (d.recording, d.robot) in said:
            continue
        if d.median_cm > lim[0] or d.median_deg > lim[1]:
            said.add((d.recording, d.robot))
            out.append(f"{d.recording}:{d.robot}: the envelope does not explain the motion: median divergence "
                       f"{d.median_cm:.1f} cm, {d.median_deg:.0f} deg after {d.horizon_s:g} s "
                       f"(limits {lim[0]:g} cm, {lim[1]:g} deg)")
    return out


def briefly(said: list[str], rows: list[Divergence], cal: Calibration) -> list[str]:
    """The verdict lines for a terminal: each calibration script's robot on a line of its own,
    the contest recordings' in one line (a refinement round replays dozens of contests, whose
    robots push each other where the bodies differ; the report lists every one)."""
    contests = {r.path.name for r in cal.recordings if r.protocol == "contest"}
    mine = [line for line in said if line.split(":", 1)[0] in contests]
    if not mine:
        return said
    runs = {(d.recording, d.robot) for d in rows if d.recording in contests}
    early = sum(" after 1 s " in line for line in mine)
    return [line for line in said if line not in mine] + [
        f"contest recordings: the envelope does not explain the motion of {len(mine)} of their {len(runs)} "
        f"robot runs ({early} of them within 1 s); the report lists each"]
