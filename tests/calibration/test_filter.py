"""The Kalman/RTS smoother: noise goes down, outliers are gated, headings stay wrapped."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from calibration.filter import FilterConfig, smooth


def unicycle(n: int = 300, dt: float = 1 / 30, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A path with speed and turn steps: times and true (x, y, yaw, v, w)."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(np.full(n, dt) + rng.uniform(-0.002, 0.002, n))
    v = np.where((np.arange(n) // 60) % 2 == 0, 30.0, -15.0)
    w = np.where((np.arange(n) // 45) % 3 == 0, 2.5, 0.0)
    x = np.zeros((n, 5))
    x[0] = [100, 100, 3.0, v[0], w[0]]
    for k in range(1, n):
        h = t[k] - t[k - 1]
        th = x[k - 1, 2] + w[k - 1] * h / 2
        x[k] = [
            x[k - 1, 0] + v[k - 1] * math.cos(th) * h,
            x[k - 1, 1] + v[k - 1] * math.sin(th) * h,
            x[k - 1, 2] + w[k - 1] * h,
            v[k],
            w[k],
        ]
    x[:, 2] = (x[:, 2] + np.pi) % (2 * np.pi) - np.pi
    return t, x


@pytest.mark.parametrize("model", ["cv", "unicycle"])
def test_smoothing_reduces_position_noise_and_recovers_speed(model: str) -> None:
    t, x = unicycle()
    rng = np.random.default_rng(1)
    z = x[:, :3] + rng.normal(0, [0.3, 0.3, 0.02], (len(t), 3))
    s = smooth(t, z, FilterConfig(pos_sd_cm=0.3, yaw_sd_rad=0.02, model=model))
    raw = np.hypot(*(z[:, :2] - x[:, :2]).T)
    err = np.hypot(*(s.x[:, :2] - x[:, :2]).T)
    assert np.median(err) < 0.8 * np.median(raw)
    steady = np.abs(np.diff(x[:, 3], prepend=x[0, 3])) == 0  # away from the speed steps
    steady &= np.convolve(~steady, np.ones(15), "same") == 0
    # per frame the speed is noisy (0.3 cm of noise per 33 ms frame), but unbiased: what the motor
    # fit averages over a steady segment is right
    assert abs(float(np.mean(s.x[steady, 3] - x[steady, 3]))) < 0.5
    assert np.median(np.abs(s.x[steady, 3] - x[steady, 3])) < 5.0
    assert np.all((s.x[:, 2] >= -np.pi) & (s.x[:, 2] < np.pi))


@pytest.mark.parametrize("model", ["cv", "unicycle"])
def test_outliers_are_gated_and_gaps_bridged(model: str) -> None:
    t, x = unicycle(seed=2)
    z = x[:, :3].copy()
    z[50] += [40.0, -30.0, 0.0]  # a misdetection far away
    z[120:135] = np.nan  # an occlusion
    s = smooth(t, z, FilterConfig(model=model))
    assert s.gated >= 1 and not s.used[50] and not s.used[125]
    assert np.hypot(*(s.x[50, :2] - x[50, :2])) < 1.0
    assert np.max(np.hypot(*(s.x[120:135, :2] - x[120:135, :2]).T)) < 3.0


def test_unknown_model_is_refused() -> None:
    with pytest.raises(ValueError, match="motion model"):
        smooth(np.arange(3.0), np.zeros((3, 3)), FilterConfig(model="bicycle"))


@settings(max_examples=25, deadline=None)
@given(
    st.lists(st.tuples(st.floats(-300, 300), st.floats(-300, 300), st.floats(-10, 10)), min_size=2, max_size=40),
    st.sampled_from(["cv", "unicycle"]),
)
# a re-initialisation on the last sample, at a yaw outside [-pi, pi) (found by hypothesis in a fresh clone)
@example([(0.0, 9.0, 0.0)] + [(0.0, 0.0, 0.0)] * 14 + [(0.0, 0.0, 4.0)], "unicycle")
def test_any_pose_sequence_gives_finite_wrapped_output(rows: list[tuple[float, float, float]], model: str) -> None:
    z = np.array(rows)
    t = np.arange(len(z)) / 30
    s = smooth(t, z, FilterConfig(model=model))
    assert np.isfinite(s.x).all() and np.isfinite(s.P).all()
    assert np.all(np.abs(s.x[:, 2]) <= np.pi + 1e-9)
    est, sd = s.at(t[:-1] + 1 / 60)
    assert np.isfinite(est).all() and (sd >= 0).all()
