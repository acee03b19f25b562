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


ROBOT_GAP_CM = 55.0  # ir-robot: the two robots' origins this far apart, facing each other
TURN_STEPS = 10  # ir-robot: steps per turn
TURN_STEP_S = 0.2  # ... each this long at slowforward / slowreverse (about 40 degrees on the thesis's wheels)
TURN_PAUSE_S = 0.6  # ... then a standstill longer than the IR's delay plus its refresh


def ir_robot() -> Schedule:
    """The other robot seen by every sensor: both robots turn on the spot in short steps, each
    followed by a standstill, a whole turn one way and then one the other way (place the two
    robots facing each other with their origins ROBOT_GAP_CM apart, 60 cm or more clear of the
    walls). The readings of the other robot at rest, against the walls' response from
    `ir-approach`, give its reflectance (the envelope's `ir.robot_factor`), which robots built of
    other materials than the arena's walls need; a turning robot sweeps a circle of about 17 cm
    radius on the thesis's chassis, so at that gap neither touches the other."""
    s: Schedule = [(1.0, ST, ST)]
    for a, b in ((SF, SR), (SR, SF)):
        for _ in range(TURN_STEPS):
            s += [(TURN_STEP_S, a, b), (TURN_PAUSE_S, ST, ST)]
        s += [(0.5, ST, ST)]
    return s


PROTOCOLS = {"motor-steps": motor_steps, "ir-approach": ir_approach, "bump": bump, "ir-robot": ir_robot}

# Where a lab places the robot for each protocol: distance (cm) of the robot's origin from the
# wall it faces (None: anywhere with room all round; ir-robot: the robots face each other,
# ROBOT_GAP_CM apart, see FACING).
PLACEMENT_CM = {"motor-steps": None, "ir-approach": 150.0, "bump": 60.0, "ir-robot": None}
FACING = {"ir-robot"}  # protocols whose two robots are placed facing each other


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
