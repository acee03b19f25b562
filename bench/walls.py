"""The simulator's yaw-servo gain at walls, from contest recordings.

How much of its wheels' turn a robot keeps while it presses against a wall is measured on the
recordings (`calibration.fit_walls`). The same measure is taken on simulated contests of the
recorded pairs, from their tracked start poses, with the envelope, at each of several values of
`ContestConfig.drive_kv_turn`: the gain whose contests keep what the bench kept is the fit. The
simulated contests are the controllers' own, so they meet the walls as the recorded robots did
(at the angles, speeds and commands their programs choose), and both sides go through one
measure, so whatever it gets wrong it gets wrong alike.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from bench.errors import CliError
from calibration.fit_motion import make_run, speed_table
from calibration.fit_walls import SAMPLERS, TurnSample, WallTurn, obstacle_discs, run_turn_samples
from calibration.recording import Recording
from calibration.track import Tracks
from sim.envelope import COMMANDS, Envelope

GAINS = (2.0, 4.0, 8.0, 16.0, 40.0, 100.0)
ROBOTS = ("pred", "prey")


@dataclass(frozen=True)
class GainFit:
    """The bench's measure, the simulator's at each gain, and the gains it matches."""

    bench: WallTurn
    sim: dict[float, WallTurn]
    estimate: float | None  # the gain at which the simulator keeps the bench's ratio (log-interpolated)
    bound: str  # "" or "above" / "below": the bench's ratio is beyond every gain tried
    consistent: tuple[float, ...]  # gains tried whose ratio lies inside the bench's 95 % interval

    def to_dict(self) -> dict[str, Any]:
        return {"bench": self.bench.to_dict(), "sim": {f"{g:g}": w.to_dict() for g, w in self.sim.items()},
                "estimate": None if self.estimate is None else round(self.estimate, 2), "bound": self.bound,
                "consistent": list(self.consistent)}


def bench_samples(rec: Recording, tracks: Tracks, env: Envelope, kind: str = "turn") -> list[TurnSample]:
    """Both robots' samples (`kind` "turn" or "slide", calibration.fit_walls) in a tracked contest recording."""
    runs = {n: make_run(rec, n, tracks) for n in ROBOTS}
    out: list[TurnSample] = []
    for j, n in enumerate(ROBOTS):
        out += run_turn_samples(runs[n], speed_table(env), env.actuation_latency_s.estimate, other=runs[ROBOTS[1 - j]],
                                kind=kind)
    return out


def _start(rec: Recording, tracks: Tracks) -> tuple[Any, Any]:
    from sim.contest import Pose

    t0 = rec.meta.get("trial", {}).get("run_t")
    t0 = float(t0) if isinstance(t0, (int, float)) else float(rec.frame_t[0])
    poses = []
    for n in ROBOTS:
        x = tracks.at(n, np.array([t0]))[0][0]
        if not np.isfinite(x[:3]).all():
            raise CliError(f"{rec.path}: robot {n} is not tracked at the start of the run ({t0:.2f} s)")
        poses.append(Pose(x_cm=float(x[0]), y_cm=float(x[1]), yaw_deg=math.degrees(float(x[2]))))
    return poses[0], poses[1]


def simulated_samples(recs: list[Recording], tracks: list[Tracks], env: Envelope, config: Any, gain: float,
                      sim_trials: int = 3, seed: int = 0,
                      kinds: tuple[str, ...] = ("turn",)) -> dict[str, list[TurnSample]]:
    """The samples of each of `kinds` ("turn", "slide") in `sim_trials` simulated contests per
    recording, at yaw-servo gain `gain`."""
    from sim.config import Obstacle
    from sim.controller import COMMAND_WORDS
    from sim.genome.xmlio import read_genome
    from sim.world.engine import run_contests

    code = {k: COMMANDS.index(v) for k, v in COMMAND_WORDS.items()}
    speeds = speed_table(env)
    out: dict[str, list[TurnSample]] = {k: [] for k in kinds}
    for i, (rec, tr) in enumerate(zip(recs, tracks, strict=True)):
        w, h = rec.arena_cm
        obstacles = tuple(Obstacle(center_cm=o.center_cm, size_cm=o.size_cm, yaw_deg=o.yaw_deg) for o in rec.obstacles)
        duration = float(rec.meta.get("trial", {}).get("duration_s", 60.0))
        cfg = dataclasses.replace(config, drive_kv_turn=gain, arena_width_cm=(w, w), arena_height_cm=(h, h),
                                  obstacles=obstacles, steps=max(1, int(round(duration / config.step_s))))
        discs = obstacle_discs(obstacles)
        genomes = {n: read_genome(rec.path / str(rec.robots[n].genotype)) for n in ROBOTS}
        start = _start(rec, tr)
        seeds = [seed + 1000 * i + k for k in range(sim_trials)]
        for c in run_contests([(genomes["pred"], genomes["prey"])] * sim_trials, cfg, (env, env), seeds,
                              starts=[start] * sim_trials):
            pose = c.poses.astype(float).copy()
            pose[:, :, 2] = np.radians(pose[:, :, 2])
            for j, n in enumerate(ROBOTS):
                log = c.robots[j]
                left = np.array([code[int(v)] for v in log.commands[:, 0]], int)
                right = np.array([code[int(v)] for v in log.commands[:, 1]], int)
                for k in kinds:
                    out[k] += SAMPLERS[k](log.update_t_s, left, right, c.t_s, pose[:, j],
                                          footprint=np.array(rec.robots[n].footprint_cm, float), arena_cm=(w, h),
                                          wheel_base_cm=rec.robots[n].wheel_base_cm, speeds=speeds,
                                          latency_s=env.actuation_latency_s.estimate, other_xy=pose[:, 1 - j, :2],
                                          obstacles=discs)
    return out


def fit_gain(bench: WallTurn, sim: dict[float, WallTurn]) -> GainFit:
    """The gain whose simulated ratio equals the bench's: linear in log gain between the two
    gains tried that bracket it (the ratio grows with the gain); `bound` says when none does."""
    gains = sorted(g for g, s in sim.items() if s.ratio is not None)
    est, bound = None, ""
    consistent: tuple[float, ...] = ()
    if bench.ratio is not None and gains:
        r = [sim[g].ratio for g in gains]
        target = bench.ratio
        if bench.ci95 is not None:
            lo, hi = bench.ci95
            consistent = tuple(g for g, v in zip(gains, r, strict=True) if lo <= v <= hi)  # type: ignore[operator]
        for k in range(len(gains) - 1):
            a, b = r[k], r[k + 1]
            if a is not None and b is not None and min(a, b) <= target <= max(a, b) and a != b:
                f = (target - a) / (b - a)
                est = math.exp(math.log(gains[k]) + f * (math.log(gains[k + 1]) - math.log(gains[k])))
                break
        if est is None and len(gains) == 1 and r[0] == target:
            est = gains[0]
        if est is None:
            bound = "above" if all(v is not None and target > v for v in r) else (
                "below" if all(v is not None and target < v for v in r) else "")
    return GainFit(bench, dict(sorted(sim.items())), est, bound, consistent)


def verdict(fit: GainFit, configured: float | tuple[float, float]) -> str:
    """One line: does the configured gain keep the bench's turn at walls, and which gain would."""
    b = fit.bench
    if b.ratio is None:
        return (f"walls: not measured (the recordings have {b.n_wall} turning stretches at walls and "
                f"{b.n_free} in open space; at least 8 of each are needed)")
    lo, hi = b.ci95 or (b.ratio, b.ratio)
    cfg_txt = f"{configured[0]:g}-{configured[1]:g}" if isinstance(configured, tuple) else f"{configured:g}"
    if fit.estimate is not None:
        best = f"drive_kv_turn {fit.estimate:.3g} matches it"
    elif fit.bound == "above":
        best = f"more than every gain tried ({max(fit.sim):g}) would be needed"
    elif fit.bound == "below":
        best = f"less than every gain tried ({min(fit.sim):g}) would be needed"
    else:
        best = "no gain tried matches it"
    ok = ""
    if not isinstance(configured, tuple) and configured in fit.sim and fit.sim[configured].ratio is not None:
        v = fit.sim[configured].ratio
        ok = (f"; the simulator at {cfg_txt} keeps {v:.2f}: "
              + ("consistent" if lo <= v <= hi else "outside the bench's interval"))  # type: ignore[operator]
    return (f"walls: pressed against a wall the robots kept {b.ratio:.2f} (95 % {lo:.2f}-{hi:.2f}) of the turn they "
            f"keep in open space, over {b.n_wall} stretches ({b.seconds_wall:.0f} s){ok}; {best}")


def slide_verdict(bench: WallTurn, sim: dict[float, WallTurn]) -> str:
    """One line: how much of their wheels' speed along a wall the robots kept pressed against it,
    and what the simulator keeps at each gain tried (the slide is set by the walls' friction and
    the gain together, so it is reported, not fitted)."""
    if bench.ratio is None:
        return (f"walls: slide not measured (the recordings have {bench.n_wall} stretches driving along walls "
                f"pressed against them and {bench.n_free} in open space; at least 8 of each are needed)")
    lo, hi = bench.ci95 or (bench.ratio, bench.ratio)
    parts = []
    for g, w in sorted(sim.items()):
        if w.ratio is None:
            parts.append(f"{g:g}: -")
        else:
            parts.append(f"{g:g}: {w.ratio:.2f}" + ("" if lo <= w.ratio <= hi else " (outside)"))
    return (f"walls: pressed against a wall the robots kept {bench.ratio:.2f} (95 % {lo:.2f}-{hi:.2f}) of their "
            f"wheels' speed along it, over {bench.n_wall} stretches ({bench.seconds_wall:.0f} s); the simulator "
            "keeps, by gain, " + ", ".join(parts))


def wall_grid(turn: WallTurn, slide: WallTurn, turns: dict[float, dict[float, WallTurn]],
              slides: dict[float, dict[float, WallTurn]]) -> list[dict[str, Any]]:
    """Per wall friction and gain simulated: the turn and slide kept, and whether each lies inside
    the bench's 95 % interval (None when either side is not measured)."""

    def inside(b: WallTurn, s: WallTurn) -> bool | None:
        if b.ci95 is None or s.ratio is None:
            return None
        return bool(b.ci95[0] <= s.ratio <= b.ci95[1])

    rows = []
    for mu, by_gain in turns.items():
        for g, t in sorted(by_gain.items()):
            s = slides[mu][g]
            rows.append({"wall_friction": mu, "drive_kv_turn": g,
                         "turn": None if t.ratio is None else round(t.ratio, 4),
                         "slide": None if s.ratio is None else round(s.ratio, 4),
                         "turn_consistent": inside(turn, t), "slide_consistent": inside(slide, s)})
    return rows


def grid_verdict(grid: list[dict[str, Any]]) -> str:
    """One line: the wall frictions and gains whose simulated walls keep both the bench's turn and
    its slide, else those that keep each."""

    def named(rows: list[dict[str, Any]]) -> str:
        return ", ".join(f"wall_friction {r['wall_friction']:g} with drive_kv_turn {r['drive_kv_turn']:g}"
                         for r in rows) or "none"

    both = [r for r in grid if r["turn_consistent"] and r["slide_consistent"]]
    if both:
        return f"walls: both the bench's turn and its slide are kept by {named(both)}"
    if all(r["turn_consistent"] is None or r["slide_consistent"] is None for r in grid):
        return "walls: the turn and the slide are not both measured: no wall friction is judged"
    return ("walls: no wall friction and gain tried keeps both the bench's turn and its slide; the turn is kept by "
            f"{named([r for r in grid if r['turn_consistent']])}, the slide by "
            f"{named([r for r in grid if r['slide_consistent']])}")
