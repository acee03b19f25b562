"""Open-loop command trains: the engine's motion against the independent world's, same commands.

    .venv/bin/python benchmarks/pulse_kinematics.py [--seconds 3] [--accel 150]

Evolved controllers steer by switching their motors every control step, so a ramp's ends are
where the models' motion is made. One robot (the standard predator's body) is driven by a
scripted train of motor words, changing every 100 ms control step, from rest in the middle of a
large empty arena:
- in the independent world (`bench.twin.independent`: the thesis-like profile's speeds, its own
  acceleration ramp at 2 ms sub-steps, no slip, castor or droop), stepped at the twin's 100 Hz;
- in the simulator's engine (`sim.world.engine`) with the same speeds, dead time and
  acceleration limit as an envelope, at its 20 ms physics step and at 10 ms; the networks'
  choices are replaced by the script after every update.
Printed per train: the heading turned and the distance from the start after SECONDS in both,
and the engine's heading over the world's (1: the same). For the triangle pulses (a wheel
ramps for 100 ms and back, never reaching its speed) the closed-form turn is printed too:
(A t^2) per wheel and pulse over the wheel base. Last line: one JSON object with the rows.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench.errors import CliError  # noqa: E402

FF, SF, S, SR = "fastforward", "slowforward", "stop", "slowreverse"
CODE = {"fastforward": 2, "slowforward": 1, "stop": 0, "slowreverse": -1, "fastreverse": -2}
START = (200.0, 190.0, 0.0)
ARENA = (425.0, 380.0)


def trains(n: int) -> dict[str, list[tuple[str, str]]]:
    """Scripts of (left, right) words, one a control step."""
    return {
        "spin pulses (ff/sr, stop)": [((FF, SR) if c % 2 == 0 else (S, S)) for c in range(n)],
        "right pulses (ff, ff/stop)": [(FF, FF if c % 2 == 0 else S) for c in range(n)],
        "right pulses (ff, ff/sr)": [(FF, FF if c % 2 == 0 else SR) for c in range(n)],
        "speed pulses (ff/stop both)": [((FF, FF) if c % 2 == 0 else (S, S)) for c in range(n)],
        "one stop in five (right)": [(FF, S if c % 5 == 0 else FF) for c in range(n)],
        "run 1 s, stop (both)": [((FF, FF) if c < 10 else (S, S)) for c in range(n)],
    }


def world_path(reality: Any, genome: Any, script: list[tuple[str, str]], seconds: float,
               accel: float, start: tuple[float, float, float] = START) -> np.ndarray:
    from bench.lab import LabRobot, robot_spec
    from bench.twin.independent import IndependentPhysics, IndependentRobot, IndependentWorld

    clock = [0.0]

    def motors() -> tuple[str, str]:
        c = int(math.floor(clock[0] / 0.1 + 1e-6))
        return script[c] if 0 <= c < len(script) else (S, S)

    robot = IndependentRobot(robot_spec("pred", LabRobot(marker_id=10), genome),
                             np.array([start[0], start[1], math.radians(start[2])]), motors=motors)
    phys = IndependentPhysics(accel_cm_s2=accel, droop_per_min=0.0, slip=0.0, castor_deg_s_per_cm_s=0.0)
    world = IndependentWorld(reality, [robot], ARENA, physics=phys)
    poses = []
    for k in range(int(round(seconds * 100)) + 1):
        clock[0] = k / 100
        world.step(clock[0])
        poses.append(world.robots["pred"].pose.copy())
    out = np.array(poses)[::10]  # the control-step grid
    out[:, 2] = np.degrees(np.unwrap(out[:, 2]))
    return out


def engine_path(env: Any, genomes: tuple[Any, Any], script: list[tuple[str, str]], seconds: float,
                dt: float, start: tuple[float, float, float] = START, **config: Any) -> np.ndarray:
    from sim.config import ContestConfig
    from sim.contest import Pose
    from sim.world.engine import ContestBatch

    class Scripted(ContestBatch):
        """The predator's commands from the script, the prey's stop, after each controller update."""

        def _update(self, e: int, ids: np.ndarray, hist: np.ndarray, hall_window: int) -> None:
            super()._update(e, ids, hist, hall_window)
            c = e // int(self.rob.period[0, 0])
            if c < self.rob.cmd.shape[2]:
                left, right = script[c] if c < len(script) else (S, S)
                self.rob.cmd[0, 0, c] = (CODE[left], CODE[right])
                self.rob.cmd[0, 1, c] = (0, 0)

    cfg = ContestConfig(steps=int(round(seconds / 0.1)), physics_dt_s=dt, arena_width_cm=(ARENA[0], ARENA[0]),
                        arena_height_cm=(ARENA[1], ARENA[1]), **config)
    poses = (Pose(x_cm=start[0], y_cm=start[1], yaw_deg=start[2]), Pose(x_cm=40.0, y_cm=40.0, yaw_deg=0.0))
    res = Scripted([genomes], cfg, (env, env), [0], starts=[poses]).run()[0]
    out = res.poses[:, 0].copy()
    out[:, 2] = np.degrees(np.unwrap(np.radians(out[:, 2])))
    return out


def _triangle(s: float, accel: float) -> float:
    """Travel (cm) by s seconds into a pulse that ramps at `accel` for 100 ms and back to rest."""
    if s <= 0:
        return 0.0
    if s <= 0.1:
        return accel * s * s / 2
    s = min(s, 0.2)
    return accel * 0.01 / 2 + accel * (0.2 * (s - 0.1) - (s * s - 0.01) / 2)


def thesis_like_pair(accel: float) -> tuple[Any, Any, tuple[Any, Any]]:
    """The thesis-like reality profile, the same numbers as an envelope (its lag replaced by an
    acceleration limit of `accel`, as the independent world ramps) and the standard genomes."""
    import dataclasses

    from bench.realities import read_reality, reality_path
    from sim.envelope import Interval, read_envelope
    from sim.genome.xmlio import read_genome

    reality = read_reality("thesis-like")
    doc = json.loads(reality_path("thesis-like").read_text(encoding="utf-8"))
    doc.pop("actuation_time_constant_s", None)  # the independent world ramps; it has no lag
    tmp = Path(__file__).resolve().parent / f".open-loop-envelope-{os.getpid()}.json"
    try:
        tmp.write_text(json.dumps(doc), encoding="utf-8")
        env = dataclasses.replace(read_envelope(tmp), actuation_accel_cm_s2=Interval.fixed(accel))
    finally:
        tmp.unlink(missing_ok=True)
    data = ROOT / "tests" / "data"
    return reality, env, (read_genome(data / "standard-predator-20.xml"), read_genome(data / "standard-prey-20.xml"))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--accel", type=float, default=150.0, help="the wheels' acceleration limit, cm/s^2")
    args = ap.parse_args()
    if not 0.5 <= args.seconds <= 20 or not 10 <= args.accel <= 5000:
        raise CliError("--seconds must lie within [0.5, 20] and --accel within [10, 5000]")
    reality, env, genomes = thesis_like_pair(args.accel)
    base = 11.0  # the chassis's wheel base (cm), as both worlds drive it
    rows = []
    print(f"{'train':30s} {'world turn':>10s} {'engine 20ms':>11s} {'ratio':>6s} {'engine 10ms':>11s} {'ratio':>6s} "
          f"{'closed form':>11s}   distance world / 20 ms / 10 ms (cm)")
    n = int(round(args.seconds / 0.1)) + 2
    for name, script in trains(n).items():
        w = world_path(reality, genomes[0], script, args.seconds, args.accel)
        e = {dt: engine_path(env, genomes, script, args.seconds, dt) for dt in (0.02, 0.01)}
        turn = {k: float(p[-1, 2] - p[0, 2]) for k, p in (("world", w), *e.items())}
        dist = {k: float(np.hypot(*(p[-1, :2] - p[0, :2]))) for k, p in (("world", w), *e.items())}
        closed = None
        peak = args.accel * 0.1
        if name.startswith("spin pulses") and min(abs(env.speed("left", FF)), abs(env.speed("right", SR))) >= peak:
            # both wheels ramp 100 ms at A and back, never reaching their speeds: the travel of
            # each by the end, pulse by pulse (the last may be under way), over the wheel base
            into = args.seconds - (0.1 * np.arange(0, n, 2) + env.actuation_latency_s.estimate)
            closed = -math.degrees(2 * float(sum(_triangle(s, args.accel) for s in into)) / base)
        ratio = {dt: (turn[dt] / turn["world"] if abs(turn["world"]) > 1e-6 else math.nan) for dt in e}
        rows.append({"train": name, "turn_deg": {"world": round(turn["world"], 3), "engine_20ms": round(turn[0.02], 3),
                                                 "engine_10ms": round(turn[0.01], 3)},
                     "ratio": {"20ms": round(ratio[0.02], 4), "10ms": round(ratio[0.01], 4)},
                     "closed_form_deg": None if closed is None else round(closed, 3),
                     "distance_cm": {k if isinstance(k, str) else f"engine_{int(k * 1000)}ms": round(v, 3)
                                     for k, v in dist.items()}})
        print(f"{name:30s} {turn['world']:10.2f} {turn[0.02]:11.2f} {ratio[0.02]:6.3f} {turn[0.01]:11.2f} "
              f"{ratio[0.01]:6.3f} {'' if closed is None else f'{closed:11.2f}':>11s}   "
              f"{dist['world']:.2f} / {dist[0.02]:.2f} / {dist[0.01]:.2f}")
    print(json.dumps({"seconds": args.seconds, "accel_cm_s2": args.accel, "rows": rows}))
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except CliError as exc:
        print(f"pulse_kinematics: {exc}", file=sys.stderr)
        sys.exit(2)
