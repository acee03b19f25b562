"""The twin's world: robots driven live by their boards' motor words, sensed as a reality profile says.

Motion is the simulator's: a MuJoCo model of the arena and the robots' bodies on the engine's
drives (`sim.world.live`), so walls, obstacles and the other robot block and push as in a
simulated contest. The wheels follow each command after the profile's actuation dead time,
with an optional first-order lag (`actuation_time_constant_s`) and acceleration limit
(`actuation_accel_cm_s2`) on top of the drive servos; `unmodelled.wheel_slip` (a
fraction) makes each wheel lose a random part of its speed, redrawn every 0.5 s. IR readings
are sampled and held every `ir.refresh_s`, delivered after `ir.delay_s` (else every reading is
`ir.latency_s` old), drawn
inside the response band, 0 beyond the range; brushes touch by the wire's geometry, delivered
after their latency with misses and false contacts; the Hall sensor reads 1 when the robot
moved less than 1 cm in the last second (as in the simulator).
"""

from __future__ import annotations

import math
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bench.errors import BenchError
from bench.twin.timeline import PoseLog, command_at, delayed
from calibration.geometry import IR_CONE_HALF_ANGLE_DEG, beam_axis_hits, beam_distances, brush_touching
from calibration.recording import Obstacle, Recording, RobotSpec
from sim.chassis import BRUSH_LENGTH_CM
from sim.config import ContestConfig
from sim.envelope import Envelope, table_bounds, typed_timing, wall_incidence, wheel_step
from sim.genome.model import Genome
from sim.phenotype import phenotype
from sim.world.live import EngineSensing, TwinPhysics, bare_chassis

HALL_WINDOW_S = 1.0
HALL_THRESHOLD_CM = 1.0


@dataclass
class TwinRobot:
    spec: RobotSpec
    pose: np.ndarray  # x, y (cm), yaw (rad)
    motors: Callable[[], tuple[str, str]] | None = None  # the board's (left, right) motor words now
    genome: Genome | None = None  # its body for the physics and the engine's sensing (the bare chassis if None)


def reality_kv_turn(reality: Envelope, source: str = "reality") -> float:
    """The yaw-servo gain of a reality's engine world: `unmodelled.drive_kv_turn` (how a robot
    pressed against a wall turns, docs/simulator.md), else the simulator's default."""
    default = ContestConfig().drive_kv_turn
    v = reality.unmodelled.get("drive_kv_turn", default)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
        raise BenchError(f"{source}: field unmodelled.drive_kv_turn: {v!r}: must be a positive number")
    return float(v)


class TwinWorld(PoseLog):
    """Thread-safe: `step(t)` from the world thread, `readings(name)`/`poses()` from anywhere."""

    def __init__(
        self,
        reality: Envelope,
        robots: list[TwinRobot],
        arena_cm: tuple[float, float],
        obstacles: tuple[Obstacle, ...] = (),
        seed: int = 0,
    ):
        reality = typed_timing(reality)  # older profiles' unmodelled timing keys
        self.env = reality
        self.robots = {r.spec.name: r for r in robots}
        self.arena_cm = arena_cm
        self.obstacles = obstacles
        self.rng = np.random.default_rng(seed)
        self.lock = threading.Lock()
        self.scene = Recording(
            path=Path("."),
            kind="contest",
            protocol="twin",
            arena_cm=arena_cm,
            obstacles=obstacles,
            video=Path("video.mp4"),
            K=np.eye(3),
            dist=np.zeros(5),
            dictionary="DICT_4X4_50",
            arena_markers=(),
            robots={r.spec.name: r.spec for r in robots},
            frame_index=np.zeros(0, np.int64),
            frame_t=np.zeros(0),
            telemetry={},
        )
        sim_obstacles = list(obstacles)
        self.physics = TwinPhysics(
            arena_cm,
            sim_obstacles,
            [(r.spec.name, bare_chassis() if r.genome is None else phenotype(r.genome), tuple(r.spec.footprint_cm))
             for r in robots],
            ContestConfig(drive_kv_turn=reality_kv_turn(reality)),
        )
        # a predator and a prey with genomes are sensed by the engine's own beams; other line-ups
        # (one robot, bare chassis) by the beams against the robots' outlines
        by_species = {r.genome.species: (r.spec.name, r.genome) for r in robots if r.genome is not None}
        self.engine: EngineSensing | None = None
        self.role_of: dict[str, str] = {}
        if len(robots) == 2 and set(by_species) == {"predator", "prey"}:
            pred, prey = by_species["predator"], by_species["prey"]
            self.engine = EngineSensing(arena_cm, sim_obstacles, {"pred": pred[1], "prey": prey[1]}, reality)
            self.role_of = {pred[0]: "pred", prey[0]: "prey"}
        for r in robots:
            self.physics.place(r.spec.name, r.pose)
        self.ir_delay, self.refresh = reality.ir_timing()
        self.tau = reality.lag_s
        self.accel = reality.accel_cm_s2  # the wheels' acceleration limit (inf: none)
        self.slip = float(reality.unmodelled.get("wheel_slip", 0.0))  # up to this fraction of speed lost
        self.slip_now = {n: [0.0, 0.0] for n in self.robots}
        self.slip_next = {n: 0.0 for n in self.robots}
        self.t: float | None = None
        self.cmd_hist: dict[str, deque[tuple[float, str, str]]] = {n: deque(maxlen=4000) for n in self.robots}
        self.pose_hist: dict[str, deque[tuple[float, np.ndarray]]] = {n: deque(maxlen=4000) for n in self.robots}
        self.wheel = {n: [0.0, 0.0] for n in self.robots}
        self.ir_phase = {n: self.rng.uniform(0, max(self.refresh, 1e-3), 4) for n in self.robots}
        self.ir_samples: dict[str, deque[tuple[float, np.ndarray]]] = {n: deque(maxlen=400) for n in self.robots}
        self.ir_next = {n: np.zeros(4) for n in self.robots}
        self.ir_held = {n: np.zeros(4, np.int64) for n in self.robots}
        self.brush_hist: dict[str, deque[tuple[float, np.ndarray]]] = {n: deque(maxlen=400) for n in self.robots}
        self.latest = {n: ((0, 0, 0, 0), (0, 0, 0, 0), 0) for n in self.robots}

    # --- placing ------------------------------------------------------------------------------------
    def place(self, poses: dict[str, tuple[float, float, float]]) -> None:
        """Put robots at (x, y, yaw_deg) — what a person does between trials."""
        with self.lock:
            for n, (x, y, yaw) in poses.items():
                self.robots[n].pose = np.array([x, y, math.radians(yaw)])
                self.physics.place(n, self.robots[n].pose)
                self.pose_hist[n].clear()
                self.wheel[n] = [0.0, 0.0]

    # --- stepping -----------------------------------------------------------------------------------
    def _command(self, name: str, t: float) -> tuple[str, str]:
        return command_at(self.cmd_hist[name], t - self.env.actuation_latency_s.estimate)

    def step(self, t: float) -> None:
        """Advance the world to time t (s, monotonic clock)."""
        with self.lock:
            if self.t is None:
                self.t = t
                for n in self.robots:  # every sensor starts its refresh cycle at its own phase
                    self.ir_next[n] = t + self.ir_phase[n]
            dt = t - self.t
            self.t = t
            # the physics runs up to now on the set-points chosen at the last step, then takes new ones
            self.physics.advance(t)
            for name, r in self.robots.items():
                r.pose = self.physics.pose(name, t)
                self.pose_hist[name].append((t, r.pose.copy()))
            for name, r in self.robots.items():
                words = r.motors() if r.motors is not None else ("stop", "stop")
                hist = self.cmd_hist[name]
                if not hist or hist[-1][1:] != tuple(words):
                    hist.append((t, words[0], words[1]))
                cl, cr = self._command(name, t)
                if self.slip > 0 and t >= self.slip_next[name]:  # slip changes with the floor, every 0.5 s
                    self.slip_now[name] = [float(v) for v in self.rng.uniform(0, self.slip, 2)]
                    self.slip_next[name] = t + 0.5
                sl, sr = self.slip_now[name]
                target = (
                    self.env.speed("left", cl) * (1 - sl),
                    self.env.speed("right", cr) * (1 - sr),
                )
                wv = self.wheel[name]
                wv[0] = wheel_step(wv[0], target[0], dt, self.tau, self.accel)
                wv[1] = wheel_step(wv[1], target[1], dt, self.tau, self.accel)
                self.physics.drive(name, (wv[0] + wv[1]) / 2, (wv[1] - wv[0]) / r.spec.wheel_base_cm)
            self._sense(t)

    def _sense(self, t: float) -> None:
        env = self.env
        poses = {n: r.pose[None, :] for n, r in self.robots.items()}
        engine_ir: dict[str, np.ndarray] = {}
        engine_brush: dict[str, np.ndarray] = {}
        engine_robot: dict[str, np.ndarray] = {}
        engine_cos: dict[str, np.ndarray] = {}
        slant = 0.0 if env.ir_incidence_exponent is None else env.ir_incidence_exponent.estimate
        factor = 1.0 if env.ir_robot_factor is None else env.ir_robot_factor.estimate
        robots_differ = factor != 1.0 or env.robot_table
        # the beam's half-angle: the profile's own (ir.beam_half_angle_deg, 0 the axis alone) or the simulator's cone
        beam_half = (IR_CONE_HALF_ANGLE_DEG if env.ir_beam_half_angle_deg is None
                     else env.ir_beam_half_angle_deg.estimate)
        if self.engine is not None:
            ir_d, br_d, near, cos_w = self.engine.surfaces({role: self.robots[n].pose
                                                            for n, role in self.role_of.items()})
            engine_ir = {n: ir_d[role] for n, role in self.role_of.items()}
            engine_cos = {n: cos_w[role] for n, role in self.role_of.items()}
            engine_brush = {n: br_d[role] for n, role in self.role_of.items()}
            engine_robot = {n: near[role] for n, role in self.role_of.items()}
        for name, r in self.robots.items():
            # IR: each sensor samples the world on its own refresh schedule; a sample shows after the latency
            due = [s for s in r.spec.sensors_of("ir") if t >= self.ir_next[name][s.channel]]
            if due:
                vals = self.ir_held[name].copy()
                fresh = np.full(4, -1, np.int64)
                for s in due:
                    cos_i = 1.0  # of a wall's angle of incidence, where the profile's return depends on it
                    if name in engine_ir:
                        d = float(engine_ir[name][s.channel])
                        robot = bool(engine_robot[name][s.channel])
                        cos_i = float(engine_cos[name][s.channel])
                    else:
                        d = float(beam_distances(self.scene, name, s, poses, beam_half)[0])
                        if robots_differ or slant > 0:
                            _, axis_cos, axis_robot = beam_axis_hits(self.scene, name, s, poses)
                            robot = robots_differ and bool(axis_robot[0])
                            cos_i = 1.0 if bool(axis_robot[0]) else float(axis_cos[0])
                        else:
                            robot = False
                    # the other robot read from its own table and range when the profile gives them
                    own = env.robot_own if robot else None
                    reach = own[1].estimate if own is not None else env.ir_max_range_cm.estimate
                    factor_i, seen = ((1.0, True) if robot or not math.isfinite(d)
                                      else wall_incidence(env.ir_response, d, cos_i, slant, reach))
                    if not math.isfinite(d) or d > reach or not seen:
                        fresh[s.channel] = 0
                    else:
                        lo, hi = table_bounds(own[0] if own is not None else env.ir_response, np.array([d]))
                        scale = factor if robot and own is None else factor_i
                        v = (lo[0] + self.rng.random() * (hi[0] - lo[0])) * scale
                        fresh[s.channel] = int(np.clip(np.rint(v), 0, 255))
                    nxt = self.ir_next[name][s.channel] + self.refresh  # keep the sensor's own phase
                    self.ir_next[name][s.channel] = nxt if nxt > t else t + self.refresh
                vals = np.where(fresh >= 0, fresh, vals)
                self.ir_held[name] = vals  # the sensors' held values, newest sample
                self.ir_samples[name].append((t, vals))
            ir = delayed(self.ir_samples[name], t - self.ir_delay, np.zeros(4, np.int64))
            touch = np.zeros(4, np.int64)
            for s in r.spec.sensors_of("brush"):
                if name in engine_brush:
                    touch[s.channel] = int(engine_brush[name][s.channel] <= BRUSH_LENGTH_CM)
                else:
                    touch[s.channel] = int(brush_touching(self.scene, name, s, poses)[0])
            self.brush_hist[name].append((t, touch))
            raw_touch = delayed(self.brush_hist[name], t - env.brush_latency_s.estimate, np.zeros(4, np.int64))
            u = self.rng.random(4)
            brush = np.where(raw_touch > 0, u >= env.brush_p_miss.estimate, u < env.brush_p_false.estimate).astype(int)
            mounted = {m.channel for m in r.spec.sensors_of("brush")}
            for ch in range(4):  # unmounted switches read open
                if ch not in mounted:
                    brush[ch] = 0
            old = self.pose_hist[name][0] if self.pose_hist[name] else (t, r.pose)
            ref = r.pose
            for ht, p in self.pose_hist[name]:
                if ht >= t - HALL_WINDOW_S:
                    ref = p
                    break
            hall = int(t - old[0] >= HALL_WINDOW_S and math.hypot(*(r.pose[:2] - ref[:2])) < HALL_THRESHOLD_CM)
            self.latest[name] = (tuple(int(v) for v in ir), tuple(int(v) for v in brush), hall)  # type: ignore[assignment]
