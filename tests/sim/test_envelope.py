"""Noise envelope: file round trip, bad files refused naming the field, sampling per the spec."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from sim.envelope import (
    DelayLine,
    EnvelopeError,
    Interval,
    draw_trial,
    envelope_json,
    parse_envelope,
    perfect_preset,
    read_envelope,
    sample_brush,
    sample_ir,
    thesis_preset,
    write_envelope,
)

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)


def test_presets_round_trip(tmp_path):
    for env in (thesis_preset(), perfect_preset()):
        write_envelope(env, tmp_path / "e.json")
        assert read_envelope(tmp_path / "e.json") == env
        assert envelope_json(parse_envelope(envelope_json(env))) == envelope_json(env)


def _doc():
    return thesis_preset().to_json()


@pytest.mark.parametrize(("edit", "field"), [
    (lambda d: d.update(format="gapbench.envelope/7"), "field format"),
    (lambda d: d["motor_speed_cm_s"]["left"].pop("stop"), "field motor_speed_cm_s.left.stop is missing"),
    (lambda d: d["motor_speed_cm_s"]["right"]["fastforward"].update(low=40), "motor_speed_cm_s.right.fastforward"),
    (lambda d: d["ir"]["response"][2].update(high=300), "ir.response[2]"),
    (lambda d: d["ir"]["response"][3].update(distance_cm=1), "ir.response[3].distance_cm"),
    (lambda d: d["brush"]["p_miss"].update(estimate="x"), "brush.p_miss.estimate"),
    (lambda d: d["brush"]["p_false"].update(low=-0.1), "brush.p_false"),
    (lambda d: d["ir"]["latency_s"].update(low=-1, estimate=-1), "ir.latency_s"),
    (lambda d: d.pop("control_period_s"), "field control_period_s is missing"),
    (lambda d: d.update(actuation_time_constant_s={"estimate": -0.1, "low": -0.1, "high": 0}),
     "field actuation_time_constant_s"),
    (lambda d: d.update(actuation_accel_cm_s2={"estimate": 0.5, "low": 0.5, "high": 0.5}),
     "field actuation_accel_cm_s2"),
    (lambda d: d.update(actuation_accel_cm_s2={"estimate": 150, "low": 160, "high": 170}),
     "field actuation_accel_cm_s2"),
    (lambda d: d.update(motor_speed_scale={"estimate": 0.5, "low": 0.05, "high": 1.0}),
     "field motor_speed_scale"),
    (lambda d: d.update(motor_speed_scale={"estimate": 1.0, "low": 0.9, "high": 2.5}),
     "field motor_speed_scale"),
    (lambda d: d.update(motor_speed_scale_shared=True),
     "field motor_speed_scale is missing (it comes with motor_speed_scale_shared)"),
    (lambda d: d.update(motor_speed_scale={"estimate": 1.0, "low": 0.9, "high": 1.1}, motor_speed_scale_shared="yes"),
     "field motor_speed_scale_shared = 'yes': must be true or false"),
    (lambda d: d["ir"].update(refresh_s={"estimate": 0.1, "low": 0.1, "high": 0.1}),
     "field ir.delay_s is missing (it comes with ir.refresh_s)"),
    (lambda d: d["ir"].update(delay_s={"estimate": 0.1, "low": 0.2, "high": 0.3},
                              refresh_s={"estimate": 0.1, "low": 0.1, "high": 0.1}), "field ir.delay_s"),
    (lambda d: d["ir"].update(robot_response=d["ir"]["response"]),
     "field ir.robot_max_range_cm is missing (it comes with ir.robot_response)"),
    (lambda d: d["ir"].update(robot_max_range_cm={"estimate": 50, "low": 45, "high": 55}),
     "field ir.robot_response is missing (it comes with ir.robot_max_range_cm)"),
    (lambda d: d["ir"].update(robot_response=[{"distance_cm": 10, "estimate": 300, "low": 0, "high": 300}],
                              robot_max_range_cm={"estimate": 50, "low": 45, "high": 55}), "ir.robot_response[0]"),
])
def test_bad_envelope_names_the_field(edit, field):
    d = _doc()
    edit(d)
    with pytest.raises(EnvelopeError) as info:
        parse_envelope(json.dumps(d), "env.json")
    assert str(info.value).startswith("env.json: ") and field in str(info.value)


def test_bad_json_and_missing_file():
    with pytest.raises(EnvelopeError, match=r"env.json:1:2: not valid JSON"):
        parse_envelope("{x", "env.json")
    with pytest.raises(EnvelopeError, match="cannot read file"):
        read_envelope("/nonexistent/env.json")


def test_trial_draws_stay_in_bounds_and_cover_them():
    env = thesis_preset()
    rng = np.random.default_rng(0)
    ff = np.array([draw_trial(env, rng).wheel_speed_cm_s["left"]["fastforward"] for _ in range(2000)])
    assert ff.min() >= 31.5 and ff.max() <= 34.5
    assert ff.min() < 31.6 and ff.max() > 34.4  # covers the interval
    assert all(draw_trial(env, rng).wheel_speed_cm_s["right"]["stop"] == 0.0 for _ in range(10))


def test_same_seed_same_draws():
    env = thesis_preset()
    a = draw_trial(env, np.random.default_rng(5))
    b = draw_trial(env, np.random.default_rng(5))
    assert a == b


def test_ir_readings_follow_the_response_and_range():
    env = thesis_preset()
    rng = np.random.default_rng(1)
    d = np.full(5000, 40.0)
    raw = sample_ir(env, d, 90.0, rng)
    row = env.ir_response[2]
    assert row.distance_cm == 40.0
    assert raw.min() >= np.floor(row.low) and raw.max() <= np.ceil(row.high)
    assert raw.max() - raw.min() > 0.9 * (row.high - row.low)
    mid = sample_ir(env, np.full(1000, 30.0), 90.0, rng)  # halfway between rows at 20 and 40
    lo = (env.ir_response[1].low + env.ir_response[2].low) / 2
    hi = (env.ir_response[1].high + env.ir_response[2].high) / 2
    assert mid.min() >= np.floor(lo) and mid.max() <= np.ceil(hi)
    assert (sample_ir(env, np.array([95.0, np.inf]), 90.0, rng) == 0).all()
    perfect = sample_ir(perfect_preset(), np.array([5.0, 40.0]), 90.0, rng)
    assert perfect.tolist() == [255, 128]


def test_brush_flip_rates():
    rng = np.random.default_rng(2)
    touching = np.ones(100_000, bool)
    assert abs(1 - sample_brush(touching, 0.05, 0.0, rng).mean() - 0.05) < 0.003
    assert abs(sample_brush(~touching, 0.0, 0.02, rng).mean() - 0.02) < 0.002


def test_delay_line_delivers_a_step_change_exactly_after_the_latency():
    line = DelayLine(np.zeros(3), np.array([0, 2, 5]))
    outs = np.array([line.push(np.full(3, 1.0 if t >= 1 else 0.0)) for t in range(10)])
    first = [int(np.argmax(outs[:, c] > 0)) for c in range(3)]
    assert first == [1, 3, 6]


def _extended():
    return dataclasses.replace(thesis_preset(), actuation_time_constant_s=Interval(0.04, 0.03, 0.05),
                               ir_delay_s=Interval(0.15, 0.14, 0.16), ir_refresh_s=Interval(0.1, 0.09, 0.11))


def test_the_extensions_round_trip_and_are_absent_unless_given(tmp_path):
    env = _extended()
    write_envelope(env, tmp_path / "e.json")
    doc = json.loads((tmp_path / "e.json").read_text())
    assert doc["actuation_time_constant_s"] == {"estimate": 0.04, "low": 0.03, "high": 0.05}
    assert doc["ir"]["delay_s"]["estimate"] == 0.15 and doc["ir"]["refresh_s"]["high"] == 0.11
    assert read_envelope(tmp_path / "e.json") == env and env.sample_and_hold
    plain = thesis_preset().to_json()
    assert "actuation_time_constant_s" not in plain and "delay_s" not in plain["ir"]
    assert not thesis_preset().sample_and_hold


def test_the_extension_draws_come_after_the_specs_and_leave_them_unchanged():
    a = draw_trial(thesis_preset(), np.random.default_rng(9))
    b = draw_trial(_extended(), np.random.default_rng(9))
    base = ("control_period_s", "wheel_speed_cm_s", "actuation_latency_s", "ir_latency_s", "ir_max_range_cm",
            "brush_latency_s", "brush_p_miss", "brush_p_false")
    assert all(getattr(a, f) == getattr(b, f) for f in base)
    assert a.ir_delay_s is None and a.actuation_time_constant_s == 0.0
    assert 0.03 <= b.actuation_time_constant_s <= 0.05 and 0.14 <= b.ir_delay_s <= 0.16  # type: ignore[operator]
    assert 0.09 <= b.ir_refresh_s <= 0.11 and all(0 <= p < b.ir_refresh_s for p in b.ir_phase_s)
    assert len(set(b.ir_phase_s)) == 4  # every sensor on its own phase


def test_a_held_reading_is_the_delay_plus_the_time_since_the_last_sample():
    d = dataclasses.replace(draw_trial(thesis_preset(), np.random.default_rng(0)), ir_delay_s=0.15,
                            ir_refresh_s=0.3, ir_phase_s=(0.0, 0.05, 0.1, 0.25))
    # sensor 1 samples at 0.05, 0.35, 0.65, ...; at t = 0.6 the newest sample it can show is 0.35's
    assert d.ir_age_s(0.6, 1) == pytest.approx(0.25)
    assert d.ir_age_s(0.5, 1) == pytest.approx(0.15)  # the 0.35 sample shows exactly now
    assert d.ir_age_s(0.49, 1) == pytest.approx(0.44)  # just before: still the 0.05 sample
    ages = [d.ir_age_s(0.5 + 0.1 * c, 3) for c in range(6)]
    assert ages == pytest.approx([0.25, 0.35, 0.15, 0.25, 0.35, 0.15], abs=1e-6)  # samples at 0.55, 0.85 show at once
    assert d.ir_age_s(0.05, 0) == pytest.approx(0.05)  # clamped at the start of the trial
    plain = draw_trial(thesis_preset(), np.random.default_rng(0))
    assert plain.ir_age_s(1.0, 2) == plain.ir_latency_s


def test_the_robot_factor_round_trips_is_drawn_last_and_is_checked(tmp_path):
    """`ir.robot_factor` (docs/envelope.md): absent unless given, drawn after every other draw
    (an envelope with it draws the same delays and phases as one without), and a value outside
    [0, 4] is refused naming the field."""
    env = dataclasses.replace(_extended(), ir_robot_factor=Interval(0.8, 0.7, 0.9))
    write_envelope(env, tmp_path / "e.json")
    doc = json.loads((tmp_path / "e.json").read_text())
    assert doc["ir"]["robot_factor"] == {"estimate": 0.8, "low": 0.7, "high": 0.9}
    assert read_envelope(tmp_path / "e.json") == env
    assert "robot_factor" not in _extended().to_json()["ir"]
    a, b = draw_trial(_extended(), np.random.default_rng(4)), draw_trial(env, np.random.default_rng(4))
    assert dataclasses.replace(b, ir_robot_factor=1.0) == a and a.ir_robot_factor == 1.0
    assert 0.7 <= b.ir_robot_factor <= 0.9
    doc["ir"]["robot_factor"] = {"estimate": 5.0, "low": 4.5, "high": 6.0}
    (tmp_path / "bad.json").write_text(json.dumps(doc))
    with pytest.raises(EnvelopeError, match=r"bad.json.*ir\.robot_factor"):
        read_envelope(tmp_path / "bad.json")


def test_the_robots_own_table_round_trips_and_is_drawn_after_the_factor(tmp_path):
    """`ir.robot_response` and `ir.robot_max_range_cm` (docs/envelope.md): written and read back
    as given, absent unless given, and the robot's range drawn after every other draw (an
    envelope with them draws the same factor, delays and phases as one without)."""
    from sim.envelope import ResponseRow

    rows = (ResponseRow(20.0, 100.0, 90.0, 110.0), ResponseRow(50.0, 70.0, 60.0, 80.0))
    plain = dataclasses.replace(_extended(), ir_robot_factor=Interval(0.8, 0.7, 0.9))
    env = dataclasses.replace(plain, ir_robot_response=rows, ir_robot_max_range_cm=Interval(52.0, 48.0, 56.0))
    write_envelope(env, tmp_path / "e.json")
    doc = json.loads((tmp_path / "e.json").read_text())
    assert doc["ir"]["robot_response"][1] == {"distance_cm": 50.0, "estimate": 70.0, "low": 60.0, "high": 80.0}
    assert doc["ir"]["robot_max_range_cm"] == {"estimate": 52.0, "low": 48.0, "high": 56.0}
    assert read_envelope(tmp_path / "e.json") == env and env.robot_table and not plain.robot_table
    assert "robot_response" not in plain.to_json()["ir"]
    a, b = draw_trial(plain, np.random.default_rng(4)), draw_trial(env, np.random.default_rng(4))
    assert dataclasses.replace(b, ir_robot_max_range_cm=None) == a and a.ir_robot_max_range_cm is None
    assert b.ir_robot_max_range_cm is not None and 48.0 <= b.ir_robot_max_range_cm <= 56.0


def test_the_acceleration_limit_round_trips_is_drawn_last_and_is_checked(tmp_path):
    """`actuation_accel_cm_s2` (docs/envelope.md): written and read back as given, absent unless
    given, drawn after every other draw (an envelope with it draws the same robot table, factor,
    delays and phases as one without), and a limit under 1 cm/s^2 refused naming the field."""
    plain = dataclasses.replace(_extended(), ir_robot_factor=Interval(0.8, 0.7, 0.9))
    env = dataclasses.replace(plain, actuation_accel_cm_s2=Interval(150.0, 140.0, 160.0))
    write_envelope(env, tmp_path / "e.json")
    doc = json.loads((tmp_path / "e.json").read_text())
    assert doc["actuation_accel_cm_s2"] == {"estimate": 150.0, "low": 140.0, "high": 160.0}
    assert read_envelope(tmp_path / "e.json") == env and env.accel_cm_s2 == 150.0
    assert "actuation_accel_cm_s2" not in plain.to_json() and math.isinf(plain.accel_cm_s2)
    a, b = draw_trial(plain, np.random.default_rng(4)), draw_trial(env, np.random.default_rng(4))
    assert dataclasses.replace(b, actuation_accel_cm_s2=math.inf) == a and math.isinf(a.actuation_accel_cm_s2)
    assert 140.0 <= b.actuation_accel_cm_s2 <= 160.0


def test_the_speeds_common_factor_round_trips_is_drawn_last_and_scales_every_speed_alike(tmp_path):
    """`motor_speed_scale` (docs/envelope.md): written and read back as given, absent unless given,
    drawn after every other draw (an envelope with it draws the same values for everything else),
    and multiplying each of the robot's ten drawn wheel speeds by the same factor, so their ratios
    are those of the unscaled draws (truth: the definition; a battery slows both wheels alike)."""
    plain = dataclasses.replace(_extended(), actuation_accel_cm_s2=Interval(150.0, 140.0, 160.0))
    env = dataclasses.replace(plain, motor_speed_scale=Interval(1.0, 0.8, 1.1))
    write_envelope(env, tmp_path / "e.json")
    doc = json.loads((tmp_path / "e.json").read_text())
    assert doc["motor_speed_scale"] == {"estimate": 1.0, "low": 0.8, "high": 1.1}
    assert read_envelope(tmp_path / "e.json") == env and plain.speed_scale == 1.0
    assert "motor_speed_scale" not in plain.to_json()
    half = dataclasses.replace(env, motor_speed_scale=Interval(0.5, 0.5, 0.5))
    ff = plain.motor_speed_cm_s["right"]["fastforward"].estimate
    assert half.speed("right", "fastforward") == pytest.approx(ff / 2)
    factors = []
    for seed in range(40):
        a, b = draw_trial(plain, np.random.default_rng(seed)), draw_trial(env, np.random.default_rng(seed))
        f = b.motor_speed_scale
        assert 0.8 <= f <= 1.1 and a.motor_speed_scale == 1.0
        for w in ("left", "right"):
            for c in a.wheel_speed_cm_s[w]:
                assert b.wheel_speed_cm_s[w][c] == pytest.approx(a.wheel_speed_cm_s[w][c] * f, abs=1e-12)
        assert dataclasses.replace(b, wheel_speed_cm_s=a.wheel_speed_cm_s, motor_speed_scale=1.0) == a
        factors.append(f)
    assert min(factors) < 0.85 and max(factors) > 1.05  # uniform over the interval, not its estimate


def test_a_shared_speed_factor_round_trips_and_both_robots_of_a_contest_draw_it_together(tmp_path):
    """`motor_speed_scale_shared` (docs/envelope.md): written only when true, read back; in a
    contest (sim.world.engine.prepare) the prey then takes the predator's point of its own
    interval, its ten speeds rescaled to it, and every other draw of both robots is what it is
    without the flag. Truth: the definition (batteries charged together run down together)."""
    from sim.config import ContestConfig
    from sim.genome import random_genome
    from sim.world.engine import body_of, prepare

    own = dataclasses.replace(_extended(), motor_speed_scale=Interval(1.0, 0.8, 1.2))
    shared = dataclasses.replace(own, motor_speed_scale_shared=True)
    write_envelope(shared, tmp_path / "e.json")
    assert json.loads((tmp_path / "e.json").read_text())["motor_speed_scale_shared"] is True
    assert read_envelope(tmp_path / "e.json") == shared and "motor_speed_scale_shared" not in own.to_json()
    other = dataclasses.replace(shared, motor_speed_scale=Interval(1.0, 0.5, 0.9))  # another robot's interval
    rng = np.random.default_rng(5)
    phenos = (body_of(random_genome(rng, "predator")), body_of(random_genome(rng, "prey")))
    cfg = ContestConfig()
    apart = []
    for seed in range(30):
        a = prepare(cfg, (own, own), phenos, seed)
        b = prepare(cfg, (shared, shared), phenos, seed)
        c = prepare(cfg, (shared, other), phenos, seed)
        assert b.draws[0] == a.draws[0] and b.start == a.start
        f0, f1 = a.draws[0].motor_speed_scale, a.draws[1].motor_speed_scale
        apart.append(abs(f0 - f1))
        assert b.draws[1].motor_speed_scale == pytest.approx(f0, abs=1e-12)
        q = (f0 - 0.8) / 0.4
        assert c.draws[1].motor_speed_scale == pytest.approx(0.5 + q * 0.4, abs=1e-12)
        for w in ("left", "right"):
            for cmd, v in a.draws[1].wheel_speed_cm_s[w].items():
                assert b.draws[1].wheel_speed_cm_s[w][cmd] == pytest.approx(v / f1 * f0, abs=1e-9)
        keep = {"wheel_speed_cm_s": a.draws[1].wheel_speed_cm_s, "motor_speed_scale": f1}
        assert dataclasses.replace(b.draws[1], **keep) == a.draws[1]
        # one envelope without the flag: each draws its own
        assert prepare(cfg, (shared, own), phenos, seed).draws == a.draws
    assert max(apart) > 0.1  # without the flag the two robots' factors do differ


def test_an_envelope_fixed_at_a_draw_draws_that_point_in_every_trial(tmp_path):
    """`sim.envelope.fixed_at` (a reality at one point of the envelope, benchmarks/fixed_reality.py):
    the fixed envelope, written and read back, draws the same values as the draw it was fixed at,
    whatever the generator, except the IR sensors' phases, which stay per trial; its response
    table (each reading's noise) and the speeds' common factor are the envelope's own; a draw that
    took the factor is refused. Truth: the definition (uniform draws from one-point intervals)."""
    from sim.envelope import fixed_at

    full = dataclasses.replace(_extended(), actuation_accel_cm_s2=Interval(150.0, 140.0, 160.0),
                               ir_robot_factor=Interval(0.8, 0.6, 1.0), motor_speed_scale=Interval(1.0, 0.8, 1.1))
    plain = dataclasses.replace(full, motor_speed_scale=None)
    d = draw_trial(plain, np.random.default_rng(3))
    env = fixed_at(full, d)
    write_envelope(env, tmp_path / "e.json")
    env = read_envelope(tmp_path / "e.json")
    assert env.ir_response == full.ir_response and env.motor_speed_scale == full.motor_speed_scale
    assert env.actuation_latency_s.low == env.actuation_latency_s.high == pytest.approx(d.actuation_latency_s)
    again = [draw_trial(dataclasses.replace(env, motor_speed_scale=None), np.random.default_rng(s))
             for s in range(5)]
    for a in again:
        assert dataclasses.replace(a, ir_phase_s=d.ir_phase_s) == d
    assert len({a.ir_phase_s for a in again}) == 5  # the phases are drawn afresh
    other = draw_trial(plain, np.random.default_rng(4))  # the envelope itself draws another point
    assert other.wheel_speed_cm_s != d.wheel_speed_cm_s and other.ir_robot_factor != d.ir_robot_factor
    with pytest.raises(ValueError, match="common factor"):
        fixed_at(full, draw_trial(full, np.random.default_rng(3)))


def test_an_envelope_at_its_estimates_draws_the_estimates(tmp_path):
    """`sim.envelope.at_estimates` (benchmarks/envelope_forecast.py --at-estimates): every draw of
    every robot is each interval's estimate, the ten speeds and the extensions included, and the
    document round-trips; the response table's band stays (each reading's noise). Truth: the
    definition, checked against the estimates read off the envelope by hand."""
    from sim.envelope import at_estimates

    full = dataclasses.replace(_extended(), actuation_accel_cm_s2=Interval(150.0, 140.0, 160.0),
                               ir_robot_factor=Interval(0.8, 0.6, 1.0), motor_speed_scale=Interval(1.0, 0.8, 1.1))
    env = at_estimates(full)
    write_envelope(env, tmp_path / "e.json")
    assert read_envelope(tmp_path / "e.json") == env and env.ir_response == full.ir_response
    for seed in range(5):
        d = draw_trial(env, np.random.default_rng(seed))
        assert d.wheel_speed_cm_s == {w: {c: iv.estimate for c, iv in full.motor_speed_cm_s[w].items()}
                                      for w in ("left", "right")}
        assert (d.actuation_latency_s, d.ir_latency_s, d.ir_max_range_cm) == (
            full.actuation_latency_s.estimate, full.ir_latency_s.estimate, full.ir_max_range_cm.estimate)
        assert (d.actuation_time_constant_s, d.ir_delay_s, d.ir_refresh_s) == (0.04, 0.15, 0.1)
        assert (d.actuation_accel_cm_s2, d.ir_robot_factor, d.motor_speed_scale) == (150.0, 0.8, 1.0)
        assert (d.brush_latency_s, d.brush_p_miss, d.brush_p_false) == (
            full.brush_latency_s.estimate, full.brush_p_miss.estimate, full.brush_p_false.estimate)


def test_the_incidence_exponent_round_trips_is_drawn_last_and_is_checked(tmp_path):
    """`ir.incidence_exponent` (docs/envelope.md): written and read back as given, absent unless
    given, drawn after every other draw (an envelope with it draws the same values for everything
    else, the speeds' common factor included), fixed by `fixed_at` and `at_estimates`, and an
    exponent outside [0, 4] refused naming the field. `wall_incidence` against the definition
    worked by hand: cos^p, seen while the estimate times it reaches the estimate at the range."""
    from sim.envelope import at_estimates, fixed_at, wall_incidence

    plain = dataclasses.replace(_extended(), motor_speed_scale=Interval(1.0, 0.8, 1.1))
    env = dataclasses.replace(plain, ir_incidence_exponent=Interval(1.0, 0.9, 1.2))
    write_envelope(env, tmp_path / "e.json")
    doc = json.loads((tmp_path / "e.json").read_text())
    assert doc["ir"]["incidence_exponent"] == {"estimate": 1.0, "low": 0.9, "high": 1.2}
    assert read_envelope(tmp_path / "e.json") == env
    assert "incidence_exponent" not in plain.to_json()["ir"]
    for seed in range(20):
        a, b = draw_trial(plain, np.random.default_rng(seed)), draw_trial(env, np.random.default_rng(seed))
        assert a.ir_incidence_exponent == 0.0 and 0.9 <= b.ir_incidence_exponent <= 1.2
        assert dataclasses.replace(b, ir_incidence_exponent=0.0) == a
    draw = draw_trial(dataclasses.replace(env, motor_speed_scale=None), np.random.default_rng(3))
    assert fixed_at(dataclasses.replace(env, motor_speed_scale=None), draw).ir_incidence_exponent == \
        Interval.fixed(draw.ir_incidence_exponent)
    assert at_estimates(env).ir_incidence_exponent == Interval.fixed(1.0)
    doc["ir"]["incidence_exponent"] = {"estimate": 5.0, "low": 5.0, "high": 5.0}
    with pytest.raises(EnvelopeError, match=r"e2.json: field ir.incidence_exponent .* within \[0, 4\]"):
        (tmp_path / "e2.json").write_text(json.dumps(doc))
        read_envelope(tmp_path / "e2.json")
    rows = perfect_preset().ir_response  # 255 at 5 cm, 204 at 20, 127.5 at 40, 51 at 60, 0 at 80
    assert wall_incidence(rows, 30.0, 1.0, 1.0, 50.0) == (1.0, True)
    assert wall_incidence(rows, 30.0, 0.5, 0.0, 50.0) == (1.0, True)
    f, seen = wall_incidence(rows, 30.0, 0.6, 1.0, 50.0)  # 165.75 * 0.6 = 99.45 >= 89.25
    assert f == pytest.approx(0.6) and seen
    f, seen = wall_incidence(rows, 30.0, 0.5, 1.0, 50.0)  # 82.9 < 89.25
    assert f == pytest.approx(0.5) and not seen
    assert wall_incidence(rows, 30.0, 0.25, 0.5, 50.0)[0] == pytest.approx(0.5)


def test_the_beam_half_angle_round_trips_is_drawn_last_and_is_checked(tmp_path):
    """`ir.beam_half_angle_deg` (docs/envelope.md): written and read back as given, absent unless
    given, drawn after every other draw (everything else draws the same values) and None when
    absent, fixed by `fixed_at`, and a half-angle outside [0, 45] refused naming the field."""
    from sim.envelope import fixed_at

    plain = dataclasses.replace(_extended(), ir_incidence_exponent=Interval(1.0, 0.9, 1.2))
    env = dataclasses.replace(plain, ir_beam_half_angle_deg=Interval(4.0, 2.0, 6.0))
    write_envelope(env, tmp_path / "e.json")
    doc = json.loads((tmp_path / "e.json").read_text())
    assert doc["ir"]["beam_half_angle_deg"] == {"estimate": 4.0, "low": 2.0, "high": 6.0}
    assert read_envelope(tmp_path / "e.json") == env
    assert "beam_half_angle_deg" not in plain.to_json()["ir"]
    for seed in range(20):
        a, b = draw_trial(plain, np.random.default_rng(seed)), draw_trial(env, np.random.default_rng(seed))
        assert a.ir_beam_half_angle_deg is None and 2.0 <= b.ir_beam_half_angle_deg <= 6.0
        assert dataclasses.replace(b, ir_beam_half_angle_deg=None) == a
    draw = draw_trial(dataclasses.replace(env, motor_speed_scale=None), np.random.default_rng(3))
    assert fixed_at(dataclasses.replace(env, motor_speed_scale=None), draw).ir_beam_half_angle_deg == \
        Interval.fixed(draw.ir_beam_half_angle_deg)
    doc["ir"]["beam_half_angle_deg"] = {"estimate": 50.0, "low": 50.0, "high": 50.0}
    with pytest.raises(EnvelopeError, match=r"e2.json: field ir.beam_half_angle_deg .* within \[0, 45\]"):
        (tmp_path / "e2.json").write_text(json.dumps(doc))
        read_envelope(tmp_path / "e2.json")


def test_the_incidence_signal_test_takes_the_response_as_never_rising_with_distance():
    """`signal_curve`: a measured table whose last row is above the one before it (100 at 40 cm,
    110 at 45) must not cut off a wall met almost square on short of a 45 cm range. Truth: by
    hand, the curve is 200, 100, 100; at 38 cm and 5 deg the signal is 105 * cos(5 deg) = 104.6,
    at least the 100 at the range: seen (with the raw row's 110 at the range it would be cut);
    at 40 cm, 100 * 0.996 is just below 100: cut."""
    from sim.envelope import ResponseRow, signal_curve, wall_incidence

    rows = (ResponseRow(20.0, 200.0, 190.0, 210.0), ResponseRow(40.0, 100.0, 90.0, 110.0),
            ResponseRow(45.0, 110.0, 100.0, 120.0))
    assert list(signal_curve(rows)) == [200.0, 100.0, 100.0]
    c5 = math.cos(math.radians(5.0))
    assert wall_incidence(rows, 38.0, c5, 1.0, 45.0)[1]
    assert not wall_incidence(rows, 40.0, c5, 1.0, 45.0)[1]
