"""Scoring a contest recording: the real fitness by the simulator's own fitness function, N simulated
contests of the same genomes from the same start poses, and the reality-gap figures."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from bench.errors import CliError
from calibration.geometry import to_world
from calibration.recording import Recording, read_recording
from calibration.timing import check_timing
from calibration.track import Tracks, track_recording
from sim.envelope import Envelope, Interval, thesis_preset
from sim.fitness import FitnessBreakdown, contest_fitness

TOUCH_CM = 1.0  # catch shapes closer than this count as touching (a catch)
CATCH_SHAPES = ("sim", "outline")  # the simulator's collision solids, or the robots' outlines
CATCH_CHECK_S = 0.02  # the touch test runs on this grid (the simulator's physics step)
NEAR_WALL_CM = 15.0  # behaviour descriptor: robot centre this close to a wall
# behaviour descriptor: the robot's outline (footprint) this close to a wall, i.e. touching it
# within the tracking's and the bodies' few millimetres
AT_WALL_CM = 2.0


def _poly_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Smallest distance between two closed polygons' outlines (0 when they cross or nest)."""
    from calibration.geometry import point_in_polygon

    if point_in_polygon(a, b).any() or point_in_polygon(b, a).any():
        return 0.0

    def pts_to_edges(p: np.ndarray, q: np.ndarray) -> float:
        e0, e1 = q, np.roll(q, -1, axis=0)
        d = e1 - e0
        t = np.clip(((p[:, None, :] - e0[None]) * d[None]).sum(-1) / np.maximum((d * d).sum(-1), 1e-12)[None], 0, 1)
        proj = e0[None] + t[..., None] * d[None]
        return float(np.min(np.linalg.norm(p[:, None, :] - proj, axis=-1)))

    return min(pts_to_edges(a, b), pts_to_edges(b, a))


@dataclass
class Descriptors:
    near_wall: float  # fraction of samples within NEAR_WALL_CM of a wall
    mean_speed: float  # cm/s
    mean_turn: float  # |deg/s|
    at_wall: float | None = None  # fraction of samples with the outline within AT_WALL_CM of a wall

    def to_json(self) -> dict[str, float]:
        out = {
            "near_wall": round(self.near_wall, 4),
            "mean_speed_cm_s": round(self.mean_speed, 3),
            "mean_turn_deg_s": round(self.mean_turn, 3),
        }
        if self.at_wall is not None:
            out["at_wall"] = round(self.at_wall, 4)
        return out


def outline_wall_gap(xy: np.ndarray, yaw_deg: np.ndarray, footprint: np.ndarray, arena: tuple[float, float]
                     ) -> np.ndarray:
    """Per sample, the smallest distance from the robot's outline (footprint polygon, robot frame,
    cm) to the arena's walls, negative where it reaches through one. The walls are straight, so a
    polygon's nearest point to each is one of its vertices."""
    w, h = arena
    c, s = np.cos(np.radians(yaw_deg))[:, None], np.sin(np.radians(yaw_deg))[:, None]
    fx, fy = footprint[:, 0][None], footprint[:, 1][None]
    x = xy[:, 0, None] + c * fx - s * fy
    y = xy[:, 1, None] + s * fx + c * fy
    return np.minimum.reduce([x.min(1), (w - x).min(1), y.min(1), (h - y).min(1)])


def descriptors(t: np.ndarray, xy: np.ndarray, yaw_deg: np.ndarray, arena: tuple[float, float],
                footprint: np.ndarray | None = None) -> Descriptors:
    w, h = arena
    wall = np.minimum.reduce([xy[:, 0], w - xy[:, 0], xy[:, 1], h - xy[:, 1]])
    at_wall = None if footprint is None or not len(wall) else float(
        np.mean(outline_wall_gap(xy, yaw_deg, footprint, arena) <= AT_WALL_CM))
    dt = np.diff(t)
    sp = np.hypot(*np.diff(xy, axis=0).T) / np.maximum(dt, 1e-9) if len(t) > 1 else np.zeros(0)
    turn = np.abs(np.diff(np.unwrap(np.radians(yaw_deg)))) / np.maximum(dt, 1e-9) if len(t) > 1 else np.zeros(0)
    return Descriptors(
        float(np.mean(wall < NEAR_WALL_CM)) if len(wall) else 0.0,
        float(np.mean(sp)) if len(sp) else 0.0,
        float(np.degrees(np.mean(turn))) if len(turn) else 0.0,
        at_wall,
    )


@dataclass
class RealContest:
    t: np.ndarray  # control-step times from the start (s)
    poses: np.ndarray  # (N, 2, 3) x, y (cm), yaw (deg) of pred, prey
    catch_time_s: float | None
    fitness: FitnessBreakdown


@dataclass
class Score:
    recording: Recording
    tracks: Tracks
    envelope: Envelope
    real: RealContest
    sims: list[Any]  # sim.contest.ContestResult
    summary: dict[str, Any] = field(default_factory=dict)
    catch_shape: str = "sim"


def trial_section(rec: Recording) -> dict[str, Any]:
    """recording.json's `trial` extension (written by `gapbench trial`), or empty."""
    trial = rec.meta.get("trial")
    return trial if isinstance(trial, dict) else {}


def trial_status(rec: Recording) -> str:
    """How the trial ended (`trial.status`); recordings without the section count as complete."""
    return str(trial_section(rec).get("status", "complete"))


def catch_shapes(genome: Any, shape: str) -> list[np.ndarray]:
    """Convex polygons (robot frame, cm) whose contact is a catch: the simulator's collision
    solid (`sim`: the rounded outline prism a contest collides with, so bench and simulation
    agree on what a catch is) or the robot's outline (`outline`: contact of the bricks' hull)."""
    from sim.phenotype import phenotype
    from sim.world.mjcf import hull_outline_of

    ph = phenotype(genome)
    if shape == "outline":
        return [np.asarray(ph.footprint, float)]
    if shape != "sim":
        raise ValueError(f"catch shape must be one of {CATCH_SHAPES}, got {shape!r}")
    return [hull_outline_of(ph)]


def _shapes_gap(pa: np.ndarray, sa: list[np.ndarray], pb: np.ndarray, sb: list[np.ndarray]) -> float:
    """Smallest distance between two robots' catch shapes at poses (x, y, yaw rad)."""
    wa = [to_world(pa, s) for s in sa]
    wb = [to_world(pb, s) for s in sb]
    return min(_poly_distance(a, b) for a in wa for b in wb)


def real_contest(rec: Recording, tracks: Tracks, step_s: float, steps: int, form: str,
                 shapes: dict[str, list[np.ndarray]] | None = None) -> RealContest:
    """The tracked trial on the control-step grid from the programs' start, cut at the first touch
    of the catch shapes (default: the recording's footprints), tested every CATCH_CHECK_S."""
    trial = trial_section(rec)
    t0 = trial.get("run_t")
    if not isinstance(t0, (int, float)):
        t0 = float(rec.frame_t[0]) if len(rec.frame_t) else 0.0
    stop = trial.get("stop_t")
    end = min(float(tracks.t[-1]), float(stop) if isinstance(stop, (int, float)) else math.inf)
    n = int(min(steps, math.floor((end - t0) / step_s + 1e-9))) + 1
    if n < 2:
        raise CliError(f"{rec.path}: the recording covers less than one control step after the start")

    def poses_at(rel: np.ndarray) -> np.ndarray:
        out = np.zeros((len(rel), 2, 3))
        for j, name in enumerate(("pred", "prey")):
            x, _ = tracks.at(name, t0 + rel)
            if not np.isfinite(x[:, :3]).all():
                for k in range(3):  # hold the nearest tracked value at the ends, per component
                    good = np.isfinite(x[:, k])
                    if not good.any():
                        raise CliError(f"{rec.path}: robot {name} was never tracked")
                    x[:, k] = np.interp(rel, rel[good], x[good, k])
            out[:, j, 0:2] = x[:, 0:2]
            out[:, j, 2] = np.degrees(x[:, 2])
        return out

    t_grid = step_s * np.arange(n)
    shapes = shapes or {nm: [np.asarray(rec.robots[nm].footprint_cm, float)] for nm in ("pred", "prey")}
    reach = {nm: max(float(np.hypot(*s.T).max()) for s in shapes[nm]) for nm in shapes}
    fine = np.arange(0.0, min(end - t0, steps * step_s) + 1e-9, CATCH_CHECK_S)
    fp = poses_at(fine)
    near = np.flatnonzero(np.hypot(*(fp[:, 0, :2] - fp[:, 1, :2]).T) <= reach["pred"] + reach["prey"] + TOUCH_CM)
    catch = None
    for k in near:
        a = np.array([fp[k, 0, 0], fp[k, 0, 1], math.radians(fp[k, 0, 2])])
        b = np.array([fp[k, 1, 0], fp[k, 1, 1], math.radians(fp[k, 1, 2])])
        if _shapes_gap(a, shapes["pred"], b, shapes["prey"]) <= TOUCH_CM:
            catch = float(round(fine[k], 6))
            break
    if catch is not None:  # the samples end at the catch, as a simulated contest's do
        t_grid = t_grid[t_grid < catch - 1e-9]
        t_grid = np.append(t_grid, catch)
    poses = poses_at(t_grid)
    fit = contest_fitness(t_grid, poses[:, 0, :2], poses[:, 1, :2], catch, form=form)
    return RealContest(t_grid, poses, catch, fit)


CHARGE_LIMITS = (0.5, 1.5)  # a charge factor outside these is not a battery's: not applied


def at_charge(env: Envelope, rec: Recording, robot: str) -> tuple[Envelope, float | None]:
    """`env` with its wheel speeds at the charge `robot`'s batteries had in this recording, when the
    envelope's calibration measured a significant drift of speed with the boards' uptime
    (`fit.motor_speed_drift`): every speed interval times 1 + per_min * (uptime - ref), the
    uptime the board's clock at the recording's middle frame. The charge is then known, so an
    envelope's common speed factor (`motor_speed_scale`, which spans the charges calibration saw)
    is not drawn on top of it. Else `env` and None."""
    drift = (env.fit or {}).get("motor_speed_drift")
    if not isinstance(drift, dict) or not drift.get("significant") or "ref_uptime_min" not in drift:
        return env, None
    if len(rec.frame_t) == 0 or robot not in rec.robots:
        return env, None
    mid = float((rec.frame_t[0] + rec.frame_t[-1]) / 2)
    uptime_min = (mid - rec.board_clock(robot).offset_s) / 60.0
    factor = 1.0 + float(drift["per_min"]) * (uptime_min - float(drift["ref_uptime_min"]))
    if not CHARGE_LIMITS[0] <= factor <= CHARGE_LIMITS[1]:
        return env, None
    speeds = {w: {c: Interval(iv.estimate * factor, iv.low * factor, iv.high * factor) for c, iv in d.items()}
              for w, d in env.motor_speed_cm_s.items()}  # factor > 0: the order of low and high holds
    known = replace(env, motor_speed_cm_s=speeds, motor_speed_scale=None, motor_speed_scale_shared=False)
    return known, round(factor, 4)


def score_recording(
    rec_dir: str | Path,
    *,
    envelope: Envelope | None = None,
    sim_trials: int = 10,
    seed: int = 0,
    tracks: Tracks | None = None,
    catch_shape: str = "sim",
    accept_poor_timing: bool = False,
    prey_envelope: Envelope | None = None,
    config: Any = None,
) -> Score:
    """Score a contest recording against `sim_trials` simulated contests with `envelope`
    (the prey's with `prey_envelope` where given: two robots of a reality at fixed points).

    `catch_shape`: what must touch for a bench catch (`catch_shapes`); `sim` by default, the
    shapes whose contact ends a simulated contest. A recording whose timing fails the quality
    gates (calibration.timing) is refused unless `accept_poor_timing`; then it is noted.
    `config`: the simulator's contest set-up (`sim.config.ContestConfig`, the default where not
    given); its length, arena and obstacles are the recording's."""
    from sim.config import ContestConfig
    from sim.contest import Pose
    from sim.genome.xmlio import read_genome
    from sim.world.engine import run_contests

    rec = read_recording(rec_dir)
    timing_notes = check_timing(rec.meta, str(rec.path), accept_poor_timing, rec.grab_t)
    for name in ("pred", "prey"):
        if name not in rec.robots:
            raise CliError(f"{rec.path / 'recording.json'}: field robots: a contest needs robots pred and prey")
        if not rec.robots[name].genotype:
            raise CliError(
                f"{rec.path / 'recording.json'}: field robots.{name}.genotype is missing "
                "(scoring re-simulates the genomes)"
            )
    genomes = {n: read_genome(rec.path / str(rec.robots[n].genotype)) for n in ("pred", "prey")}
    env = envelope or thesis_preset()
    w, h = rec.arena_cm
    trial = trial_section(rec)
    duration = float(trial.get("duration_s", 60.0))
    base = ContestConfig() if config is None else config
    steps = max(1, int(round(duration / base.step_s)))
    cfg = replace(base, steps=steps, arena_width_cm=(w, w), arena_height_cm=(h, h), obstacles=())
    tracks = tracks or track_recording(rec)
    shapes = {n: catch_shapes(genomes[n], catch_shape) for n in ("pred", "prey")}
    real = real_contest(rec, tracks, cfg.step_s, steps, cfg.fitness_form, shapes)
    if trial_status(rec) != "complete" and real.catch_time_s is None and len(real.t) - 1 < steps:
        # stopped early (Ctrl-C, an error, or a host that died) before any catch: simulate the span
        # the recording covers, so both sides are scored over the same time
        cfg = replace(cfg, steps=len(real.t) - 1)
    pose0 = [
        Pose(x_cm=float(real.poses[0, j, 0]), y_cm=float(real.poses[0, j, 1]), yaw_deg=float(real.poses[0, j, 2]))
        for j in range(2)
    ]
    start = (pose0[0], pose0[1])
    # the batteries' charge at this trial, when calibration measured the speeds' drift with uptime
    (env_pred, charge_pred), (env_prey, charge_prey) = (at_charge(env, rec, "pred"),
                                                        at_charge(prey_envelope or env, rec, "prey"))
    sims = run_contests(
        [(genomes["pred"], genomes["prey"])] * sim_trials,
        cfg,
        (env_pred, env_prey),
        [seed + i for i in range(sim_trials)],
        starts=[start] * sim_trials,
    )
    score = Score(rec, tracks, env, real, sims, catch_shape=catch_shape)
    score.summary = gap_summary(score, (w, h))
    score.summary["sim"]["config"] = cfg.to_dict()  # the contest set-up simulated (arena and length the bench's)
    if charge_pred is not None or charge_prey is not None:
        score.summary["charge_factor"] = {"pred": charge_pred, "prey": charge_prey}
    if timing_notes:
        score.summary["timing_notes"] = timing_notes
    return score


def _ratio(real: float, sim: float) -> float | None:
    return None if sim == 0 else round(real / sim, 4)


def gap_summary(s: Score, arena: tuple[float, float]) -> dict[str, Any]:
    """The reality-gap figures as JSON-ready data."""
    real, sims = s.real, s.sims
    out: dict[str, Any] = {
        "recording": str(s.recording.path),
        "sim_trials": len(sims),
        "real": {
            "fitness": {"predator": real.fitness.predator, "prey": real.fitness.prey},
            "caught": real.catch_time_s is not None,
            "catch_time_s": real.catch_time_s,
            "seconds": float(real.t[-1]),
            "catch_shape": s.catch_shape,
            "status": trial_status(s.recording),
        },
    }
    fp = np.array([c.fitness.predator for c in sims])
    fq = np.array([c.fitness.prey for c in sims])
    caught = [c.catch_time_s for c in sims if c.caught]
    out["sim"] = {
        "fitness": {
            "predator": {"mean": float(fp.mean()), "sd": float(fp.std()), "all": fp.tolist()},
            "prey": {"mean": float(fq.mean()), "sd": float(fq.std()), "all": fq.tolist()},
        },
        "catch_rate": len(caught) / len(sims),
        "caught": [bool(c.caught) for c in sims],  # per contest, in the order of "all"
        "mean_catch_time_s": float(np.mean(caught)) if caught else None,
    }
    out["transfer_ratio"] = {
        "predator": _ratio(real.fitness.predator, float(fp.mean())),
        "prey": _ratio(real.fitness.prey, float(fq.mean())),
    }
    # divergence: distance between the real and each simulated robot at each time (until either ends)
    marks = {}
    curves = {}
    for j, name in enumerate(("pred", "prey")):
        per_t = []
        for k in range(len(real.t)):
            d = [math.hypot(*(c.poses[k, j, :2] - real.poses[k, j, :2])) for c in sims if k < len(c.t_s)]
            per_t.append(float(np.mean(d)) if d else math.nan)
        curves[name] = per_t
        at = {m: int(round(m / 0.1)) for m in (5, 10, 30, 60)}
        # None where the bench trial or every simulated contest had ended (a catch) by then
        marks[name] = {
            f"{m}s": (round(per_t[k], 3) if k < len(per_t) and math.isfinite(per_t[k]) else None) for m, k in at.items()
        }
    out["divergence_cm"] = marks
    out["divergence_curve_cm"] = {n: [None if math.isnan(v) else round(v, 3) for v in c] for n, c in curves.items()}
    desc = {}
    for j, name in enumerate(("pred", "prey")):
        spec = s.recording.robots.get(name)
        outline = None if spec is None else np.asarray(spec.footprint_cm, float)
        r = descriptors(real.t, real.poses[:, j, :2], real.poses[:, j, 2], arena, outline)
        sd = [descriptors(c.t_s, c.poses[:, j, :2], c.poses[:, j, 2], arena, outline) for c in sims]
        desc[name] = {
            "real": r.to_json(),
            "sim": {k: round(float(np.mean([d.to_json()[k] for d in sd])), 4) for k in r.to_json()},
        }
    out["behaviour"] = desc
    return out
