"""The brush error rates leave out samples whose wire tip is within the guard of a surface.

Truth: a world written here in closed form. A robot drives square at a wall, stops with its wire's
tip 0.05 cm inside the wall for 12 s, backs off and comes again to press 5 cm in for a minute. The
world's switch closes only when the tip is past the wall by more than 0.3 cm (a wire bends a
little before it closes), and misses 5 % of the samples while it does, seeded. At the stop the
tracks' geometry says "touching" and the switch says open, sample after sample: counted, the stop
makes p_miss several times the truth; left out (as undecided), p_miss is the world's 5 %."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from calibration.fit_motion import RobotRun
from calibration.fit_sensors import BRUSH_GUARD_CM, fit_brush, wilson
from calibration.recording import SensorMount
from calibration.synth import _as_recording, protocol_scene
from tests.calibration.synthetic import truth

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)

WIRE = SensorMount("Brush1", "brush", (8.0, 0.0), 0.0, 20.0)  # straight ahead, tip 28 cm before the centre
P_MISS, CLOSES_PAST_CM, DT = 0.05, 0.3, 0.05


class _Track:
    def __init__(self, t: np.ndarray, x: np.ndarray) -> None:
        self.t, self.x = t, x

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        out = np.column_stack([np.interp(t, self.t, self.x[:, j]) for j in range(self.x.shape[1])])
        out[(t < self.t[0]) | (t > self.t[-1])] = np.nan
        return out, np.zeros_like(out)


class _Tracks:
    def __init__(self, smoothed: dict[str, _Track]) -> None:
        self.smoothed = smoothed

    def at(self, robot: str, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.smoothed[robot].at(t)


def _world(seed: int) -> tuple[RobotRun, int, int]:
    rec = _as_recording(protocol_scene(truth(), "bump"))
    pred = dataclasses.replace(rec.robots["pred"], sensors=(WIRE,))
    rec = dataclasses.replace(rec, robots={**rec.robots, "pred": pred})
    wall = rec.arena_cm[0]
    tip_reach = WIRE.pos_cm[0] + WIRE.length_cm
    # the tip's depth past the wall over time: approach, 12 s stopped 0.05 cm in, back off, 58 s pressed 5 cm in
    t = np.arange(0.0, 90.0, DT)
    depth = np.interp(t, [0, 4, 16, 18, 22, 26, 84, 86, 90], [-20, 0.05, 0.05, -15, -15, 5, 5, -15, -15])
    x = np.column_stack([wall - tip_reach + depth, np.full_like(t, 100.0), np.zeros_like(t),
                         np.zeros_like(t), np.zeros_like(t)])
    prey = np.column_stack([np.full_like(t, 60.0), np.full_like(t, 60.0), np.zeros_like(t),
                            np.zeros_like(t), np.zeros_like(t)])
    rng = np.random.default_rng(seed)
    closed = depth > CLOSES_PAST_CM
    switch = np.where(closed, rng.random(len(t)) >= P_MISS, False)
    brush = np.zeros((len(t), 4), np.int64)
    brush[:, WIRE.channel] = switch
    tel = SimpleNamespace(board_ms=t * 1000.0, brush=brush)
    run = RobotRun(rec, "pred", tel, _Tracks({"pred": _Track(t, x), "prey": _Track(t, prey)}))  # type: ignore[arg-type]
    stopped = int(((t >= 4) & (t <= 16)).sum())
    return run, stopped, int(closed.sum())


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_wire_stopped_at_the_wall_is_not_counted_as_misses(seed: int) -> None:
    run, stopped, closed = _world(seed)
    fit = fit_brush([run])
    assert fit is not None and fit.latency_s < 0.03  # the world has no latency
    est, misses, n = fit.p_miss
    lo, hi = wilson(misses, n, z=3.29)  # 99.9 %: the seeds' draws are not to fail it
    assert n > 1000 and lo <= P_MISS <= hi, fit.p_miss
    assert fit.undecided >= stopped  # the whole stop is undecided
    assert n <= closed  # counted touching only where the world's switch was closed
    # without the guard the stop's samples count: p_miss is several times the world's
    raw = fit_brush([run], guard_cm=0.0)
    assert raw is not None and raw.p_miss[0] > 3 * P_MISS and raw.undecided == 0
    assert BRUSH_GUARD_CM == fit.guard_cm == 1.0
