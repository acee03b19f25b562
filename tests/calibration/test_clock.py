"""The board clock estimate from PING round trips (calibration.clock).

Truth: each test simulates a board clock with a known origin and drift, truncated to whole
milliseconds as a board reports it, and pings whose request and answer legs are delayed by
random, heavy-tailed amounts (a host busy at random moments). Nothing of the estimator is used
to make the data; the errors are checked against the known clock.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from calibration.clock import BoardClock, clock_from_json, fit_clock, from_arrivals

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)


def simulate(
    rng: np.random.Generator,
    *,
    t0: float,
    drift_ppm: float,
    n: int,
    span_s: float,
    busy: float = 0.3,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pings: host send times, board ms in the answer, host receive times. The board's clock reads
    (h - t0) / (1 + drift) seconds at host time h, truncated to the millisecond."""
    sends = t0 + 5.0 + np.sort(rng.uniform(0, span_s, n))

    def leg() -> np.ndarray:
        base = rng.uniform(0.0002, 0.0015, n)
        late = rng.random(n) < busy  # the host was busy: a long, one-sided delay
        return base + np.where(late, rng.exponential(0.03, n), 0.0)

    at_board = sends + leg()
    recv = at_board + leg()
    board_ms = np.floor((at_board - t0) / (1 + drift_ppm * 1e-6) * 1000.0)
    return sends, board_ms, recv


def true_host(t0: float, drift_ppm: float, board_ms: np.ndarray) -> np.ndarray:
    """The host time at the middle of each reported board millisecond."""
    return t0 + (board_ms + 0.5) / 1000.0 * (1 + drift_ppm * 1e-6)


def test_offset_is_within_a_millisecond_on_a_busy_host() -> None:
    rng = np.random.default_rng(1)
    t0 = 1234.567
    ts, bm, tr = simulate(rng, t0=t0, drift_ppm=0.0, n=60, span_s=10.0, busy=0.5)
    clock = fit_clock(ts, bm, tr)
    assert clock is not None
    probe = np.arange(5000, 16000, 50, dtype=float)
    err = clock.to_host(probe) - true_host(t0, 0.0, probe)
    assert np.abs(err).max() < 0.001
    # the median round trip is the busy host's, the filter used the short ones
    assert clock.rtt_median_s > 2 * clock.rtt_min_s
    assert clock.sd_s < 0.001


def test_a_crystal_drift_is_fitted_over_a_long_trial() -> None:
    rng = np.random.default_rng(2)
    t0, drift = 50.0, 80.0  # 80 ppm: 4.8 ms over a minute
    ts, bm, tr = simulate(rng, t0=t0, drift_ppm=drift, n=240, span_s=60.0)
    clock = fit_clock(ts, bm, tr)
    assert clock is not None
    assert clock.drift_ppm == pytest.approx(drift, abs=25)
    probe = np.linspace(bm.min(), bm.max(), 200)
    err = clock.to_host(probe) - true_host(t0, drift, probe)
    assert np.abs(err).max() < 0.0015
    # fitting the offset alone would be off by about half the drift's effect at the ends
    flat = BoardClock(offset_s=float(np.median(tr - bm / 1000.0)))
    assert np.abs(flat.to_host(probe) - true_host(t0, drift, probe)).max() > 0.002


def test_telemetry_arrivals_tighten_the_bounds() -> None:
    """Lines arrive after they are sampled: the fastest one bounds the offset from above."""
    rng = np.random.default_rng(3)
    t0 = 10.0
    ts, bm, tr = simulate(rng, t0=t0, drift_ppm=0.0, n=6, span_s=5.0, busy=1.0)  # every ping slow
    sample_ms = np.arange(5000, 10000, 50, dtype=float)
    arrive = true_host(t0, 0.0, sample_ms) + rng.uniform(0.0002, 0.0008, len(sample_ms))
    alone = fit_clock(ts, bm, tr)
    both = fit_clock(ts, bm, tr, arrive, sample_ms)
    assert alone is not None and both is not None
    assert both.sd_s < alone.sd_s
    assert abs(both.to_host(7000.0) - true_host(t0, 0.0, np.array([7000.0]))[0]) < 0.001


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    t0=st.floats(0.0, 1e6),
    busy=st.floats(0.0, 0.9),
    n=st.integers(3, 80),
)
def test_the_stated_uncertainty_covers_the_error(seed: int, t0: float, busy: float, n: int) -> None:
    """Whatever the load, the truth lies within a few standard uncertainties (bounds never cross)."""
    rng = np.random.default_rng(seed)
    ts, bm, tr = simulate(rng, t0=t0, drift_ppm=0.0, n=n, span_s=8.0, busy=busy)
    clock = fit_clock(ts, bm, tr)
    assert clock is not None and math.isfinite(clock.sd_s)
    err = float(clock.to_host(bm.mean()) - true_host(t0, 0.0, np.array([bm.mean()]))[0])
    assert abs(err) <= 2 * math.sqrt(3) * clock.sd_s + 1e-6


def test_no_pings_no_clock_and_the_json_round_trip() -> None:
    assert fit_clock(np.zeros(0), np.zeros(0), np.zeros(0)) is None
    env = from_arrivals(np.array([10.2, 10.31]), np.array([200, 300]))
    assert env.method == "arrivals" and env.offset_s == pytest.approx(10.0)
    rng = np.random.default_rng(4)
    clock = fit_clock(*simulate(rng, t0=3.0, drift_ppm=30.0, n=100, span_s=40.0))
    assert clock is not None
    back = clock_from_json(clock.to_json())
    assert back is not None
    assert back.to_host(12345.0) == pytest.approx(float(clock.to_host(12345.0)), abs=1e-8)
    with pytest.raises(ValueError, match="offset_s"):
        clock_from_json({"offset_s": "soon"})
    with pytest.raises(ValueError, match="not a clock"):
        clock_from_json({"offset_s": 1.0, "drift_ppm": 5e6})
