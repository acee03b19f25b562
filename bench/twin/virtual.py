"""A contest on the independent world in virtual time: no camera, no tracking, no wall clock.

The twin runs the independent world (`bench.twin.independent`) in real time, its boards on
pseudo-terminals, and a trial is scored from the camera's video. One trial is one draw of that
world's noise, so twelve of them cannot tell one of its effects from chance. Here the same world
runs on a virtual clock: each robot's program runs on the board emulator's own
`firmware_cpl.board.Board` (compiled from its genome, uploaded, run, and polled every virtual
millisecond, its sensors the world's readings), and the world steps at the twin's 100 Hz. The
robots stand still at their starts for `STILL_S` before the programs run, as a placed robot does
on the bench (so the Hall reads 1 at the start), and the world (with its batteries) may be given
an age, as a twin that has run a set's earlier trials has.

A catch is what the bench scores as one (`bench.score`): the catch shapes within `TOUCH_CM`,
tested every 20 ms, here on the world's own poses instead of tracked ones. Fitness is
`sim.fitness.contest_fitness` on the control-step grid, as a scored trial's.

Left out of the bench: the camera and tracking, the serial links and the host's timing (the two
boards start together). `benchmarks/virtual_time.py` runs a demo run's champions this way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from bench.errors import BenchError
from sim.envelope import COMMANDS, Envelope

WORLD_HZ = 100  # the twin's world loop (bench.twin.run.WORLD_HZ)
POLL_MS = 1  # the boards are polled this often (virtual ms)
CATCH_EVERY = 2  # world steps between catch tests (20 ms, bench.score.CATCH_CHECK_S)
STILL_S = 2.0  # the robots stand still this long before the programs run (a trial's placing)
ROBOTS = ("pred", "prey")


@dataclass(frozen=True)
class VirtualContest:
    caught: bool
    catch_time_s: float | None
    predator: float  # fitness
    prey: float
    t_s: np.ndarray  # the control-step grid (s), ending at the catch if any
    poses: np.ndarray  # (len(t_s), 2, 3): x, y (cm), yaw (rad) of pred and prey
    trace: dict[str, np.ndarray] | None = None  # with trace=True: every world step's `t` (s), `poses`
    # (n, 2, 3) and `motors` (n, 2, 2): each robot's (left, right) command in effect, as indices
    # into sim.envelope.COMMANDS


def virtual_contest(reality: Envelope, genomes: dict[str, Any], starts: dict[str, tuple[float, float, float]], *,
                    seed: int = 0, duration_s: float = 60.0, age_s: float = 0.0,
                    arena_cm: tuple[float, float] = (325.0, 280.0), trace: bool = False) -> VirtualContest:
    """One contest of `genomes` (pred, prey) from `starts` (x, y cm, yaw deg) on the independent
    world of `reality`, its programs starting `age_s` after the world began; with `trace`, the
    world's every step too (`VirtualContest.trace`)."""
    from bench.lab import LabRobot, robot_spec
    from bench.score import TOUCH_CM, _shapes_gap, catch_shapes
    from bench.twin.independent import IndependentRobot, IndependentWorld
    from bench.twin.run import TwinSensors
    from firmware_cpl import protocol as p
    from firmware_cpl.board import Board
    from firmware_cpl.compiler import compile_genome
    from sim.config import ContestConfig
    from sim.fitness import contest_fitness

    specs = {n: robot_spec(n, LabRobot(marker_id=10 + k), genomes[n]) for k, n in enumerate(ROBOTS)}
    robots = [IndependentRobot(specs[n], np.array([starts[n][0], starts[n][1], math.radians(starts[n][2])]))
              for n in ROBOTS]
    world = IndependentWorld(reality, robots, arena_cm, seed=seed)
    clock = [-STILL_S]
    cfg = ContestConfig()

    def send(name: str, req: Any) -> None:
        """One request line to the board, as a host sends it; anything but OK is an error."""
        (line,) = boards[name].receive(p.format_request(req))
        ans = p.parse_board(p.unframe(line))
        if not isinstance(ans, p.Ok):
            raise BenchError(f"robot {name}: the board answered {type(req).__name__.upper()} with {ans}")

    boards = {}
    for n in ROBOTS:
        boards[n] = b = Board(board_id=f"virtual-{n}", sensors=TwinSensors(world, n), clock=lambda: clock[0])
        text = compile_genome(genomes[n]).encode("utf-8")
        send(n, p.Begin(len(text), p.crc32(text)))
        for off in range(0, len(text), p.MAX_DATA):
            send(n, p.Data(off, text[off:off + p.MAX_DATA]))
        send(n, p.Commit())
        world.robots[n].motors = lambda b=b: b.motors
    shapes = {n: catch_shapes(genomes[n], "sim") for n in ROBOTS}
    reach = sum(float(np.hypot(*shapes[n][0].T).max()) for n in ROBOTS) + TOUCH_CM
    step_s = cfg.step_s
    per = 1000 // WORLD_HZ
    world.step(-STILL_S)
    world.t0 = -age_s  # the world (and its batteries) began this long before the programs
    for k in range(1, int(round(STILL_S * WORLD_HZ)) + 1):
        world.step(-STILL_S + k / WORLD_HZ)
    clock[0] = 0.0
    for n in ROBOTS:
        send(n, p.Run())
    t_log = [0.0]
    poses = [np.stack([world.robots[n].pose.copy() for n in ROBOTS])]
    code = {w: i for i, w in enumerate(COMMANDS)}
    tr_t: list[float] = []
    tr_pose: list[np.ndarray] = []
    tr_motors: list[list[list[int]]] = []
    catch = None
    for k in range(1, int(round(duration_s * WORLD_HZ)) + 1):
        for ms in range(POLL_MS, per + 1, POLL_MS):
            clock[0] = ((k - 1) * per + ms) / 1000.0
            for b in boards.values():
                b.poll()
        t = k / WORLD_HZ
        world.step(t)
        if trace:
            tr_t.append(t)
            tr_pose.append(np.stack([world.robots[n].pose.copy() for n in ROBOTS]))
            tr_motors.append([[code[w] for w in boards[n].motors] for n in ROBOTS])
        a, c = world.robots["pred"].pose, world.robots["prey"].pose
        near = k % CATCH_EVERY == 0 and math.hypot(a[0] - c[0], a[1] - c[1]) <= reach
        if near and _shapes_gap(a, shapes["pred"], c, shapes["prey"]) <= TOUCH_CM:
            catch = round(t, 6)
        if abs(t / step_s - round(t / step_s)) < 1e-9 or catch is not None:
            t_log.append(round(t, 6))
            poses.append(np.stack([world.robots[n].pose.copy() for n in ROBOTS]))
        if catch is not None:
            break
    xy = np.array(poses)
    fit = contest_fitness(np.array(t_log), xy[:, 0, :2], xy[:, 1, :2], catch, form=cfg.fitness_form)
    traced = None
    if trace:
        traced = {"t": np.array(tr_t), "poses": np.array(tr_pose).reshape(-1, 2, 3),
                  "motors": np.array(tr_motors, int).reshape(-1, 2, 2)}
    return VirtualContest(catch is not None, catch, fit.predator, fit.prey, np.array(t_log), xy, traced)
