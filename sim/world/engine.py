"""Contests in MuJoCo, many in lockstep: sensing with latency, noise, controllers, drive, catch.

All contests of a call step together in one `mujoco.batch.Batch` (each on its own model;
results do not depend on the company a contest keeps). Between controller updates the
physics runs as open-loop rollouts recording every physics step's poses. At update c of a
robot (physics step c * n, n its control period in steps) its readings are those of the
world at step c * n - L (L its drawn IR or brush latency in steps, clamped at the start):
- the static world (walls, obstacles) does not move, so beams from the robot's pose then
  are intersected with it now (walls analytically, obstacles with MuJoCo's `mj_ray`);
- the other robot is rigid, so each beam is carried into its frame at that step and out of
  its frame now, and cast against its parts alone (only when the robots are within reach).
The update's command reaches the wheels at c * n + L_act. Controllers of every due robot
are evaluated as one numpy batch.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco.batch import Batch

from sim import beams
from sim import chassis as ch
from sim.config import ContestConfig, draw_kv_turn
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
from sim.controller import COMMAND_WORDS, IR_THREE_LEVEL_BANDS, MUL, STOP, ControllerBatch
from sim.envelope import Envelope, ResponseRow, TrialDraw, draw_trial, held_age, shared_speed_scale, signal_curve
from sim.errors import SimError
from sim.fitness import contest_fitness
from sim.genome.model import Genome
from sim.phenotype import Phenotype, phenotype
from sim.world import kernels
from sim.world.mjcf import (
    BREAK_SENSOR_DIM,
    CM,
    PAD_GROUP,
    PART_GROUP,
    STATIC_GROUP,
    contest_xml,
    part_shapes,
    robot_geoms,
    slot_names,
)

SENSOR_IDS = ("IR1", "IR2", "IR3", "IR4", "Brush1", "Brush2", "Brush3", "Brush4")
CODES = tuple(sorted(COMMAND_WORDS))  # -2..2


class ContestPhysicsError(SimError, RuntimeError):
    """A contest whose physics went wrong (a robot thrown out of the arena): not to be scored."""


@dataclass(frozen=True)
class ContestSetup:
    """Everything drawn before a contest starts (from its seed alone)."""

    seed: int
    arena: Arena
    start: tuple[Pose, Pose]
    draws: tuple[TrialDraw, TrialDraw]
    noise_ir: tuple[np.ndarray, np.ndarray]  # per robot (updates, 4) uniforms
    noise_brush: tuple[np.ndarray, np.ndarray]
    kv_turn: float  # the yaw servos' gain (`ContestConfig.drive_kv_turn`, drawn from a range)


def prepare(cfg: ContestConfig, envelopes: tuple[Envelope, Envelope], phenos: tuple[Phenotype, Phenotype],
            seed: int, start: tuple[Pose, Pose] | None = None) -> ContestSetup:
    """The contest's draws: arena, start poses (unless given), per-robot envelope draws and per-reading noise."""
    world_ss, *robot_ss = np.random.SeedSequence(seed).spawn(3)
    world = np.random.default_rng(world_ss)
    arena = draw_arena(cfg, world)
    radii = (robot_radius_cm(phenos[0]), robot_radius_cm(phenos[1]))
    drawn = draw_start_poses(arena, radii, cfg.start_clearance_cm, world)
    start = drawn if start is None else start
    kv_turn = draw_kv_turn(cfg, world)  # after the arena and starts: without a range nothing is drawn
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
    pair = shared_speed_scale(envelopes, (draws[0], draws[1]))  # batteries that run down together
    return ContestSetup(seed, arena, start, pair, (n_ir[0], n_ir[1]), (n_br[0], n_br[1]), kv_turn)


_BODIES: OrderedDict[tuple, Phenotype] = OrderedDict()
_BODY_CACHE_SIZE = 256


def body_of(genome: Genome) -> Phenotype:
    """The phenotype, remembered by body (species, format, chassis): offspring whose mutations
    touched only the network share their parent's geometry."""
    key = (genome.species, genome.format, genome.chassis)
    ph = _BODIES.get(key)
    if ph is None:
        ph = phenotype(genome)
        _BODIES[key] = ph
        if len(_BODIES) > _BODY_CACHE_SIZE:
            _BODIES.popitem(last=False)
    else:
        _BODIES.move_to_end(key)
    return ph


_NO_WALLS = (np.full((1, 1), np.inf), np.ones((1, 1)))  # the walls' geometry when nothing needs it


def _tables(tables: list[tuple[ResponseRow, ...]]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Response tables per robot role as the kernels take them: distance, low and high (roles x
    rows, zero-padded) and each role's number of rows (0: no table)."""
    rows = max([len(t) for t in tables] + [1])
    x, lo, hi = (np.zeros((len(tables), rows)) for _ in range(3))
    for ri, table in enumerate(tables):
        for q, row in enumerate(table):
            x[ri, q], lo[ri, q], hi[ri, q] = row.distance_cm, row.low, row.high
    return x, lo, hi, np.array([len(t) for t in tables], np.int64)


class _Robots:
    """Per-robot arrays over the K contests of a batch, shape (K, 2, ...): index 0 pred, 1 prey."""

    def __init__(self, phenos: list[tuple[Phenotype, Phenotype]], setups: list[ContestSetup],
                 genomes: list[tuple[Genome, Genome]], envelopes: tuple[Envelope, Envelope], cfg: ContestConfig):
        k = len(phenos)
        dt = cfg.physics_dt_s
        draws = [[s.draws[r] for r in range(2)] for s in setups]
        self.envelopes = envelopes
        # IR response rows per robot role: distance, low, high
        self.resp_x, self.resp_lo, self.resp_hi, self.resp_n = _tables([env.ir_response for env in envelopes])
        self.period = np.array([[max(1, round(d.control_period_s / dt)) for d in row] for row in draws])
        lat = np.array([[d.latency_steps(dt) for d in row] for row in draws])  # (k, 2, 3)
        self.l_act, self.l_br = lat[..., 0], lat[..., 2]
        self.l_ir = np.repeat(lat[..., 1:2], 4, axis=2)  # (k, 2, 4): per IR sensor
        # sample-and-hold IR (envelope extension): a reading's age is the delay plus the time since
        # the sensor's last sample, so it changes from update to update (set before each update)
        self.ir_delay = np.array([[d.ir_delay_s or 0.0 for d in row] for row in draws])
        self.ir_refresh = np.array([[d.ir_refresh_s if d.ir_delay_s is not None else 0.0 for d in row]
                                    for row in draws])
        self.ir_phase = np.array([[d.ir_phase_s for d in row] for row in draws])  # (k, 2, 4) s
        self.sample_hold = bool((self.ir_refresh > 0).any())
        # first-order wheel lag (envelope extension): per physics step, the decay of the gap to the
        # commanded set-point and the step's mean of it (both 0: no lag)
        taus = np.array([[d.actuation_time_constant_s for d in row] for row in draws])
        lag = taus > 0
        self.lag_decay = np.where(lag, np.exp(-dt / np.where(lag, taus, 1.0)), 0.0)
        self.lag_mean = np.where(lag, taus / dt * (1 - self.lag_decay), 0.0)
        self.lagged = bool(lag.any())
        # the wheels' acceleration limit (envelope extension): the most a wheel's speed may change
        # over one physics step (cm/s; inf: no limit)
        accels = np.array([[d.actuation_accel_cm_s2 for d in row] for row in draws], float)
        self.dv_max = accels * dt
        self.limited = bool(np.isfinite(accels).any())
        self.dt = dt
        n_phys = cfg.steps * cfg.substeps
        self.updates = n_phys // self.period + 1
        u = int(self.updates.max())
        self.max_range = np.array([[d.ir_max_range_cm for d in row] for row in draws])
        # a beam whose nearest surface is the other robot reads this times the response (extension)
        self.robot_factor = np.array([[d.ir_robot_factor for d in row] for row in draws])
        # ... or, when a role's envelope gives the other robot's own table (extension), reads from it
        # and 0 beyond its drawn range
        self.rresp_x, self.rresp_lo, self.rresp_hi, self.rresp_n = _tables(
            [env.robot_own[0] if env.robot_own is not None else () for env in envelopes])
        self.robot_range = np.array([[d.ir_robot_max_range_cm or 0.0 for d in row] for row in draws])
        self.dim_robots = bool((self.robot_factor != 1.0).any()) or bool((self.rresp_n > 0).any())
        # a wall's return falls with the angle of incidence (extension): cos ** this times the
        # response, and 0 below the response's estimate at the drawn range ("edge"); the signal
        # test takes the estimate as never rising with distance (`sim.envelope.signal_curve`)
        self.incidence = np.array([[d.ir_incidence_exponent for d in row] for row in draws])
        self.slanted = bool((self.incidence > 0).any())
        # the IR beam's half-angle (deg): the envelope's (extension) where it gives one, else the
        # contest set-up's cone; 0 puts every ray of the cone on the beam's axis
        self.beam_half_deg = np.array([[cfg.ir_cone_half_angle_deg if d.ir_beam_half_angle_deg is None
                                        else d.ir_beam_half_angle_deg for d in row] for row in draws])
        self.resp_est = np.zeros_like(self.resp_x)
        for ri, env in enumerate(envelopes):
            self.resp_est[ri, :len(env.ir_response)] = signal_curve(env.ir_response)
        self.edge = np.array([[float(np.interp(self.max_range[i, ri], self.resp_x[ri, :self.resp_n[ri]],
                                               self.resp_est[ri, :self.resp_n[ri]])) for ri in range(2)]
                              for i in range(k)])
        self.p_miss = np.array([[d.brush_p_miss for d in row] for row in draws])
        self.p_false = np.array([[d.brush_p_false for d in row] for row in draws])
        # drive set-points per command pair: (k, 2, 5 left codes, 5 right codes) forward m/s and yaw rate
        wheel = np.array([[[[d.wheel_speed_cm_s[w][COMMAND_WORDS[c]] for c in CODES] for w in ("left", "right")]
                           for d in row] for row in draws])  # (k, 2, 2, 5) cm/s
        vl, vr = wheel[:, :, 0, :, None], wheel[:, :, 1, None, :]
        self.fwd = (vl + vr) / 2 * CM
        self.turn = (vr - vl) / ch.WHEEL_BASE_CM
        self.noise_ir = np.zeros((k, 2, u, 4))
        self.noise_br = np.zeros((k, 2, u, 4))
        for i, s in enumerate(setups):
            for r in range(2):
                self.noise_ir[i, r, : len(s.noise_ir[r])] = s.noise_ir[r]
                self.noise_br[i, r, : len(s.noise_brush[r])] = s.noise_brush[r]
        # which update's IR uniform each sensor reads: -1 = its own update's; under sample-and-hold
        # the sample's number (mod the table), so a held reading keeps its noise (set by _ir_ages)
        self.noise_idx = np.full((k, 2, 4), -1, np.int64)
        # sensor geometry in the robot frame (cm, rad)
        self.pos = np.zeros((k, 2, 8, 3))
        self.yaw = np.zeros((k, 2, 8))
        self.present = np.zeros((k, 2, 8), bool)
        for i, pair in enumerate(phenos):
            for r, ph in enumerate(pair):
                for sensor in ph.sensors:
                    j = SENSOR_IDS.index(sensor.id)
                    self.pos[i, r, j] = sensor.position
                    self.yaw[i, r, j] = math.radians(sensor.yaw_deg)
                    self.present[i, r, j] = True
        self.ir_dist = np.full((k, 2, u, 4), np.inf)  # the beam distance each IR reading came from
        self.raw = np.zeros((k, 2, u, 9), np.int64)
        self.cmd = np.zeros((k, 2, u, 2), np.int64)
        self.done_updates = np.zeros((k, 2), np.int64)
        # all 2K networks in one batch: pred of contest i at i, prey at K + i
        ctrl = ControllerBatch([g[0].controller for g in genomes] + [g[1].controller for g in genomes],
                               semantics=cfg.semantics, ir=cfg.ir_mapping)
        self.nets, self.semantics, self.ir_mapping = ctrl.nets, ctrl.semantics, ctrl.ir
        self.k = k
        self.uniform_period = bool((self.period == self.period[0, 0]).all())
        self.time_physics_s = 0.0  # spent in MuJoCo stepping and ray casting (the benchmark reports them)
        self.time_rays_s = 0.0


def _segment_control(rob: _Robots, ids: np.ndarray, n0: int, n1: int, state: np.ndarray | None = None) -> np.ndarray:
    """ctrl (len(ids), n1 - n0, 6) for physics steps n0..n1-1: the commands in force at each step,
    through the wheels' first-order lag and acceleration limit when the envelope gives them
    (`state`, (K, 6): the lagged set-points after step n0 - 1, updated in place; zeros at the start)."""
    out = np.empty((len(ids), n1 - n0, 6))
    kernels.drive_setpoints(ids, n0, n1, rob.l_act, rob.period, rob.cmd, rob.fwd, rob.turn, CODES[0], STOP, out)
    if rob.lagged or rob.limited:
        if state is None:
            raise ValueError("a lagged drive needs its state")
        if rob.limited:
            kernels.limited_setpoints(ids, out, state, rob.lag_decay, rob.lag_mean, rob.dv_max,
                                      ch.WHEEL_BASE_CM / 2, CM)
        else:
            kernels.lag_setpoints(ids, out, state, rob.lag_decay, rob.lag_mean)
    return out


def _ir_ages(rob: _Robots, e: int, s: np.ndarray, r: np.ndarray) -> None:
    """Set the IR latency (steps) of robots (s, r) for their update at physics step e under
    sample-and-hold: delay + the time since the sensor's last sample that the delay lets show."""
    refresh = rob.ir_refresh[s, r][:, None]
    held = refresh[:, 0] > 0
    if not held.any():
        return
    s, r, refresh = s[held], r[held], refresh[held]
    t = e * rob.dt
    phase = rob.ir_phase[s, r]
    age = held_age(t, rob.ir_delay[s, r][:, None], refresh, phase)
    rob.l_ir[s, r] = np.rint(age / rob.dt).astype(np.int64)
    # the sample shown is number (t - age - phase) / refresh, >= -2 - delay / refresh; counted from
    # the first one, it picks the uniform (mod the table), so a held reading keeps its noise
    first = np.ceil(rob.ir_delay[s, r][:, None] / refresh) + 2
    j = np.rint((t - age - phase) / refresh + first).astype(np.int64)
    rob.noise_idx[s, r] = j % rob.noise_ir.shape[2]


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
        self.genomes = [(a, b) for a, b in pairs]
        self.phenos = [(body_of(a), body_of(b)) for a, b in pairs]
        self.setups = [prepare(cfg, envelopes, p, int(s), None if starts is None else starts[i])
                       for i, (p, s) in enumerate(zip(self.phenos, seeds))]
        hull = cfg.breakage == "off"
        slots = max(len(robot_geoms(role, p[i])) for p in self.phenos for i, role in enumerate(ROLES))
        obstacle_slots = max(len(s.arena.obstacles) for s in self.setups)
        # with hull collisions the physics model carries the parts as mass only and beams meet
        # them through compiled ray tests (`part_shapes`); breakage needs them as MuJoCo geoms
        self.split = hull
        self.xml = [contest_xml(s.arena, p[0], p[1], dataclasses.replace(cfg, drive_kv_turn=s.kv_turn), slots,
                                obstacle_slots, hull,
                                "inertial" if self.split else "geoms") for s, p in zip(self.setups, self.phenos)]
        if self.split:
            shapes = [[part_shapes(ph) for ph in pair] for pair in self.phenos]
            nb = max(len(sh[0]) for pair in shapes for sh in pair)
            self.part_boxes = np.zeros((len(pairs), 2, nb, 6))
            self.part_nboxes = np.zeros((len(pairs), 2), np.int64)
            self.part_cyl = np.array([[sh[2] for sh in pair] for pair in shapes])
            self.part_sph = np.array([[sh[3] for sh in pair] for pair in shapes])
            for i, pair in enumerate(shapes):
                for r, sh in enumerate(pair):
                    self.part_boxes[i, r, :len(sh[0])] = sh[0]
                    self.part_nboxes[i, r] = len(sh[0])
        self.models = [mujoco.MjModel.from_xml_string(x) for x in self.xml]
        m0 = self.models[0]
        self.batch = Batch(m0, len(self.models), nthread=nthread)
        self.batch.set_models(self.models)
        self.touch_adr = int(m0.sensor_adr[mujoco.mj_name2id(m0, mujoco.mjtObj.mjOBJ_SENSOR, "touch")])
        body = [mujoco.mj_name2id(m0, mujoco.mjtObj.mjOBJ_BODY, f"{role}_parts") for role in ROLES]
        self.body_ids = body
        self.rob = _Robots(self.phenos, self.setups, self.genomes, envelopes, cfg)
        self.breakage = cfg.breakage
        if self.breakage != "off":
            self.slots = slots
            self.break_adr = int(m0.sensor_adr[mujoco.mj_name2id(m0, mujoco.mjtObj.mjOBJ_SENSOR, "pred_box_hit")])
            self.broken: list[tuple[list[int], list[int]]] = [([], []) for _ in self.models]
            self.gone: list[tuple[set[str], set[str]]] = [(set(), set()) for _ in self.models]
        self.obstacles = obstacle_slots > 0
        self.arena_m = np.array([[s.arena.width_cm * CM, s.arena.height_cm * CM] for s in self.setups])
        self.wall_height_m = cfg.wall_height_cm * CM
        # a beam can meet the other robot only through its bounding circle and within the beam's length
        self.radius = np.array([[robot_radius_cm(p) + 0.5 for p in pair] for pair in self.phenos]) * CM
        # a batch whose every beam is its axis alone (ir.beam_half_angle_deg 0) casts the axis only:
        # the same distances (the nearest of rays that all lie on the axis) for a fifth of the IR rays
        rays = 1 if bool((self.rob.beam_half_deg == 0).all()) else cfg.ir_cone_rays
        n_ir = 4 * rays
        self.ray_len = np.empty((len(self.models), 2, n_ir + 4))
        self.ray_len[:, :, :n_ir] = (self.rob.max_range[:, :, None] + 1.0) * CM
        self.ray_len[:, :, n_ir:] = (ch.BRUSH_LENGTH_CM + 1.0) * CM
        self.groups = []  # what beams may hit: the static world, the predator's parts, the prey's parts
        for g in (STATIC_GROUP, PART_GROUP["pred"], PART_GROUP["prey"]):
            mask = np.zeros(6, np.uint8)
            mask[g] = 1
            self.groups.append(mask)
        self.offsets = beams.cone_offsets(cfg.ir_cone_half_angle_deg, rays)
        self._buf: list[np.ndarray] | None = None
        self._plan: tuple[np.ndarray, ...] | None = None
        self._due: tuple[int, np.ndarray, np.ndarray] | None = None
        self._no_robot: np.ndarray | None = None
        self.wall_geometry: tuple[np.ndarray, np.ndarray] = _NO_WALLS  # set by each _sense

    def place(self, poses: np.ndarray | None = None) -> np.ndarray:
        """Reset every contest to its start poses (or to `poses`, (k, 2, 3) m/rad); returns them."""
        if poses is None:
            poses = np.array([[[p.x_cm * CM, p.y_cm * CM, math.radians(p.yaw_deg)] for p in s.start]
                              for s in self.setups])
        self.batch.reset()
        self.batch.bind("qpos")[:] = poses.reshape(len(self.models), -1)
        self._beam_geometry()
        return poses

    def sense_at(self, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Place every contest's robots at `poses` ((k, 2, 3) m/rad) and return what each robot's beams
        meet, without latency: IR (k, 2, 4) and brush (k, 2, 4) distances in cm (inf = nothing)."""
        k, nr, d, _ = self._sense_placed(poses, False)
        ir = d[:, : 4 * nr].reshape(k, 2, 4, nr).min(-1)
        return ir, d[:, 4 * nr:].reshape(k, 2, 4)

    def sense_surfaces_at(self, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """As `sense_at`, plus per IR sensor whether its nearest ray meets the other robot
        ((k, 2, 4) bool), the surface `ir.robot_factor` applies to, and the cosine of that ray's
        angle of incidence where it meets an arena wall ((k, 2, 4); 1 elsewhere), which
        `ir.incidence_exponent` applies to."""
        k, nr, d, near = self._sense_placed(poses, True)
        wall_d, cos_walls = self.wall_geometry
        cone = d[:, : 4 * nr].reshape(k * 2, 4, nr)
        first = cone.argmin(-1)[..., None]  # the ray a reading comes from (ties: the first, as the kernel)

        def pick(a: np.ndarray) -> np.ndarray:
            return np.take_along_axis(a[:, : 4 * nr].reshape(k * 2, 4, nr), first, -1)[..., 0].reshape(k, 2, 4)

        at = cone.min(-1).reshape(k, 2, 4)
        wall = np.isclose(at, pick(wall_d), rtol=1e-6, atol=1e-6) & np.isfinite(at)
        return at, d[:, 4 * nr:].reshape(k, 2, 4), pick(near), np.where(wall, pick(cos_walls), 1.0)

    def _sense_placed(self, poses: np.ndarray, surfaces: bool) -> tuple[int, int, np.ndarray, np.ndarray]:
        """(contests, cone rays, every ray's distance, whether it met the other robot) with the
        robots placed at `poses`: step 0 of a history of one."""
        k = len(self.models)
        hist = np.ascontiguousarray(self.place(poses)[:, None])  # (k, 1, 2, 3)
        d, near = self._sense(0, np.repeat(np.arange(k), 2), np.tile(np.arange(2), k), hist, surfaces=surfaces)
        return k, len(self.offsets), d, near

    # --- sensing --------------------------------------------------------------------------------
    def _beam_geometry(self) -> None:
        """Per contest, the origin and direction of every ray in its robot's frame (m), in ray order:
        IR1..IR4 x cone rays, then Brush1..4, for the predator, then the same for the prey."""
        nr = len(self.offsets)
        k = len(self.models)
        rob = self.rob
        p = rob.pos * CM  # (k, 2, 8, 3)
        # each robot's cone (k, 2, nr, 2): the set-up's offsets scaled to its half-angle (exactly the
        # set-up's at a scale of 1), or a cone of 1 deg scaled where the set-up's has none
        base = self.cfg.ir_cone_half_angle_deg
        per = (self.offsets * (rob.beam_half_deg / base)[:, :, None, None] if base > 0
               else beams.cone_offsets(1.0, nr) * rob.beam_half_deg[:, :, None, None])
        ir_yaw = rob.yaw[..., :4, None] + per[:, :, None, :, 0]  # (k, 2, 4, nr)
        ir_pitch = np.broadcast_to(per[:, :, None, :, 1], ir_yaw.shape)
        ir_v = np.stack([np.cos(ir_pitch) * np.cos(ir_yaw), np.cos(ir_pitch) * np.sin(ir_yaw),
                         np.sin(ir_pitch)], -1).reshape(k, 2, 4 * nr, 3)
        br_v = np.stack([np.cos(rob.yaw[..., 4:]), np.sin(rob.yaw[..., 4:]), np.zeros((k, 2, 4))], -1)
        org = np.concatenate([np.repeat(p[:, :, :4], nr, axis=2), p[:, :, 4:]], 2)  # (k, 2, R, 3)
        vec = np.concatenate([ir_v, br_v], 2)
        self.ray_org = np.ascontiguousarray(org)
        self.ray_vec = np.ascontiguousarray(vec)
        self.rays_per_robot = 4 * nr + 4

    def _cast(self, s: np.ndarray, pnt: np.ndarray, vec: np.ndarray, group: np.ndarray) -> np.ndarray:
        """mj_ray for rays (n, R, 3) of contests s (one row per contest) against one geom group; m, -1 = miss."""
        t0 = time.perf_counter()
        n, r = pnt.shape[:2]
        core = getattr(self.batch, "_b", None)
        if core is None or not hasattr(core, "ray"):  # public API (slower: checks and copies)
            dist = self.batch.ray(pnt, vec, geomgroup=group, ids=s)[0]
        else:
            ids32 = s.astype(np.int32)
            dist = np.empty((n, r))
            geom = np.empty((n, r), np.int32)
            self.batch._check(ids32, core.ray(ids32, np.ascontiguousarray(pnt), np.ascontiguousarray(vec), group,
                                              True, np.full((n, r), -1, np.int32), dist, geom, None))
        self.rob.time_rays_s += time.perf_counter() - t0
        return dist

    def _sense(self, e: int, s: np.ndarray, r: np.ndarray, hist: np.ndarray,
               surfaces: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Beam distances (cm, inf = nothing) for robots (s[i], r[i]) at their update at step e, (m, R),
        and whether each ray's nearest surface is the other robot ((m, R) bool; all False unless
        `surfaces` or some robot's envelope dims robots, as nothing else needs it)."""
        rob = self.rob
        m, nrays = len(s), self.rays_per_robot
        if self._buf is None or self._buf[0].shape[0] < m:
            self._buf = [np.empty((max(m, 2 * len(self.models)), nrays, 3)) for _ in range(4)]
        p_world, v_world, p_other, v_other = (b[:m] for b in self._buf)
        dist = np.empty((m, nrays))  # cm
        cand = np.empty((m, nrays), np.bool_)
        cos_walls = np.empty((m, nrays))
        kernels.beams(e, s, r, hist, rob.l_ir, rob.l_br, self.ray_org, self.ray_vec, 4 * len(self.offsets),
                      self.arena_m, self.wall_height_m, self.radius, self.ray_len, 1 / CM, p_world, v_world, dist,
                      cos_walls, p_other, v_other, cand, self.split)
        # the arena walls alone, where a ray's angle of incidence is known (the incidence extension)
        self.wall_geometry = (dist.copy(), cos_walls) if rob.slanted or surfaces else _NO_WALLS
        if self.obstacles:  # walls and obstacles, from MuJoCo
            for role in (0, 1):  # one row per contest and call
                rows = np.flatnonzero(r == role)
                if rows.size:
                    d = self._cast(s[rows], p_world[rows], v_world[rows], self.groups[0])
                    dist[rows] = np.where(d < 0, np.inf, d / CM)
        walls = dist.copy() if surfaces or rob.dim_robots else None
        if self.split:  # the other robot's parts, in its own frame at the reading's step
            t0 = time.perf_counter()
            kernels.cast_parts(cand, s, r, p_other, v_other, self.part_boxes, self.part_nboxes, self.part_cyl,
                               self.part_sph, dist, 1 / CM)
            self.rob.time_rays_s += time.perf_counter() - t0
            return dist, self._nearer(dist, walls)
        # the other robot, cast in its present place, only along rays that may meet it
        rows, cols, valid, pnt, vec, info = self._plan_buffers(m, nrays)
        kernels.plan(cand, r, p_other, v_other, rows, cols, valid, pnt, vec, info)
        for role in (0, 1):
            n, w = int(info[role, 0]), int(info[role, 1])
            if n == 0:
                continue
            d2 = self._cast(s[rows[role, :n]], np.ascontiguousarray(pnt[role, :n, :w]),
                            np.ascontiguousarray(vec[role, :n, :w]), self.groups[2 - role])  # its parts
            kernels.unpack_min(dist, rows[role, :n], cols[role, :n, :w], valid[role, :n, :w], d2, 1 / CM)
        return dist, self._nearer(dist, walls)

    def _nearer(self, dist: np.ndarray, walls: np.ndarray | None) -> np.ndarray:
        """Rays the other robot ended before any wall or obstacle (all False without `walls`)."""
        if walls is None:
            buf = self._no_robot
            if buf is None or buf.shape[0] < dist.shape[0] or buf.shape[1] != dist.shape[1]:
                buf = self._no_robot = np.zeros((max(dist.shape[0], 2 * len(self.models)), dist.shape[1]), np.bool_)
            return buf[: dist.shape[0]]
        return dist < walls

    def _plan_buffers(self, m: int, nrays: int) -> tuple[np.ndarray, ...]:
        if self._plan is None or self._plan[0].shape[1] < m:
            size = max(m, 2 * len(self.models))
            self._plan = (np.empty((2, size), np.int64), np.empty((2, size, nrays), np.int64),
                          np.empty((2, size, nrays), np.bool_), np.empty((2, size, nrays, 3)),
                          np.empty((2, size, nrays, 3)), np.empty((2, 2), np.int64))
        return self._plan


    # --- main loop ------------------------------------------------------------------------------
    def run(self) -> list[ContestResult]:
        """Run every contest to its end (catch or last step)."""
        cfg = self.cfg
        k = len(self.models)
        n_phys = cfg.steps * cfg.substeps
        hist = np.zeros((k, n_phys + 1, 2, 3))
        hist[:, 0] = self.place()
        end = np.full(k, n_phys)  # last state index of each contest
        caught = np.zeros(k, bool)
        active = np.ones(k, bool)
        hall_window = max(1, round(cfg.hall_window_s / cfg.physics_dt_s))
        self._due = None
        drive = np.zeros((k, 6))  # the lagged drive set-points, robots at rest
        self._update(0, np.arange(k), hist, hall_window)
        cur = 0
        for e in [*self._event_steps(n_phys).tolist(), n_phys]:
            ids = np.flatnonzero(active)
            if e > cur:
                ctrl = _segment_control(self.rob, ids, cur, e, drive)
                qrec, srec = self._rollout(ids, e - cur, ctrl)
                if self.breakage != "off":
                    self._break(ids, srec)
                if kernels.absorb(ids, cur, qrec, srec, self.touch_adr, hist, end, caught, active):
                    ids = np.flatnonzero(active)
                cur = e
                if ids.size == 0 or e == n_phys:
                    break
            self._update(e, ids, hist, hall_window)
        self.end_step = end
        return [self._result(i, hist[i], int(end[i]), bool(caught[i])) for i in range(k)]

    def drive_log(self) -> np.ndarray:
        """What the drives were told at every physics step of the last run, (k, steps, 6) (from the command logs)."""
        n_phys = self.cfg.steps * self.cfg.substeps
        return _segment_control(self.rob, np.arange(len(self.models)), 0, n_phys, np.zeros((len(self.models), 6)))

    def _rollout(self, ids: np.ndarray, nstep: int, ctrl: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Open-loop physics steps of contests `ids`; qpos and sensordata after each step."""
        t0 = time.perf_counter()
        core = getattr(self.batch, "_b", None)
        if core is None or not hasattr(core, "rollout"):
            rec = self.batch.rollout(nstep, control=ctrl, record=("qpos", "sensordata"), ids=ids)
            q, sd = rec["qpos"], rec["sensordata"]
        else:
            m = self.models[0]
            ids32 = ids.astype(np.int32)
            q = np.empty((len(ids), nstep, m.nq))
            sd = np.empty((len(ids), nstep, m.nsensordata))
            self.batch._check(ids32, core.rollout(ids32, nstep, ctrl, int(mujoco.mjtState.mjSTATE_CTRL),
                                                  [("qpos", 0, q), ("sensordata", 0, sd)]))
        self.rob.time_physics_s += time.perf_counter() - t0
        return q, sd

    def _event_steps(self, n_phys: int) -> np.ndarray:
        steps = []
        rob = self.rob
        for i in range(len(self.models)):
            for r in range(2):
                steps.append(np.arange(rob.updates[i, r]) * rob.period[i, r])
        ev = np.unique(np.concatenate(steps))
        return ev[(ev > 0) & (ev < n_phys)]

    def _update(self, e: int, ids: np.ndarray, hist: np.ndarray, hall_window: int) -> None:
        """Controller updates due at step e: noise, Hall, networks, command log."""
        rob = self.rob
        if rob.uniform_period:  # every robot updates at every event: both robots of every running contest
            p = int(rob.period[0, 0])
            if e // p >= rob.updates[0, 0]:
                return
            if self._due is None or self._due[0] != len(ids):  # ids only ever shrink
                self._due = (len(ids), np.repeat(ids, 2), np.tile(np.arange(2), len(ids)))
            s, r = self._due[1], self._due[2]
            c = np.full(len(s), e // p)
        else:
            per = rob.period[ids]
            due = (e % per == 0) & (e // per < rob.updates[ids])
            j, r = np.nonzero(due)
            if j.size == 0:
                return
            s = ids[j]
            c = e // rob.period[s, r]
        if rob.sample_hold:
            _ir_ages(rob, e, s, r)
        dist, near = self._sense(e, s, r, hist)
        wall_d, cos_walls = self.wall_geometry
        n = rob.nets
        kernels.decide(e, s, r, c, dist, near, rob.robot_factor, len(self.offsets), ch.BRUSH_LENGTH_CM, rob.noise_ir,
                       rob.noise_idx, rob.noise_br, rob.resp_x, rob.resp_lo, rob.resp_hi, rob.resp_n, rob.max_range,
                       rob.rresp_x, rob.rresp_lo, rob.rresp_hi, rob.rresp_n, rob.robot_range, rob.present, rob.p_miss,
                       rob.p_false, hist, hall_window, self.cfg.hall_threshold_cm * CM,
                       rob.raw, rob.ir_dist, rob.done_updates, rob.k, n.w_in, n.thr, n.w_out, n.lower, n.upper,
                       n.h_mask, rob.semantics == "cpl", rob.ir_mapping == "three-level", IR_THREE_LEVEL_BANDS[0],
                       IR_THREE_LEVEL_BANDS[1], MUL, rob.cmd, rob.incidence, wall_d, cos_walls, rob.resp_est, rob.edge)

    # --- breakage --------------------------------------------------------------------------------
    def _break(self, ids: np.ndarray, srec: np.ndarray) -> None:
        """Bricks (and sensor bases) touched during the segment break off with everything built on them."""
        n, steps = srec.shape[:2]
        hits = srec[:, :, self.break_adr:self.break_adr + 2 * self.slots * BREAK_SENSOR_DIM]
        hits = hits.reshape(n, steps, 2, self.slots, BREAK_SENSOR_DIM)
        found = hits[..., 0] > 0
        if self.breakage == "force":
            found &= np.linalg.norm(hits[..., 1:4], axis=-1) > self.cfg.breakage_force_n
        touched = found.any(1)  # (n, 2, slots)
        if not touched.any():
            return
        changed = False
        for j, r, slot in zip(*np.nonzero(touched)):
            i = int(ids[j])
            changed |= self._break_part(i, int(r), slot_names(ROLES[r], self.phenos[i][r], self.slots)[slot])
        if changed:
            self.batch.set_models(self.models)

    def _break_part(self, i: int, r: int, geom: str) -> bool:
        """Remove a brick geom's subtree (or one sensor base) from contest i's robot r; True if anything went."""
        role, ph = ROLES[r], self.phenos[i][r]
        gone_bricks, gone_sensors = self.gone[i]
        prefix = f"{role}_brick"
        if geom.startswith(prefix):
            root = int(geom[len(prefix):])
            steps = {root}
            grew = True
            while grew:  # duplicates of broken bricks, and everything attached to them
                grew = False
                for b in ph.bricks:
                    if b.step not in steps and (b.duplicate_of in steps or b.parent_step in steps):
                        steps.add(b.step)
                        grew = True
            geoms = [f"{prefix}{b.step}" for b in ph.unique_bricks if b.step in steps]
            sensors = [sn for sn in ph.sensors if sn.host_step in steps]
        elif geom.endswith("_base"):
            sensors = [sn for sn in ph.sensors if f"{role}_{sn.id}_base" == geom]
            geoms, steps = [], set()
        else:
            return False  # the chassis does not break; pads never touch
        geoms += [f"{role}_{sn.id}_base" for sn in sensors]
        new = [g for g in geoms if g not in gone_bricks]
        if not new:
            return False
        m = self.models[i]
        for g in new:
            gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, g)
            m.geom_contype[gid] = 0
            m.geom_conaffinity[gid] = 0
            m.geom_group[gid] = PAD_GROUP  # beams no longer see it
            m.geom_rgba[gid, 3] = 0.0
            gone_bricks.add(g)
        for sn in sensors:
            self.rob.present[i, r, SENSOR_IDS.index(sn.id)] = False
            gone_sensors.add(sn.id)
        self.broken[i][r].extend(sorted(steps - set(self.broken[i][r])))
        return True

    # --- results --------------------------------------------------------------------------------
    def _check_inside(self, i: int, t: np.ndarray, poses: np.ndarray) -> None:
        """Refuse a contest in which a robot's origin left the arena (or became NaN).

        An origin lies inside its robot's body, so it can never reach a wall's inner face; one
        that does was thrown through it by an unstable contact, and its fitness would be scored
        from a path no robot can drive."""
        a = self.setups[i].arena
        xy = poses[..., :2]
        bad = ~np.isfinite(xy).all(-1) | (xy[..., 0] < 0) | (xy[..., 0] > a.width_cm) | (xy[..., 1] < 0) \
            | (xy[..., 1] > a.height_cm)
        if bad.any():
            k, r = (int(v[0]) for v in np.nonzero(bad))
            cfg = self.cfg
            raise ContestPhysicsError(
                f"contest seed {self.setups[i].seed}: robot {ROLES[r]} left the {a.width_cm:g} x {a.height_cm:g} cm "
                f"arena at {t[k]:.2f} s (x {xy[k, r, 0]:.1f}, y {xy[k, r, 1]:.1f} cm): the physics was unstable with "
                f"this [contest] set-up (wall_friction {cfg.wall_friction:g}, drive_kv_turn {cfg.drive_kv_turn}, "
                f"physics_dt_s {cfg.physics_dt_s:g})")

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
        self._check_inside(i, t, poses)
        catch = float(end * cfg.physics_dt_s) if caught else None
        fit = contest_fitness(t, poses[:, 0, :2], poses[:, 1, :2], catch, form=cfg.fitness_form)
        logs = []
        rob = self.rob
        for r in range(2):
            n = int(rob.done_updates[i, r])
            logs.append(RobotLog(role=ROLES[r], draw=self.setups[i].draws[r],
                                 update_t_s=np.arange(n) * rob.period[i, r] * cfg.physics_dt_s,
                                 raw=rob.raw[i, r, :n].copy(), commands=rob.cmd[i, r, :n].copy(),
                                 ir_distance_cm=rob.ir_dist[i, r, :n].copy(),
                                 broken_bricks=tuple(self.broken[i][r]) if self.breakage != "off" else ()))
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
