"""Contest fitness (thesis Tables 3.8 / 3.9 and the experiment-1 form) from trajectories and events.

Takes plain arrays, not simulator state, so the bench scores real recordings with the same code.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FORMS = ("final", "exp1")


@dataclass(frozen=True, kw_only=True)
class FitnessBreakdown:
    """Both scores and the terms they are made of."""

    predator: float
    prey: float
    seconds: int
    stalking_seconds: int
    avoiding_seconds: int
    predator_moving_seconds: int
    prey_moving_seconds: int
    caught: bool
    catch_time_s: float | None


def second_marks(t_s: np.ndarray, interval_s: float = 1.0) -> np.ndarray:
    """Indices of the first sample at or after each whole evaluation interval (0, 1 s, 2 s, ...)."""
    t = np.asarray(t_s, dtype=float)
    if t.size == 0:
        return np.zeros(0, dtype=np.int64)
    n = int(np.floor((t[-1] - t[0]) / interval_s + 1e-9))
    targets = t[0] + interval_s * np.arange(n + 1)
    return np.searchsorted(t, targets - 1e-9)


def contest_fitness(t_s: np.ndarray, predator_xy: np.ndarray, prey_xy: np.ndarray,
                    catch_time_s: float | None, *, form: str = "final",
                    interval_s: float = 1.0) -> FitnessBreakdown:
    """Score one contest.

    Args:
        t_s: sample times (s) from the contest start, ascending (control steps).
        predator_xy, prey_xy: robot centres (cm), shape (N, 2), at those times; the samples
            end at the catch (or the trial's end).
        catch_time_s: when predator and prey touched, or None.
        form: "final" (Tables 3.8/3.9) or "exp1" (ch. 4.2).
        interval_s: evaluation interval (the thesis: every second = 10 control steps).

    Final form: predator +10 for a catch after the first 2 s (+2 within them), +0.1 per
    second it got > 1 cm closer to the prey, +0.01 per second it moved > 0.5 cm; prey +0.1
    per second uncaught, +0.1 per second it got > 1 cm further away, +0.01 per second it
    moved > 0.5 cm. Experiment 1: prey 0.1 per second alive, halved when caught; predator 10
    for a catch (x 0.5 within the first 5 s) plus 0.1 per stalking second.
    """
    if form not in FORMS:
        raise ValueError(f"form must be one of {FORMS}, got {form!r}")
    t = np.asarray(t_s, dtype=float)
    a = np.asarray(predator_xy, dtype=float).reshape(-1, 2)
    b = np.asarray(prey_xy, dtype=float).reshape(-1, 2)
    if not (len(t) == len(a) == len(b)):
        raise ValueError("t_s, predator_xy and prey_xy must have the same length")
    marks = second_marks(t, interval_s)
    dist = np.hypot(*(a[marks] - b[marks]).T) if marks.size else np.zeros(0)
    closer = np.diff(dist) < -1.0 if dist.size > 1 else np.zeros(0, bool)
    further = np.diff(dist) > 1.0 if dist.size > 1 else np.zeros(0, bool)
    pred_moved = np.hypot(*np.diff(a[marks], axis=0).T) > 0.5 if marks.size > 1 else np.zeros(0, bool)
    prey_moved = np.hypot(*np.diff(b[marks], axis=0).T) > 0.5 if marks.size > 1 else np.zeros(0, bool)
    seconds = max(0, marks.size - 1)
    caught = catch_time_s is not None
    t0 = float(t[0]) if t.size else 0.0
    if form == "final":
        pred = 0.1 * closer.sum() + 0.01 * pred_moved.sum()
        if caught:
            pred += 2.0 if catch_time_s - t0 <= 2.0 else 10.0  # type: ignore[operator]
        prey = 0.1 * seconds + 0.1 * further.sum() + 0.01 * prey_moved.sum()
    else:
        pred = 0.1 * closer.sum()
        if caught:
            pred += 10.0 * (0.5 if catch_time_s - t0 <= 5.0 else 1.0)  # type: ignore[operator]
        prey = 0.1 * seconds * (0.5 if caught else 1.0)
    return FitnessBreakdown(predator=float(round(pred, 10)), prey=float(round(prey, 10)), seconds=seconds,
                            stalking_seconds=int(closer.sum()), avoiding_seconds=int(further.sum()),
                            predator_moving_seconds=int(pred_moved.sum()),
                            prey_moving_seconds=int(prey_moved.sum()), caught=caught,
                            catch_time_s=catch_time_s)
