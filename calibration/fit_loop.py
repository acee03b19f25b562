"""The control period a board actually runs, measured from its telemetry.

A controller's program senses, evaluates and sends its motor words once per loop, then pauses.
On a slow board the loop takes longer than the pause asks (the evaluation costs time), so the
simulator's control period is wrong by that much. The motor words can only change at loop
boundaries: the board times of the changes all lie on one grid t0 + k * L. Telemetry shows each
change between the last line with the old words and the first with the new ones; the period is
the longest L for which one such grid passes through (nearly) every change's interval, and its
interval is the spread of that L over windows of the record.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

GRID_MIN_S, GRID_MAX_S = 0.02, 0.6
MIN_CHANGES = 30  # fewer changes say nothing reliable about a loop
MIN_WINDOW_CHANGES = 15
FIT_SHARE = 0.9  # a period must explain this share of a window's changes (lost lines, odd stalls)


@dataclass
class LoopFit:
    """The measured loop period: estimate and the windows' spread (s), changes and windows used."""

    period_s: float
    low_s: float
    high_s: float
    changes: int
    windows: int
    per_run: list[float] = field(default_factory=list)


def change_times(board_ms: np.ndarray, left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Board times (s) of the motor-word changes (midway between the lines either side) and the
    half-width of each one's uncertainty (s)."""
    t = np.asarray(board_ms, float) / 1000.0
    lw, rw = np.asarray(left), np.asarray(right)  # command indices or motor words
    i = np.flatnonzero((lw[1:] != lw[:-1]) | (rw[1:] != rw[:-1]))
    return (t[i] + t[i + 1]) / 2, (t[i + 1] - t[i]) / 2


def _coverage(a: np.ndarray, w: np.ndarray, periods: np.ndarray, phases: int = 64) -> np.ndarray:
    """For each period, the largest fraction of the changes (each somewhere in [a, a + w]) that
    one grid t0 + k * period can explain (a grid point inside the change's interval)."""
    out = np.zeros(len(periods))
    phi = (np.arange(phases) + 0.5) / phases
    for i in range(0, len(periods), 256):  # bounded memory: 256 periods at a time
        L = periods[i : i + 256, None, None]
        s = ((a[None, None, :] - a[0]) % L) / L  # where each interval starts, in cycles
        f = w[None, None, :] / L + 1.0 / phases  # its width, plus the phase grid's resolution
        hit = (phi[None, :, None] - s) % 1.0 <= f
        out[i : i + 256] = hit.mean(axis=2).max(axis=1)
    return out


def _window_period(a: np.ndarray, w: np.ndarray, lo: float, hi: float) -> float | None:
    """The longest period that explains >= FIT_SHARE of one window's changes, refined to the best
    one near it; None when none does (no loop, or too few changes)."""
    if len(a) < MIN_WINDOW_CHANGES:
        return None
    span = max(float(a[-1] - a[0]), lo)
    # a period step that moves the last change's phase by < 1/20 cycle
    grid = [lo]
    while grid[-1] < hi:
        grid.append(grid[-1] + grid[-1] ** 2 / (20.0 * span))
    periods = np.array(grid)
    cov = _coverage(a, w, periods)
    ok = np.flatnonzero(cov >= FIT_SHARE)
    if len(ok) == 0:
        return None
    j = int(ok[-1])
    k0 = j  # the qualifying run of periods ending at j: its best one
    while k0 > 0 and cov[k0 - 1] >= FIT_SHARE:
        k0 -= 1
    seg = cov[k0 : j + 1]
    best = np.flatnonzero(seg >= seg.max() - 1e-9)
    return float(periods[k0 + int(best[len(best) // 2])])


def fit_loop_period(
    runs: list[tuple[np.ndarray, np.ndarray, np.ndarray]], *, window_s: float = 12.0, tolerance_s: float = 0.003
) -> LoopFit | None:
    """The loop period from (board_ms, motor_left, motor_right) telemetry of each robot run, or
    None when no period explains the changes.

    Telemetry lines come every P seconds, so any period up to P explains every change (each
    change's interval is P wide); only loops longer than the telemetry period can be seen, and
    the search starts just above the longest gap between lines. A run is cut into windows of
    about `window_s` each, all of one length (a 12.2 s trial is one window, not 12 s and a 0.2 s
    sliver whose changes would be lost), and each is fitted on its own (a loop whose compute time
    varies drifts against any one grid over a long record); the estimate is the windows' median
    and the interval their spread."""
    per_window: list[float] = []
    per_run: list[float] = []
    n = 0
    for board_ms, left, right in runs:
        t = np.asarray(board_ms, float) / 1000.0
        if len(t) < 3:
            continue
        mid, half = change_times(board_ms, left, right)
        a, w = mid - half - tolerance_s, 2 * half + 2 * tolerance_s
        lo = 2.05 * float(np.percentile(np.diff(t), 95))  # shorter loops alias (intervals too wide)
        mine = []
        k = max(1, int(round((t[-1] - t[0]) / window_s)))
        edges = np.linspace(t[0], t[-1], k + 1)
        edges[0], edges[-1] = -np.inf, np.inf  # the first and last windows hold every change to the ends
        for s0, s1 in zip(edges[:-1], edges[1:], strict=True):
            m = (a >= s0) & (a < s1)
            got = _window_period(a[m], w[m], lo, GRID_MAX_S)
            if got is not None:
                mine.append(got)
                n += int(m.sum())
        per_window += mine
        if mine:
            per_run.append(float(np.median(mine)))
    if n < MIN_CHANGES or not per_window:
        return None
    est = float(np.median(per_window))
    return LoopFit(est, float(min(per_window)), float(max(per_window)), n, len(per_window), per_run)
