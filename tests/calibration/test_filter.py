"""The Kalman/RTS smoother: noise goes down, outliers are gated, headings stay wrapped."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from calibration.filter import FilterConfig, smooth

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)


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


def bursty(t: np.ndarray, seed: int = 0) -> np.ndarray:
    """Frame times as a busy host stamps them: now and then a run of 1-11 frames is read at once,
    up to 0.2 s late, each 0.5 ms after the last (true times otherwise)."""
    rng = np.random.default_rng(seed)
    rec = t.copy()
    i = 0
    while i < len(t):
        n = int(rng.integers(1, 12))
        if rng.random() < 0.3:
            last = t[min(i + n, len(t)) - 1]
            rec[i : i + n] = last + rng.uniform(0, 0.2) + np.arange(len(rec[i : i + n])) * 0.0005
        i += n
    return np.maximum.accumulate(rec + 1e-6 * np.arange(len(rec)))


def test_bursty_timestamps_do_not_make_absurd_speeds() -> None:
    """Truth: the analytic unicycle path above (30 and -15 cm/s, 2.5 rad/s = 143 deg/s turns),
    filmed at its true times but stamped in bursts. Without recognising the bursts the default
    (cv) filter reaches 4500 deg/s and 300 cm/s on such times; with them, speeds near the truth,
    even with the physical limits off."""
    t, x = unicycle(n=900)
    rng = np.random.default_rng(3)
    z = x[:, :3] + rng.normal(0, [0.2, 0.2, 0.01], (len(t), 3))
    rec = bursty(t)
    no_limits = {"max_speed_cm_s": 1e9, "max_turn_deg_s": 1e9}
    s = smooth(rec, z, FilterConfig(**no_limits))
    assert s.bursts > 100
    assert np.nanmax(np.abs(s.x[:, 4])) < math.radians(400)
    assert np.nanmax(np.abs(s.x[:, 3])) < 60.0
    blind = smooth(rec, z, FilterConfig(burst_fraction=0.0, **no_limits))
    assert np.nanmax(np.abs(blind.x[:, 4])) > math.radians(1000)  # the failure it prevents


@pytest.mark.parametrize("model", ["cv", "unicycle"])
def test_states_are_held_to_the_physical_limits(model: str) -> None:
    """Whatever the times (here ten times too fast: 300 cm/s, 25 rad/s), no smoothed state
    exceeds 150 cm/s or 720 deg/s, and the frames that reached a limit are counted."""
    t, x = unicycle(n=600)
    rng = np.random.default_rng(4)
    z = x[:, :3] + rng.normal(0, [0.2, 0.2, 0.01], (len(t), 3))
    wild = smooth(t / 10, z, FilterConfig(model=model, burst_fraction=0.0))
    assert np.nanmax(np.abs(wild.x[:, 4])) <= math.radians(720) + 1e-9
    assert np.nanmax(np.abs(wild.x[:, 3])) <= 150.0 + 1e-6
    assert wild.implausible > 0


@pytest.mark.parametrize("model", ["cv", "unicycle"])
def test_a_robot_first_seen_late_has_its_heading_from_then_on(model: str) -> None:
    """A marker the camera first sees some frames into the recording (a robot occluded, or a
    frame lost on a busy host at the start): the states before it are unknown, and the heading
    interpolated from then on must still be the path's. Truth: the analytic path above."""
    t, x = unicycle(seed=3)
    z = x[:, :3].copy()
    z[:12] = np.nan
    s = smooth(t, z, FilterConfig(model=model))
    assert np.isnan(s.x[:12]).all()
    q = np.linspace(t[12], t[-1], 400)
    at, sd = s.at(q)
    assert np.isfinite(at[:, :3]).all() and np.isfinite(sd[:, :3]).all()
    truth = np.interp(q, t, np.unwrap(x[:, 2]))
    err = np.angle(np.exp(1j * (at[:, 2] - truth)))
    assert np.percentile(np.abs(err), 95) < 0.1
    before, _ = s.at(np.array([t[0], t[5]]))
    assert np.isnan(before).all()
