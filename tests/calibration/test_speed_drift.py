"""The wheels' speed drift with the boards' uptime (calibration.fit_motion.speed_drift).

Truth: constructed steady-segment speeds, written here from a closed-form battery model
(each speed times 1 - k * uptime, with Gaussian tracking noise), not from the fits' code.
A world whose batteries run down (the twin's independent world: 2 % per minute) shows a
fall; one whose do not shows none; and two calibration scripts that move differently (one
early and fast, one later and slow, with no drift within either) must not be read as a
drift, as a slope pooled over every segment would be.
"""

from __future__ import annotations

import numpy as np
import pytest

from calibration.fit_motion import MotorFit, MotorSample, speed_drift
from sim.envelope import COMMANDS

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)

FF, SF, SR, FR = (COMMANDS.index(c) for c in ("fastforward", "slowforward", "slowreverse", "fastreverse"))
BASE = {FF: 31.0, SF: 18.5, SR: -19.0, FR: -32.0}


def _samples(k_per_min: float, t_min: np.ndarray, protocol: str, rng: np.random.Generator,
             scale: float = 1.0, sd: float = 0.02) -> list[MotorSample]:
    out = []
    for t in t_min:
        cmd = int(rng.choice(list(BASE)))
        battery = 1.0 - k_per_min * t
        left = BASE[cmd] * battery * scale * (1 + rng.normal(0, sd))
        right = BASE[cmd] * 1.08 * battery * scale * (1 + rng.normal(0, sd))
        out.append(MotorSample(f"{protocol}:pred", float(t * 60), cmd, cmd, left, right, 30,
                               uptime_s=float(t * 60), protocol=protocol))
    return out


def test_a_battery_running_down_is_measured_and_said() -> None:
    rng = np.random.default_rng(1)
    fit = MotorFit(_samples(0.02, rng.uniform(0, 14, 600), "contest", rng))
    d = speed_drift(fit)
    assert d is not None and d.significant
    # relative to each group's median (the speed about 7 minutes in): -0.02 / (1 - 0.02 * 7)
    assert abs(d.per_min - (-0.02 / 0.86)) < 4 * d.se_per_min + 1e-3
    assert d.verdict() is not None and "fall 2.3 % of their median per minute" in str(d.verdict())


def test_steady_batteries_show_no_drift() -> None:
    rng = np.random.default_rng(2)
    d = speed_drift(MotorFit(_samples(0.0, rng.uniform(0, 14, 600), "contest", rng)))
    assert d is not None and not d.significant and d.verdict() is None
    assert abs(d.per_min) < 4 * d.se_per_min


def test_scripts_that_move_differently_are_not_a_drift() -> None:
    """Script A in the first minute reads 5 % fast (say, shorter transients), script B in the
    second 5 % slow; neither drifts within itself. Pooled over every segment that is a 10 %
    fall in a minute; compared within each script it is nothing."""
    rng = np.random.default_rng(3)
    a = _samples(0.0, rng.uniform(0.0, 0.7, 80), "motor-steps", rng, scale=1.05)
    b = _samples(0.0, rng.uniform(0.8, 1.4, 80), "ir-approach", rng, scale=0.95)
    d = speed_drift(MotorFit(a + b))
    assert d is not None and not d.significant, d
    pooled = speed_drift(MotorFit([MotorSample(s.run, s.start, s.left_cmd, s.right_cmd, s.left, s.right, s.n,
                                               uptime_s=s.uptime_s, protocol="one") for s in a + b]))
    assert pooled is not None and pooled.significant and pooled.per_min < -0.05  # what pooling would say


def test_too_short_a_span_is_not_judged() -> None:
    rng = np.random.default_rng(4)
    d = speed_drift(MotorFit(_samples(0.2, rng.uniform(0, 0.5, 200), "contest", rng)))
    assert d is not None and not d.significant  # 30 s of uptime: under the 60 s needed
    assert speed_drift(MotorFit([])) is None
