"""Calibration protocols: the command schedules robots run so that the fits have what they need.

A schedule is a list of (duration_s, left_command, right_command). The bench compiles one to
a CPL program (`gapbench trial --script NAME`); the synthetic recording writer drives its
robots with the same schedules.
"""

from __future__ import annotations

Schedule = list[tuple[float, str, str]]

FF, SF, ST, SR, FR = "fastforward", "slowforward", "stop", "slowreverse", "fastreverse"


def motor_steps() -> Schedule:
    """Every command on each wheel in steady segments: straight runs out and back, spins both
    ways, arcs; each moving segment is followed by a stop so speed changes are sharp steps.
    Start anywhere with about 80 cm free all round."""
    s: Schedule = [(1.0, ST, ST)]
    for out, back in ((FF, FR), (SF, SR)):
        s += [(2.0, out, out), (1.0, ST, ST), (2.0, back, back), (1.0, ST, ST)]
    for a, b in ((FF, FR), (FR, FF), (SF, SR), (SR, SF)):
        s += [(1.5, a, b), (1.0, ST, ST)]
    for a, b in ((FF, SF), (FR, SR), (SF, FF), (SR, FR), (FF, ST), (FR, ST), (ST, SF), (ST, SR)):
        s += [(1.5, a, b), (1.0, ST, ST)]
    return s


def ir_approach() -> Schedule:
    """Drive slowly at a wall and back (place the robot about 150 cm from a wall, facing it),
    then spin both ways so every sensor sweeps the walls."""
    return [
        (1.0, ST, ST),
        (6.0, SF, SF),
        (1.0, ST, ST),
        (6.0, SR, SR),
        (1.0, ST, ST),
        (3.0, SF, SR),
        (1.0, ST, ST),
        (3.0, SR, SF),
        (1.0, ST, ST),
    ]


def bump() -> Schedule:
    """Touch a wall with the brushes and back off, twice, with a turn in between (place the robot
    about 60 cm from a wall, facing it)."""
    return [
        (1.0, ST, ST),
        (4.0, SF, SF),
        (1.0, ST, ST),
        (1.5, SR, SR),
        (1.0, ST, ST),
        (0.4, SF, SR),
        (1.0, ST, ST),
        (3.0, SF, SF),
        (1.0, ST, ST),
        (2.5, SR, SR),
        (1.0, ST, ST),
    ]


PROTOCOLS = {"motor-steps": motor_steps, "ir-approach": ir_approach, "bump": bump}

# Where a lab places the robot for each protocol: distance (cm) of the robot's origin from the
# wall it faces (None: anywhere with room all round).
PLACEMENT_CM = {"motor-steps": None, "ir-approach": 150.0, "bump": 60.0}


def duration(schedule: Schedule) -> float:
    return sum(d for d, _, _ in schedule)


def command_at(schedule: Schedule, t: float) -> tuple[str, str]:
    """The (left, right) command active at time t (s) from the schedule's start; stop outside it."""
    if t < 0:
        return ST, ST
    acc = 0.0
    for d, left, right in schedule:
        acc += d
        if t < acc:
            return left, right
    return ST, ST
