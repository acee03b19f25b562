"""A fixed command schedule as a CPL program (the calibration scripts robots run)."""

from __future__ import annotations

from collections.abc import Sequence

from firmware_cpl.devices import MOTOR_WORDS
from firmware_cpl.errors import CplError


def schedule_program(
    schedule: Sequence[tuple[float, str, str]], *, tick_ms: float = 10.0, name: str = "calibration"
) -> str:
    """CPL that holds each (duration_s, left, right) in turn, then stops both motors and ends.

    Raises:
        CplError: an unknown motor word or a duration that is not a positive number of ticks.
    """
    lines = [
        f"; calibration script {name}: {len(schedule)} steps, tick {tick_ms:g} ms",
        f"(team {name.replace('-', '_')} (config {{{name}.cfg}} (fact (int (MUL 100))))",
        " (cp main () (env (local (int (step 0))))",
    ]
    for i, (dur, left, right) in enumerate(schedule):
        for w in (left, right):
            if w not in MOTOR_WORDS:
                raise CplError(f"step {i}: unknown motor word {w!r}")
        ticks = round(dur * 1000 / tick_ms)
        if ticks < 1:
            raise CplError(f"step {i}: duration {dur!r} s is shorter than one {tick_ms:g} ms tick")
        lines += [
            f"  (setf step {i})",
            f"  (send motor2 {left}) ; left",
            f"  (send motor1 {right}) ; right",
            f"  (send main {ticks})",
        ]
    lines += ["  (send motor2 stop)", "  (send motor1 stop)", " ))"]
    return "\n".join(lines) + "\n"
