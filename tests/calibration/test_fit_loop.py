"""The control period measured from telemetry (calibration.fit_loop).

Truth: analytic loop grids sampled by telemetry lines in the first tests; in the last, the board
emulator in its own process, whose loop is `(send main 10)` x 10 ms ticks plus its step cost
(firmware_cpl.board's documented semantics; the estimator shares no code with it)."""

from __future__ import annotations

import subprocess
import time

import numpy as np
import pytest

from calibration.fit_loop import fit_loop_period
from firmware_cpl import protocol as p
from firmware_cpl.host import BoardLink

from ..conftest import DATA, gapbench_cmd, stop_process


def sampled(loop_s: float, telemetry_s: float, seconds: float, seed: int) -> tuple[np.ndarray, ...]:
    """Telemetry lines every telemetry_s (random phase, 2 ms jitter) of motor words that change at
    random loops of a loop_s grid (about half of them)."""
    rng = np.random.default_rng(seed)
    loops = np.arange(rng.uniform(0, loop_s), seconds, loop_s)
    words = rng.integers(0, 5, (len(loops), 2))
    same = rng.random(len(loops)) < 0.5
    for i in np.flatnonzero(same)[1:]:
        words[i] = words[i - 1]
    t = np.arange(rng.uniform(0, telemetry_s), seconds, telemetry_s)
    t = np.sort(t + rng.normal(0, 0.002, len(t)))
    k = np.clip(np.searchsorted(loops, t, side="right") - 1, 0, None)
    return np.round(t * 1000), words[k, 0], words[k, 1]


@pytest.mark.parametrize(("loop_s", "telemetry_s"), [(0.105, 0.025), (0.13, 0.05), (0.2, 0.05), (0.31, 0.05)])
def test_a_loop_longer_than_two_telemetry_periods_is_measured(loop_s, telemetry_s):
    fit = fit_loop_period([sampled(loop_s, telemetry_s, 40, 1), sampled(loop_s, telemetry_s, 40, 2)])
    assert fit is not None
    assert abs(fit.period_s - loop_s) < 0.001
    assert fit.low_s <= loop_s + 0.001 and fit.high_s >= loop_s - 0.001


def test_a_quick_trials_changes_are_all_counted():
    """Two 12.3 s runs (a quick trial's length) on a 0.1 s loop, each with 15 changes, one of them
    after 12 s: each run is one window of 15 changes, 30 in all, which is what the fit asks for.
    Cut into 12 s windows and a 0.3 s sliver, each run had only 14 in its window, and no period
    was found. Truth: the analytic grid."""
    runs = []
    for seed in (5, 6):
        rng = np.random.default_rng(seed)
        t = np.arange(0.0, 12.3, 0.02) + rng.uniform(0, 0.02)
        at = np.sort(rng.choice(np.arange(1, 119), 14, replace=False)) * 0.1 + 0.013  # on the grid
        at = np.append(at, 12.213)  # the 15th, after 12 s
        words = np.searchsorted(at, t, side="right") % 5  # a new word at each change
        runs.append((np.round(t * 1000), words, (words + 1) % 5))
    fit = fit_loop_period(runs)
    assert fit is not None and fit.changes == 30 and fit.windows == 2
    assert abs(fit.period_s - 0.1) < 0.001


def test_no_loop_no_period():
    """Changes at random times (no loop) and too few changes give no period, not a guess."""
    rng = np.random.default_rng(3)
    t = np.arange(0, 40, 0.05)
    words = np.cumsum(rng.random(len(t)) < 0.2) % 5  # changes at random lines
    assert fit_loop_period([(np.round(t * 1000), words, words)]) is None
    few = sampled(0.13, 0.05, 2.0, 4)
    assert fit_loop_period([few]) is None


def test_a_slow_board_loops_at_its_step_cost(tmp_path):
    """A board whose every step costs 30 ms of compute runs a 100 ms controller loop every 130 ms."""
    prog = tmp_path / "p.cpl"
    r = subprocess.run(gapbench_cmd() + ["compile", str(DATA / "standard-predator-20.xml"), "--out", str(prog)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    rng = np.random.default_rng(5)
    rows = ["t_ms,ir1,ir2,ir3,ir4,b1,b2,b3,b4,hall"]
    for t_ms in range(0, 20000, 7):  # readings that change faster than the loop
        rows.append(",".join(map(str, [t_ms, *rng.integers(0, 256, 4), *rng.integers(0, 2, 4), 0])))
    script = tmp_path / "s.csv"
    script.write_text("\n".join(rows) + "\n")
    proc = subprocess.Popen(gapbench_cmd() + ["board", "serve", "--pty", "--sensors", str(script),
                                              "--step-cost-ms", "30", "--runtime", "emulator"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        url = proc.stdout.readline().strip()
        assert url, proc.stderr.read()
        seen: list = []
        with BoardLink(url, on_line=seen.append) as link:
            link.upload(prog.read_bytes())
            link.ok(p.Telemetry(25), "TELEMETRY")
            link.ok(p.Run(), "RUN")
            deadline = time.monotonic() + 12.0
            while time.monotonic() < deadline:
                line = link.read_line(deadline)
                if line is not None:
                    seen.append(line)
            link.ok(p.Stop(), "STOP")
    finally:
        stop_process(proc)
    tel = [x for x in seen if isinstance(x, p.TelemetryLine)]
    assert len(tel) > 300
    arr = np.array([(x.board_ms, x.motor_left, x.motor_right) for x in tel])
    fit = fit_loop_period([(arr[:, 0], arr[:, 1], arr[:, 2])])
    assert fit is not None and abs(fit.period_s - 0.130) < 0.002, fit
