"""What both twin worlds keep over time: pose history, delayed samples, commands after a dead time."""

from __future__ import annotations

import threading
from collections import deque
from typing import Any

import numpy as np


def delayed(hist: deque[tuple[float, np.ndarray]], t: float, default: np.ndarray) -> np.ndarray:
    """The newest sample of a time-ordered history taken at or before t (`default` if none)."""
    pick = default
    for ht, v in hist:
        if ht <= t:
            pick = v
        else:
            break
    return pick


def command_at(hist: deque[tuple[float, str, str]], t: float) -> tuple[str, str]:
    """The (left, right) motor words in force at time t (stop before the first)."""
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
        """Poses at an earlier time t (the newest recorded at or before it)."""
        with self.lock:
            out = {}
            for n, hist in self.pose_hist.items():
                pick = self.robots[n].pose
                for ht, p in reversed(hist):
                    if ht <= t:
                        pick = p
                        break
                out[n] = pick.copy()
            return out

    def readings(self, name: str) -> tuple[tuple[int, int, int, int], tuple[int, int, int, int], int]:
        return self.latest[name]
