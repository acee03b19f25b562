"""Noise envelope: file round trip, bad files refused naming the field, sampling per the spec."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sim.envelope import (
    DelayLine,
    EnvelopeError,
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
