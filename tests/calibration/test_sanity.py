"""Sanity checks of a fitted envelope (calibration.sanity): impossible values are never written.

Truth: hand-made envelopes, each wrong in one way a corrupted or mistimed recording has made
the fits wrong before (a wheel at 2.1 million cm/s, a reverse command driving forward, a
negative latency, too few samples).
"""

from __future__ import annotations

from dataclasses import replace

import pytest

from calibration.sanity import find_problems, from_prior
from sim.envelope import COMMANDS, WHEELS, Interval, thesis_preset

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)


def counts(**over: object) -> dict:  # type: ignore[type-arg]
    base: dict = {"motor": {w: dict.fromkeys(COMMANDS, 4) for w in WHEELS}, "actuation": 20, "ir": 500,  # type: ignore[type-arg]
                  "brush": 40}
    base.update(over)
    return base


FITTED = {"ir", "brush", "actuation"}
LFF, LFR = "motor_speed_cm_s.left.fastforward", "motor_speed_cm_s.left.fastreverse"
RSF = "motor_speed_cm_s.right.slowforward"


def with_speed(w: str, c: str, iv: Interval):  # type: ignore[no-untyped-def]
    env = thesis_preset()
    speeds = {k: dict(v) for k, v in env.motor_speed_cm_s.items()}
    speeds[w][c] = iv
    return replace(env, motor_speed_cm_s=speeds)


def test_the_thesis_preset_passes() -> None:
    assert find_problems(thesis_preset(), counts(), FITTED) == []


@pytest.mark.parametrize(
    ("env_change", "aspect", "phrase"),
    [
        (lambda: with_speed("left", "fastforward", Interval(2103038.0, 2e6, 2.2e6)), LFF, "outside +-100 cm/s"),
        (lambda: with_speed("left", "fastreverse", Interval(2.7, 2.0, 3.0)), LFR, "must drive backward"),
        (lambda: with_speed("right", "slowforward", Interval(-31.0, -32.0, -30.0)), RSF, "must drive forward"),
        (lambda: with_speed("right", "stop", Interval(9.0, 8.0, 10.0)), "motor_speed_cm_s.right.stop",
         "stopped wheel"),
        (lambda: with_speed("left", "fastforward", Interval(float("nan"), 0, 1)), LFF, "outside"),
        (lambda: replace(thesis_preset(), actuation_latency_s=Interval(-0.2, -0.3, 0.1)), "actuation_latency_s",
         "outside 0..2 s"),
        (lambda: replace(thesis_preset(), ir_latency_s=Interval(2.5, 2.4, 2.6)), "ir", "outside 0..2 s"),
        (lambda: replace(thesis_preset(), ir_max_range_cm=Interval(900.0, 800, 1000)), "ir", "range 900 cm"),
        (lambda: replace(thesis_preset(), brush_latency_s=Interval(3.0, 3.0, 3.0)), "brush", "outside 0..2 s"),
    ],
)
def test_each_impossible_value_names_its_aspect(env_change, aspect: str, phrase: str) -> None:  # type: ignore[no-untyped-def]
    problems = find_problems(env_change(), counts(), FITTED)
    assert [p.aspect for p in problems] == [aspect], problems
    assert phrase in str(problems[0])


def test_too_few_samples_is_a_problem_whatever_the_value() -> None:
    c = counts(actuation=1, ir=3, brush=0)
    c["motor"]["right"]["slowreverse"] = 1
    problems = {p.aspect: str(p) for p in find_problems(thesis_preset(), c, FITTED)}
    assert problems == {
        "motor_speed_cm_s.right.slowreverse":
            "motor_speed_cm_s.right.slowreverse: 1 steady segment (at least 2 needed)",
        "actuation_latency_s": "actuation_latency_s: 1 command changes with a visible speed change (at least 3 needed)",
        "ir": "ir: 3 readings of sensors that saw something in range (at least 50 needed)",
        "brush": "brush: 0 touching samples (at least 10 needed)",
    }


def test_fast_slower_than_slow_is_a_problem() -> None:
    env = with_speed("left", "fastforward", Interval(10.0, 9.0, 11.0))
    assert [str(p) for p in find_problems(env, counts(), FITTED)] == [
        "motor_speed_cm_s.left.fastforward: 10 cm/s is slower than slowforward's "
        f"{thesis_preset().motor_speed_cm_s['left']['slowforward'].estimate:g}"
    ]


def test_an_aspect_is_replaced_by_the_priors_and_only_that_one() -> None:
    prior = thesis_preset()
    bad = replace(with_speed("left", "fastreverse", Interval(2.7, 2.0, 3.0)),
                  ir_latency_s=Interval(5.0, 5.0, 5.0), ir_max_range_cm=Interval(30.0, 29.0, 31.0))
    fixed = from_prior(from_prior(bad, prior, "motor_speed_cm_s.left.fastreverse"), prior, "ir")
    assert fixed.motor_speed_cm_s["left"]["fastreverse"] == prior.motor_speed_cm_s["left"]["fastreverse"]
    assert fixed.ir_latency_s == prior.ir_latency_s and fixed.ir_max_range_cm == prior.ir_max_range_cm
    assert find_problems(fixed, counts(), FITTED) == []
    with pytest.raises(KeyError):
        from_prior(bad, prior, "control_period_s")
