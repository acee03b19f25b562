"""The wheel speeds' common factor (`motor_speed_scale`) that calibration writes when the speeds
drift with the boards' uptime (calibration.calibrate.speed_envelope).

Truth: constructed steady-segment speeds from a closed-form battery model written here (each
wheel's fresh speed times 1 - k * uptime, both wheels of a segment by the same battery, with
Gaussian tracking noise), not from the fits' code. The speeds at any uptime are then known
exactly: the envelope's interval at the factor for that uptime must hold them, the factor's
interval must span the battery's charge over the session, and each wheel's interval must be
about the width the tracking noise gives rather than the whole session's droop.
"""

from __future__ import annotations

import numpy as np
import pytest

from calibration.calibrate import speed_envelope
from calibration.fit_motion import MotorFit, MotorSample
from sim.envelope import COMMANDS, thesis_preset

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)

FRESH = {"fastforward": (30.5, 33.5), "slowforward": (17.5, 20.0), "slowreverse": (-18.5, -19.5),
         "fastreverse": (-31.0, -32.5)}  # (left, right) cm/s at full charge
K_PER_MIN = 0.02  # 2 % of the fresh speed lost each minute of uptime
SESSION_MIN = 14.0
NOISE = 0.015  # relative sd of a segment's tracked speed


def _session(k_per_min: float, rng: np.random.Generator, n: int = 700) -> list[MotorSample]:
    out = []
    for u in rng.uniform(0.0, SESSION_MIN, n):
        cmd = str(rng.choice(list(FRESH)))
        battery = 1.0 - k_per_min * u
        left, right = (v * battery * (1 + rng.normal(0, NOISE)) for v in FRESH[cmd])
        i = COMMANDS.index(cmd)
        out.append(MotorSample("contest:pred", float(u * 60), i, i, float(left), float(right), 30,
                               uptime_s=float(u * 60), protocol="contest"))
    return out


def test_a_running_down_battery_is_held_as_one_factor_with_narrow_speeds() -> None:
    notes: list[str] = []
    samples = _session(K_PER_MIN, np.random.default_rng(11))
    env, kept = speed_envelope(thesis_preset(), thesis_preset(), MotorFit(samples), 0.05, notes)
    scale = env.motor_speed_scale
    assert scale is not None and scale.estimate == 1.0
    ref = float(np.mean([s.uptime_s for s in samples])) / 60.0  # the drift's reference: the mean uptime
    # the factor spans the battery over the session, relative to its charge at the reference
    at_ref = 1.0 - K_PER_MIN * ref
    assert scale.low == pytest.approx((1.0 - K_PER_MIN * SESSION_MIN) / at_ref, abs=0.02)
    assert scale.high == pytest.approx(1.0 / at_ref, abs=0.02)
    assert any("motor_speed_scale" in n for n in notes)
    for cmd, fresh in FRESH.items():
        for w, v in zip(("left", "right"), fresh, strict=True):
            iv = env.motor_speed_cm_s[w][cmd]
            assert iv.estimate == pytest.approx(v * at_ref, rel=0.01)  # the speed at the reference charge
            # 5-95 % of the noise (+-2.5 %) and the 5 % margin each side: about 15 % wide, where the
            # session's droop alone is 28 % (and with the margin 38 %)
            assert (iv.high - iv.low) / abs(iv.estimate) < 0.2
            for u in np.linspace(0.0, SESSION_MIN, 8):  # the true speed at every charge of the session
                f = (1.0 - K_PER_MIN * u) / at_ref
                assert scale.low - 0.01 <= f <= scale.high + 0.01  # the fitted slope's error
                assert min(iv.low * f, iv.high * f) <= v * (1.0 - K_PER_MIN * u) <= max(iv.low * f, iv.high * f)
            assert kept[w][cmd] > 100


def test_steady_batteries_get_no_factor_and_the_measured_speeds() -> None:
    notes: list[str] = []
    samples = _session(0.0, np.random.default_rng(12))
    env, _ = speed_envelope(thesis_preset(), thesis_preset(), MotorFit(samples), 0.05, notes)
    assert env.motor_speed_scale is None and not any("motor_speed_scale" in n for n in notes)
    for cmd, fresh in FRESH.items():
        for w, v in zip(("left", "right"), fresh, strict=True):
            iv = env.motor_speed_cm_s[w][cmd]
            assert iv.estimate == pytest.approx(v, rel=0.01) and iv.low < v < iv.high


def test_a_prior_factor_does_not_carry_over_without_a_drift() -> None:
    """A prior (say, last round's envelope) with a factor, and recordings without a drift: the
    factor belonged to the prior's session, so the new envelope has none."""
    from dataclasses import replace

    from sim.envelope import Interval

    prior = replace(thesis_preset(), motor_speed_scale=Interval(1.0, 0.8, 1.2))
    env, _ = speed_envelope(prior, prior, MotorFit(_session(0.0, np.random.default_rng(13))), 0.05, [])
    assert env.motor_speed_scale is None


def test_the_factor_is_drawn_together_where_the_boards_ran_down_together() -> None:
    """`charged_together` (calibration.calibrate): the robots share one factor when, in every
    recording with two of them, their boards' uptimes were close enough that at the fitted drift
    their charges differed by at most 2 %. Truth: the uptime gaps written here and that rule
    worked by hand (2.4 %/min: 0.5 min apart is 1.2 %, 1.5 min is 3.6 %)."""
    from types import SimpleNamespace

    from calibration.calibrate import charged_together, uptime_gaps_min
    from calibration.fit_motion import SpeedDrift

    drift = SpeedDrift(per_min=-0.024, se_per_min=0.001, uptime_min=(0.0, 16.0), samples=500, ref_min=7.0)

    def runs(offsets_s: list[tuple[float, ...]]) -> list:
        out = []
        for k, offs in enumerate(offsets_s):
            rec = SimpleNamespace(name=f"rec{k}")
            out += [SimpleNamespace(rec=rec, clock=SimpleNamespace(offset_s=o)) for o in offs]
        return out

    together = runs([(100.0, 100.4), (100.0, 130.0), (5.0,)])  # a one-robot script says nothing
    assert uptime_gaps_min(together) == pytest.approx([0.4 / 60, 0.5])
    notes: list[str] = []
    assert charged_together(together, drift, notes) is True and "draw one factor together" in notes[0]
    apart = runs([(100.0, 100.4), (100.0, 190.0)])
    notes = []
    assert charged_together(apart, drift, notes) is False and "each robot draws its own factor" in notes[0]
    assert charged_together(runs([(5.0,), (7.0,)]), drift, []) is False  # no recording with two robots
    assert charged_together(together, None, []) is False
