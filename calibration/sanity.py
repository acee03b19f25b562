"""What a fitted envelope may say: physically possible values, fitted from enough data.

A fit that meets bad data (frame times shifted by a busy host, a corrupted recording, a robot
pushing a wall the whole time) can produce a number that no robot has: a wheel at two million
cm/s, a forward command that drives backwards, a latency of minus a second. Such a value is
never written. Each failed check names the aspect; `calibrate` then refuses (CalibrationError)
or, when the caller allows the prior (`--allow-prior`), takes that aspect from the prior with a
note. The limits are documented in docs/calibration.md ("Sanity checks").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

from sim.envelope import COMMANDS, WHEELS, Envelope, Interval

MAX_SPEED_CM_S = 100.0  # LEGO-scale wheels; the thesis's fastest is ~31 cm/s
MAX_STOP_SPEED_CM_S = 5.0  # a stopped wheel that "moves" this fast is a tracking or timing fault
MAX_LATENCY_S = 2.0
MAX_IR_RANGE_CM = 500.0
MIN_MOTOR_SEGMENTS = 2  # steady segments per wheel and command
MIN_ACTUATION_CHANGES = 3  # command changes with a visible speed change
MIN_IR_SAMPLES = 50  # IR readings of the sensors the fit used (each with >= 10 in range)
MIN_BRUSH_SAMPLES = 10  # touching samples (as fit_brush requires)

FORWARD = ("fastforward", "slowforward")
REVERSE = ("slowreverse", "fastreverse")


@dataclass(frozen=True)
class Problem:
    aspect: str  # motor_speed_cm_s.left.fastforward, actuation_latency_s, ir, brush
    what: str  # one phrase: the value and the limit it breaks

    def __str__(self) -> str:
        return f"{self.aspect}: {self.what}"


def _bad_number(iv: Interval) -> bool:
    return not all(math.isfinite(v) for v in (iv.estimate, iv.low, iv.high))


def _latency(aspect: str, iv: Interval) -> Problem | None:
    if _bad_number(iv) or not (0.0 <= iv.low <= iv.estimate <= iv.high <= MAX_LATENCY_S):
        return Problem(aspect, f"{iv.estimate:g} s (interval {iv.low:g}..{iv.high:g}) is outside "
                               f"0..{MAX_LATENCY_S:g} s")
    return None


def find_problems(env: Envelope, counts: dict[str, Any], fitted: set[str]) -> list[Problem]:
    """The checks an envelope fails.

    Args:
        env: the fitted envelope.
        counts: samples behind each aspect: `motor` ({wheel: {command: segments}}),
            `actuation`, `ir`, `brush`.
        fitted: the aspects the fits produced (others came from the prior by design and are
            checked for too few samples only).
    """
    out: list[Problem] = []
    for w in WHEELS:
        for c in COMMANDS:
            aspect = f"motor_speed_cm_s.{w}.{c}"
            iv = env.motor_speed_cm_s[w][c]
            n = counts["motor"][w][c]
            if n < MIN_MOTOR_SEGMENTS:
                out.append(Problem(aspect, f"{n} steady segment{'s' if n != 1 else ''} (at least "
                                           f"{MIN_MOTOR_SEGMENTS} needed)"))
                continue
            if _bad_number(iv) or max(abs(iv.low), abs(iv.high), abs(iv.estimate)) > MAX_SPEED_CM_S:
                out.append(Problem(aspect, f"{iv.estimate:g} cm/s (interval {iv.low:g}..{iv.high:g}) is outside "
                                           f"+-{MAX_SPEED_CM_S:g} cm/s"))
            elif c in FORWARD and iv.estimate <= 0:
                out.append(Problem(aspect, f"{iv.estimate:g} cm/s: a forward command must drive forward (> 0)"))
            elif c in REVERSE and iv.estimate >= 0:
                out.append(Problem(aspect, f"{iv.estimate:g} cm/s: a reverse command must drive backward (< 0)"))
            elif c == "stop" and abs(iv.estimate) > MAX_STOP_SPEED_CM_S:
                out.append(Problem(aspect, f"{iv.estimate:g} cm/s: a stopped wheel moving faster than "
                                           f"{MAX_STOP_SPEED_CM_S:g} cm/s"))
    for w in WHEELS:
        fast, slow = env.motor_speed_cm_s[w]["fastforward"], env.motor_speed_cm_s[w]["slowforward"]
        if counts["motor"][w]["fastforward"] >= MIN_MOTOR_SEGMENTS and counts["motor"][w]["slowforward"] >= \
                MIN_MOTOR_SEGMENTS and 0 < fast.estimate < slow.estimate:
            out.append(Problem(f"motor_speed_cm_s.{w}.fastforward",
                               f"{fast.estimate:g} cm/s is slower than slowforward's {slow.estimate:g}"))
    if counts["actuation"] < MIN_ACTUATION_CHANGES:
        out.append(Problem("actuation_latency_s", f"{counts['actuation']} command changes with a visible speed "
                                                  f"change (at least {MIN_ACTUATION_CHANGES} needed)"))
    elif (p := _latency("actuation_latency_s", env.actuation_latency_s)) is not None:
        out.append(p)
    if counts["ir"] < MIN_IR_SAMPLES:
        out.append(Problem("ir", f"{counts['ir']} readings of sensors that saw something in range (at least "
                                 f"{MIN_IR_SAMPLES} needed)"))
    elif "ir" in fitted:
        if (p := _latency("ir", env.ir_latency_s)) is not None:
            out.append(p)
        r = env.ir_max_range_cm
        if _bad_number(r) or not (0 < r.estimate <= MAX_IR_RANGE_CM):
            out.append(Problem("ir", f"range {r.estimate:g} cm is outside 0..{MAX_IR_RANGE_CM:g} cm"))
    if counts["brush"] < MIN_BRUSH_SAMPLES:
        out.append(Problem("brush", f"{counts['brush']} touching samples (at least {MIN_BRUSH_SAMPLES} needed)"))
    elif "brush" in fitted and (p := _latency("brush", env.brush_latency_s)) is not None:
        out.append(p)
    return out


def from_prior(env: Envelope, prior: Envelope, aspect: str) -> Envelope:
    """`env` with one aspect (as `Problem.aspect` names it) taken from `prior`."""
    if aspect.startswith("motor_speed_cm_s."):
        _, w, c = aspect.split(".")
        speeds = {k: dict(v) for k, v in env.motor_speed_cm_s.items()}
        speeds[w][c] = prior.motor_speed_cm_s[w][c]
        return replace(env, motor_speed_cm_s=speeds)
    if aspect == "actuation_latency_s":
        return replace(env, actuation_latency_s=prior.actuation_latency_s,
                       actuation_time_constant_s=prior.actuation_time_constant_s,
                       actuation_accel_cm_s2=prior.actuation_accel_cm_s2)
    if aspect == "ir":
        return replace(env, ir_latency_s=prior.ir_latency_s, ir_max_range_cm=prior.ir_max_range_cm,
                       ir_response=prior.ir_response, ir_delay_s=prior.ir_delay_s, ir_refresh_s=prior.ir_refresh_s,
                       ir_robot_factor=prior.ir_robot_factor)
    if aspect == "brush":
        return replace(env, brush_latency_s=prior.brush_latency_s, brush_p_miss=prior.brush_p_miss,
                       brush_p_false=prior.brush_p_false)
    raise KeyError(aspect)
