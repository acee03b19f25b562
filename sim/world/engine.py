"""Contests in MuJoCo, many in lockstep: sensing with latency, noise, controllers, drive, catch.

All contests of a call step together in one `mujoco.batch.Batch` (each on its own model;
results do not depend on the company a contest keeps). Between events the physics runs as
open-loop rollouts; at an event the due sensors are ray-cast (MuJoCo `mj_ray` on every
contest at once) and the due controllers are evaluated as one numpy batch. Events:
- a sensor sample for controller update c of a robot at physics step c * n - L (its drawn
  latency L in steps, n its control period in steps; clamped at 0);
- a controller update at step c * n; its command reaches the wheels at c * n + L_act.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco.batch import Batch

from sim import chassis as ch
from sim.config import ContestConfig
from sim.contest import (
    ROLES,
    Arena,
    ContestResult,
    Pose,
    RobotLog,
    draw_arena,
    draw_start_poses,
    robot_radius_cm,
    wrap_deg,
)
from sim.controller import COMMAND_WORDS, STOP, ControllerBatch, evaluate, take
from sim.envelope import Envelope, TrialDraw, draw_trial, response_bounds
from sim.fitness import contest_fitness
from sim.genome.model import Genome
from sim.phenotype import Phenotype, phenotype
from sim.world.mjcf import CM, RAY_GROUP, contest_xml, robot_geoms

SENSOR_IDS = ("IR1", "IR2", "IR3", "IR4", "Brush1", "Brush2", "Brush3", "Brush4")
CODES = tuple(sorted(COMMAND_WORDS))  # -2..2


@dataclass(frozen=True)
class ContestSetup:
    """Everything drawn before a contest starts (from its seed alone)."""

    seed: int
    arena: Arena
    start: tuple[Pose, Pose]
    draws: tuple[TrialDraw, TrialDraw]
    noise_ir: tuple[np.ndarray, np.ndarray]  # per robot (updates, 4) uniforms
    noise_brush: tuple[np.ndarray, np.ndarray]


def cone_offsets(cfg: ContestConfig) -> np.ndarray:
    """(rays, 2) [yaw, pitch] offsets (rad) of an IR beam's rays from its axis."""
    a = math.radians(cfg.ir_cone_half_angle_deg)
    rays = [(0.0, 0.0)]
    if cfg.ir_cone_rays >= 5:
        rays += [(a, 0.0), (-a, 0.0), (0.0, a), (0.0, -a)]
    if cfg.ir_cone_rays == 9:
        d = a / math.sqrt(2)
        rays += [(d, d), (d, -d), (-d, d), (-d, -d)]
    return np.array(rays)


def prepare(cfg: ContestConfig, envelopes: tuple[Envelope, Envelope], phenos: tuple[Phenotype, Phenotype],
            seed: int, start: tuple[Pose, Pose] | None = None) -> ContestSetup:
    """The contest's draws: arena, start poses (unless given), per-robot envelope draws and per-reading noise."""
    world_ss, *robot_ss = np.random.SeedSequence(seed).spawn(3)
    world = np.random.default_rng(world_ss)
    arena = draw_arena(cfg, world)
    radii = (robot_radius_cm(phenos[0]), robot_radius_cm(phenos[1]))
    drawn = draw_start_poses(arena, radii, cfg.start_clearance_cm, world)
    start = drawn if start is None else start
    draws, n_ir, n_br = [], [], []
    n_phys = cfg.steps * cfg.substeps
    for env, ss in zip(envelopes, robot_ss):
        rng = np.random.default_rng(ss)
        d = draw_trial(env, rng)
        period = max(1, round(d.control_period_s / cfg.physics_dt_s))
        updates = n_phys // period + 1
        draws.append(d)
        n_ir.append(rng.random((updates, 4)))
        n_br.append(rng.random((updates, 4)))
    return ContestSetup(seed, arena, start, (draws[0], draws[1]), (n_ir[0], n_ir[1]), (n_br[0], n_br[1]))


class _Role:
    """Per-robot-role arrays over the K contests of a batch."""

    def __init__(self, r: int, phenos: list[Phenotype], setups: list[ContestSetup], genomes: list[Genome],
                 env: Envelope, cfg: ContestConfig, body_id: int):
        k = len(phenos)
        self.r, self.env, self.body_id = r, env, body_id
        dt = cfg.physics_dt_s
        draws = [s.draws[r] for s in setups]
        self.period = np.array([max(1, round(d.control_period_s / dt)) for d in draws])
        lat = np.array([d.latency_steps(dt) for d in draws])
        self.l_act, self.l_ir, self.l_br = lat[:, 0], lat[:, 1], lat[:, 2]
        n_phys = cfg.steps * cfg.substeps
        self.updates = n_phys // self.period + 1
        u = int(self.updates.max())
        self.max_range = np.array([d.ir_max_range_cm for d in draws])
        self.p_miss = np.array([d.brush_p_miss for d in draws])[:, None]
        self.p_false = np.array([d.brush_p_false for d in draws])[:, None]
        self.speeds = np.zeros((k, 2, len(CODES)))  # cm/s per wheel per command code
        for i, d in enumerate(draws):
            for w, wheel in enumerate(("left", "right")):
                for j, code in enumerate(CODES):
                    self.speeds[i, w, j] = d.wheel_speed_cm_s[wheel][COMMAND_WORDS[code]]
        self.noise_ir = np.zeros((k, u, 4))
        self.noise_br = np.zeros((k, u, 4))
        for i, s in enumerate(setups):
            self.noise_ir[i, : len(s.noise_ir[r])] = s.noise_ir[r]
            self.noise_br[i, : len(s.noise_brush[r])] = s.noise_brush[r]
        # sensor geometry in the robot frame (cm, rad)
        self.pos = np.zeros((k, 8, 3))
        self.yaw = np.zeros((k, 8))
        self.present = np.zeros((k, 8), bool)
        for i, ph in enumerate(phenos):
            for sensor in ph.sensors:
                j = SENSOR_IDS.index(sensor.id)
                self.pos[i, j] = sensor.position
                self.yaw[i, j] = math.radians(sensor.yaw_deg)
                self.present[i, j] = True
        self.ir_dist = np.full((k, u, 4), np.inf)
        self.touch = np.zeros((k, u, 4), bool)
        self.raw = np.zeros((k, u, 9), np.int64)
        self.cmd = np.zeros((k, u, 2), np.int64)
        self.done_updates = np.zeros(k, np.int64)
        self.ctrl = ControllerBatch([g.controller for g in genomes], semantics=cfg.semantics, ir=cfg.ir_mapping)


def _segment_control(roles: list[_Role], ids: np.ndarray, n0: int, n1: int) -> np.ndarray:
    """ctrl (len(ids), n1 - n0, 6) for physics steps n0..n1-1: the commands in force at each step."""
    steps = np.arange(n0, n1)
    out = np.zeros((len(ids), n1 - n0, 6))
    for ro in roles:
        c = (steps[None, :] - ro.l_act[ids, None]) // ro.period[ids, None]  # (n, L)
        valid = c >= 0
        cc = np.clip(c, 0, None)
        codes = np.where(valid[..., None], ro.cmd[ids[:, None], cc], STOP)  # (n, L, 2)
        idx = codes - CODES[0]
        vl = np.take_along_axis(ro.speeds[ids, 0][:, None, :].repeat(n1 - n0, 1), idx[..., :1], 2)[..., 0]
        vr = np.take_along_axis(ro.speeds[ids, 1][:, None, :].repeat(n1 - n0, 1), idx[..., 1:], 2)[..., 0]
        base = 3 * ro.r
        out[:, :, base] = (vl + vr) / 2 * CM
        out[:, :, base + 2] = (vr - vl) / ch.WHEEL_BASE_CM
    return out


class ContestBatch:
    """K contests stepped together. Build, then `run()`."""

    def __init__(self, pairs: Sequence[tuple[Genome, Genome]], cfg: ContestConfig,
                 envelopes: tuple[Envelope, Envelope], seeds: Sequence[int], *, nthread: int = 1,
                 starts: Sequence[tuple[Pose, Pose]] | None = None):
        if len(pairs) != len(seeds) or not pairs:
            raise ValueError("need one seed per contest and at least one contest")
        if starts is not None and len(starts) != len(pairs):
            raise ValueError("need one pair of start poses per contest")
        self.cfg, self.envelopes = cfg, envelopes
        self.genomes = [tuple(p) for p in pairs]
        cache: dict[int, Phenotype] = {}

        def ph(g: Genome) -> Phenotype:
            if id(g) not in cache:
                cache[id(g)] = phenotype(g)
            return cache[id(g)]

        self.phenos = [(ph(a), ph(b)) for a, b in pairs]
        self.setups = [prepare(cfg, envelopes, p, int(s), None if starts is None else starts[i])
                       for i, (p, s) in enumerate(zip(self.phenos, seeds))]
        hull = cfg.breakage == "off"
        slots = max(len(robot_geoms(role, p[i])) for p in self.phenos for i, role in enumerate(ROLES))
        obstacle_slots = max(len(s.arena.obstacles) for s in self.setups)
        self.xml = [contest_xml(s.arena, p[0], p[1], cfg, slots, obstacle_slots, hull)
                    for s, p in zip(self.setups, self.phenos)]
        self.models = [mujoco.MjModel.from_xml_string(x) for x in self.xml]
        m0 = self.models[0]
        self.batch = Batch(m0, len(self.models), nthread=nthread)
        self.batch.set_models(self.models)
        self.touch_adr = int(m0.sensor_adr[mujoco.mj_name2id(m0, mujoco.mjtObj.mjOBJ_SENSOR, "touch")])
        body = [mujoco.mj_name2id(m0, mujoco.mjtObj.mjOBJ_BODY, f"{role}_parts") for role in ROLES]
        self.roles = [_Role(r, [p[r] for p in self.phenos], self.setups, [g[r] for g in self.genomes],
                            envelopes[r], cfg, body[r]) for r in range(2)]
        self.geomgroup = np.zeros(6, np.uint8)
        self.geomgroup[RAY_GROUP] = 1
        self.offsets = cone_offsets(cfg)

    def place(self, poses: np.ndarray | None = None) -> np.ndarray:
        """Reset every contest to its start poses (or to `poses`, (k, 2, 3) m/rad); returns them."""
        if poses is None:
            poses = np.array([[[p.x_cm * CM, p.y_cm * CM, math.radians(p.yaw_deg)] for p in s.start]
                              for s in self.setups])
        self.batch.reset()
        self.batch.bind("qpos")[:] = poses.reshape(len(self.models), -1)
        self._beam_geometry()
        return poses

    # --- sensing --------------------------------------------------------------------------------
    def _beam_geometry(self) -> None:
        """Per contest, the origin and direction of every ray in its robot's frame (m), in ray order:
        pred IR1..IR4 x cone rays, pred Brush1..4, then the same for the prey."""
        nr = len(self.offsets)
        k = len(self.models)
        org, vec = [], []
        for ro in self.roles:
            p = ro.pos * CM  # (k, 8, 3)
            ir_yaw = ro.yaw[:, :4, None] + self.offsets[None, None, :, 0]  # (k, 4, nr)
            ir_pitch = np.broadcast_to(self.offsets[None, None, :, 1], ir_yaw.shape)
            ir_v = np.stack([np.cos(ir_pitch) * np.cos(ir_yaw), np.cos(ir_pitch) * np.sin(ir_yaw),
                             np.sin(ir_pitch)], -1).reshape(k, 4 * nr, 3)
            br_v = np.stack([np.cos(ro.yaw[:, 4:]), np.sin(ro.yaw[:, 4:]), np.zeros((k, 4))], -1)
            org.append(np.concatenate([np.repeat(p[:, :4], nr, axis=1), p[:, 4:]], 1))
            vec.append(np.concatenate([ir_v, br_v], 1))
        self.ray_org = np.stack(org, 1)  # (k, 2, R, 3)
        self.ray_vec = np.stack(vec, 1)
        per = 4 * nr + 4
        self.ray_exclude = np.repeat(np.array([ro.body_id for ro in self.roles], np.int32), per)[None, :]
        self.ray_exclude = np.ascontiguousarray(np.broadcast_to(self.ray_exclude, (k, 2 * per)))
        self.rays_per_robot = per

    def _cast(self, ids: np.ndarray, pnt: np.ndarray, vec: np.ndarray) -> np.ndarray:
        """mj_ray for every ray of contests `ids`: distances (m), -1 for a miss."""
        core = getattr(self.batch, "_b", None)
        if core is None or not hasattr(core, "ray"):  # public API (slower: checks and copies)
            return self.batch.ray(pnt, vec, geomgroup=self.geomgroup, bodyexclude=self.ray_exclude[ids], ids=ids)[0]
        ids32 = ids.astype(np.int32)
        dist = np.empty(pnt.shape[:2])
        geom = np.empty(pnt.shape[:2], np.int32)
        self.batch._check(ids32, core.ray(ids32, pnt, vec, self.geomgroup, True,
                                          np.ascontiguousarray(self.ray_exclude[ids]), dist, geom, None))
        return dist

    def _rays(self, ids: np.ndarray, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Beam distances (cm; inf = nothing) for both robots of contests `ids` at poses (n, 2, 3) m/rad.

        Returns ir (n, 2, 4) and brush (n, 2, 4).
        """
        n, nr, per = len(ids), len(self.offsets), self.rays_per_robot
        c = np.cos(pose[:, :, 2])[..., None]  # (n, 2, 1)
        s = np.sin(pose[:, :, 2])[..., None]
        o, v = self.ray_org[ids], self.ray_vec[ids]
        pnt = np.empty_like(o)
        vec = np.empty_like(v)
        pnt[..., 0] = pose[:, :, 0:1] + c * o[..., 0] - s * o[..., 1]
        pnt[..., 1] = pose[:, :, 1:2] + s * o[..., 0] + c * o[..., 1]
        pnt[..., 2] = o[..., 2]
        vec[..., 0] = c * v[..., 0] - s * v[..., 1]
        vec[..., 1] = s * v[..., 0] + c * v[..., 1]
        vec[..., 2] = v[..., 2]
        dist = self._cast(ids, pnt.reshape(n, 2 * per, 3), vec.reshape(n, 2 * per, 3))
        d = np.where(dist < 0, np.inf, dist / CM).reshape(n, 2, per)
        ir = d[:, :, : 4 * nr].reshape(n, 2, 4, nr).min(-1)
        return ir, d[:, :, 4 * nr:]

    # --- main loop ------------------------------------------------------------------------------
    def run(self) -> list[ContestResult]:
        """Run every contest to its end (catch or last step)."""
        cfg = self.cfg
        k = len(self.models)
        n_phys = cfg.steps * cfg.substeps
        hist = np.zeros((k, n_phys + 1, 2, 3))
        self.ctrl_log = np.zeros((k, n_phys, self.models[0].nu))  # what the drives were told, per physics step
        hist[:, 0] = self.place()
        end = np.full(k, n_phys)  # last state index of each contest
        caught = np.zeros(k, bool)
        active = np.ones(k, bool)
        hall_window = max(1, round(cfg.hall_window_s / cfg.physics_dt_s))
        self._fill_before_start(hist)
        cur = 0
        for e in [*self._event_steps(n_phys).tolist(), n_phys]:
            ids = np.flatnonzero(active)
            if e > cur:
                ctrl = _segment_control(self.roles, ids, cur, e)
                self.ctrl_log[ids, cur:e] = ctrl
                qrec, srec = self._rollout(ids, e - cur, ctrl)
                hist[ids, cur + 1:e + 1] = qrec.reshape(len(ids), e - cur, 2, 3)
                touch = srec[:, :, self.touch_adr] > 0
                hit = touch.any(1)
                if hit.any():
                    end[ids[hit]] = cur + touch[hit].argmax(1)
                    caught[ids[hit]] = True
                    active[ids[hit]] = False
                    ids = ids[~hit]
                cur = e
                if ids.size == 0 or e == n_phys:
                    break
            self._sample(e, ids, hist[ids, e])
            self._update(e, ids, hist, hall_window)
        self.end_step = end
        return [self._result(i, hist[i], int(end[i]), bool(caught[i])) for i in range(k)]

    def _rollout(self, ids: np.ndarray, nstep: int, ctrl: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Open-loop physics steps of contests `ids`; qpos and sensordata after each step."""
        core = getattr(self.batch, "_b", None)
        if core is None or not hasattr(core, "rollout"):
            rec = self.batch.rollout(nstep, control=ctrl, record=("qpos", "sensordata"), ids=ids)
            return rec["qpos"], rec["sensordata"]
        m = self.models[0]
        ids32 = ids.astype(np.int32)
        q = np.empty((len(ids), nstep, m.nq))
        sd = np.empty((len(ids), nstep, m.nsensordata))
        self.batch._check(ids32, core.rollout(ids32, nstep, ctrl, int(mujoco.mjtState.mjSTATE_CTRL),
                                              [("qpos", 0, q), ("sensordata", 0, sd)]))
        return q, sd

    def _event_steps(self, n_phys: int) -> np.ndarray:
        steps = []
        for ro in self.roles:
            for i in range(len(self.models)):
                c = np.arange(ro.updates[i]) * ro.period[i]
                steps += [c, np.maximum(c - ro.l_ir[i], 0), np.maximum(c - ro.l_br[i], 0)]
        ev = np.unique(np.concatenate(steps))
        return ev[(ev > 0) & (ev < n_phys)]

    def _fill_before_start(self, hist: np.ndarray) -> None:
        """Updates whose sample time falls at or before the start see the start; then the step-0 update."""
        ids = np.arange(len(self.models))
        ir, br = self._rays(ids, hist[:, 0])
        for r, ro in enumerate(self.roles):
            touch = br[:, r] <= ch.BRUSH_LENGTH_CM
            for lat, store, val in ((ro.l_ir, ro.ir_dist, ir[:, r]), (ro.l_br, ro.touch, touch)):
                last = np.minimum(lat // ro.period, ro.updates - 1)
                for i in ids:
                    store[i, : last[i] + 1] = val[i]
        self._update(0, ids, hist, max(1, round(self.cfg.hall_window_s / self.cfg.physics_dt_s)))

    def _sample(self, e: int, ids: np.ndarray, pose: np.ndarray) -> None:
        """Cast the beams of contests with a sample due at step e; store them for their updates."""
        dues = []
        for ro in self.roles:
            per = ro.period[ids]
            dues.append(((e + ro.l_ir[ids]) % per == 0, (e + ro.l_br[ids]) % per == 0))
        any_due = dues[0][0] | dues[0][1] | dues[1][0] | dues[1][1]
        if not any_due.any():
            return
        sel = ids[any_due]
        ir, br = self._rays(sel, pose[any_due])
        touch = br <= ch.BRUSH_LENGTH_CM
        for r, ro in enumerate(self.roles):
            for due, lat, store, val in ((dues[r][0], ro.l_ir, ro.ir_dist, ir[:, r]),
                                         (dues[r][1], ro.l_br, ro.touch, touch[:, r])):
                m = due[any_due]
                if not m.any():
                    continue
                who = sel[m]
                c = (e + lat[who]) // ro.period[who]
                ok = c < ro.updates[who]
                store[who[ok], c[ok]] = val[m][ok]

    def _update(self, e: int, ids: np.ndarray, hist: np.ndarray, hall_window: int) -> None:
        """Controller updates due at step e: noise, Hall, network, command log."""
        for ro in self.roles:
            per = ro.period[ids]
            due = (e % per == 0) & (e // per < ro.updates[ids])
            if not due.any():
                continue
            sel = ids[due]
            c = e // per[due]
            dist = ro.ir_dist[sel, c]
            finite = np.isfinite(dist)
            lo, hi = response_bounds(ro.env, np.where(finite, dist, 0.0))
            raw = np.empty((len(sel), 9), np.int64)
            raw_ir = np.rint(lo + ro.noise_ir[sel, c] * (hi - lo))
            raw[:, :4] = np.where(finite & (dist <= ro.max_range[sel, None]) & ro.present[sel, :4], raw_ir, 0.0)
            touch = ro.touch[sel, c] & ro.present[sel, 4:]
            u = ro.noise_br[sel, c]
            raw[:, 4:8] = np.where(touch, u >= ro.p_miss[sel], u < ro.p_false[sel])
            back = max(e - hall_window, 0)
            d = hist[sel, e, ro.r, :2] - hist[sel, back, ro.r, :2]
            raw[:, 8] = (d[:, 0] ** 2 + d[:, 1] ** 2) < (self.cfg.hall_threshold_cm * CM) ** 2
            np.clip(raw[:, :4], 0, 255, out=raw[:, :4])
            nets = ro.ctrl.nets if len(sel) == len(self.models) else take(ro.ctrl.nets, sel)
            ro.raw[sel, c] = raw
            ro.cmd[sel, c] = evaluate(nets, raw, semantics=ro.ctrl.semantics, ir=ro.ctrl.ir)
            ro.done_updates[sel] = c + 1

    # --- results --------------------------------------------------------------------------------
    def _result(self, i: int, hist: np.ndarray, end: int, caught: bool) -> ContestResult:
        cfg = self.cfg
        g = cfg.substeps
        idx = np.arange(0, end + 1, g)
        if idx[-1] != end:
            idx = np.append(idx, end)
        t = idx * cfg.physics_dt_s
        poses = hist[idx].copy()
        poses[..., :2] /= CM
        poses[..., 2] = wrap_deg(np.degrees(poses[..., 2]))
        catch = float(end * cfg.physics_dt_s) if caught else None
        fit = contest_fitness(t, poses[:, 0, :2], poses[:, 1, :2], catch, form=cfg.fitness_form)
        logs = []
        for ro in self.roles:
            n = int(ro.done_updates[i])
            logs.append(RobotLog(role=ROLES[ro.r], draw=self.setups[i].draws[ro.r],
                                 update_t_s=np.arange(n) * ro.period[i] * cfg.physics_dt_s,
                                 raw=ro.raw[i, :n].copy(), commands=ro.cmd[i, :n].copy(),
                                 ir_distance_cm=ro.ir_dist[i, :n].copy()))
        steps = int(math.ceil(end / g))
        return ContestResult(seed=self.setups[i].seed, arena=self.setups[i].arena, t_s=t, poses=poses,
                             caught=caught, catch_time_s=catch, steps=steps, fitness=fit,
                             robots=(logs[0], logs[1]))


def run_contests(pairs: Sequence[tuple[Genome, Genome]], cfg: ContestConfig, envelopes: tuple[Envelope, Envelope],
                 seeds: Sequence[int], *, nthread: int = 1,
                 starts: Sequence[tuple[Pose, Pose]] | None = None) -> list[ContestResult]:
    """Run contests (predator, prey) with one seed each; the same seed gives the same contest, bit for bit.

    `starts` replaces the drawn start poses (tests, replays of recorded trials).
    """
    return ContestBatch(pairs, cfg, envelopes, seeds, nthread=nthread, starts=starts).run()


def run_contest(pred: Genome, prey: Genome, cfg: ContestConfig, envelopes: tuple[Envelope, Envelope],
                seed: int) -> ContestResult:
    """One contest."""
    return run_contests([(pred, prey)], cfg, envelopes, [seed])[0]
