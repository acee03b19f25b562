"""A steady stretch's speed and turn rate (`calibration.fit_motion.steady_motion`) on motions whose
answer is known in closed form: straight runs, arcs, and spins that turn one or more whole
revolutions (a contest's long spins; the chord through a whole turn's end points is near zero,
which once gave speeds of millions of cm/s)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from calibration.fit_motion import steady_motion

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)


def circle(v: float, w: float, seconds: float, fps: float = 30.0, noise_cm: float = 0.0,
           seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """States (x, y, heading, 0, 0) of a robot driving at speed v (cm/s) and turn rate w (rad/s)."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, seconds, 1.0 / fps)
    th = 0.3 + w * t
    if abs(w) < 1e-12:
        x, y = 100 + v * t * math.cos(0.3), 100 + v * t * math.sin(0.3)
    else:
        r = v / w
        x, y = 100 + r * (np.sin(th) - math.sin(0.3)), 100 - r * (np.cos(th) - math.cos(0.3))
    x, y = x + rng.normal(0, noise_cm, len(t)), y + rng.normal(0, noise_cm, len(t))
    wrapped = (th + math.pi) % (2 * math.pi) - math.pi
    return t, np.stack([x, y, wrapped, np.zeros_like(t), np.zeros_like(t)], 1)


@pytest.mark.parametrize(("v", "w", "seconds"), [
    (30.0, 0.0, 1.5),    # straight
    (-19.0, 0.0, 1.5),   # straight back
    (25.0, 1.0, 1.2),    # an arc of 69 degrees
    (26.0, -2.2, 1.4),   # 176 degrees: the chord formula's edge
    (6.5, -4.8, 1.3),    # a spin on one wheel fast, the other slow back: one whole turn
    (-6.5, 4.8, 2.6),    # the same backwards, two turns
    (15.5, -2.82, 4.45),  # one wheel stopped, the other fast: exactly two turns, back where it began
])
def test_speed_and_turn_rate_of_steady_motions(v: float, w: float, seconds: float) -> None:
    t, x = circle(v, w, seconds, noise_cm=0.05)
    got_v, got_w = steady_motion(t, x)
    assert got_w == pytest.approx(w, abs=0.01)
    assert got_v == pytest.approx(v, rel=0.03, abs=0.15), (got_v, v)
