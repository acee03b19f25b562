"""What both twin worlds keep over time: pose history, delayed samples, commands after a dead time."""

from __future__ import annotations

import math
import threading
from collections import deque
from typing import Any

import numpy as np

# A world's times are sums of its steps, and a delay subtracted from one lands on an earlier
# step's time only to within rounding: "at or before t" holds to within this (s), so a sample or
# a command due exactly then is not held a whole step late (6-30 % of them were, at 100 Hz).
TIME_TOL_S = 1e-9


def delayed(hist: deque[tuple[float, np.ndarray]], t: float, default: np.ndarray) -> np.ndarray:
    """The newest sample of a time-ordered history taken at or before t (`default` if none)."""
    pick = default
    t += TIME_TOL_S
    for ht, v in hist:
        if ht <= t:
            pick = v
        else:
            break
    return pick


EXTRAPOLATE_S = 0.05


def _pose_at(hist: deque[tuple[float, np.ndarray]], t: float, current: np.ndarray) -> np.ndarray:
    """(x, y, yaw rad) at t from a time-ordered pose history (yaw interpolated the short way)."""
    if not hist:
        return current.copy()
    newer = None
    for ht, p in reversed(hist):
        if ht <= t:
            if newer is None:  # after the newest: carry on from the two newest
                if len(hist) < 2:
                    return p.copy()
                (t0, p0), (t1, p1) = hist[-2], hist[-1]
                if t1 <= t0:
                    return p1.copy()
                return _between(p0, p1, (min(t - t1, EXTRAPOLATE_S) + t1 - t0) / (t1 - t0))
            return _between(p, newer[1], (t - ht) / (newer[0] - ht) if newer[0] > ht else 0.0)
        newer = (ht, p)
    return hist[0][1].copy()  # before the oldest


def _between(a: np.ndarray, b: np.ndarray, f: float) -> np.ndarray:
    dyaw = (b[2] - a[2] + math.pi) % (2 * math.pi) - math.pi
    yaw = (a[2] + f * dyaw + math.pi) % (2 * math.pi) - math.pi
    return np.array([a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), yaw])


def command_at(hist: deque[tuple[float, str, str]], t: float) -> tuple[str, str]:
    """The (left, right) motor words in force at time t (stop before the first)."""
    t += TIME_TOL_S
    for ht, left, right in reversed(hist):
        if ht <= t:
            return left, right
    return "stop", "stop"


class PoseLog:
    """Thread-safe reads of a world's poses and readings (the world holds `lock`, `robots` with a
    `pose` each, `pose_hist` per robot and `latest` readings per robot)."""

    lock: threading.Lock
    robots: dict[str, Any]
    pose_hist: dict[str, deque[tuple[float, np.ndarray]]]
    latest: dict[str, tuple[tuple[int, int, int, int], tuple[int, int, int, int], int]]

    def poses(self) -> dict[str, np.ndarray]:
        with self.lock:
            return {n: r.pose.copy() for n, r in self.robots.items()}

    def poses_at(self, t: float) -> dict[str, np.ndarray]:
        """Poses at time t, from the world's steps: interpolated between the two around it, and
        carried on from the newest two (at most `EXTRAPOLATE_S`) when t is after the newest. The
        camera renders at its own times, between the world's steps (every 10 ms or more), and a
        pose held from the last step would show the world up to a step older than the frame
        says."""
        with self.lock:
            out = {}
            for n, hist in self.pose_hist.items():
                out[n] = _pose_at(hist, t, self.robots[n].pose)
            return out

    def readings(self, name: str) -> tuple[tuple[int, int, int, int], tuple[int, int, int, int], int]:
        return self.latest[name]
