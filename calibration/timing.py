"""Timing quality of a recording: the figures a trial records (`trial.timing`) and the gates on them.

A recording whose frames arrived late, in bursts or with gaps, or whose telemetry was lost or
whose board clock is uncertain, places the world wrongly in time; fits of latencies and speeds
from it are wrong without looking wrong. The trial records the figures and warns; `calibrate`
and `score` refuse such a recording unless told to accept it (`--accept-poor-timing`). The
thresholds are documented in docs/bench.md ("Timing quality").
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from calibration.errors import PoorTimingError

MIN_FPS_FRACTION = 0.90  # achieved frame rate against the camera's nominal one ...
MAX_MISSED_FRACTION = 0.01  # ... unless the camera's counter shows (nearly) every frame it served recorded
MAX_GAP_PERIODS = 6.0  # largest gap between recorded frames, in nominal frame periods
LONG_GAP_PERIODS = 3.0  # a gap this long (in frame periods) is a long one ...
MAX_LONG_GAP_FRACTION = 0.01  # ... and at most this fraction of the frame intervals may be long
MAX_DROPPED_FRACTION = 0.03  # frames grabbed but dropped because the writer could not keep up
MAX_TELEMETRY_LOSS = 0.05  # telemetry lines lost (gaps in seq) against lines sent
MAX_CLOCK_SD_S = 0.005  # uncertainty of a board time placed on the host clock


def window_gaps(t: Any, window: tuple[float, float]) -> np.ndarray:
    """The spans of the window (host times: while the programs ran) in which no frame was grabbed:
    between consecutive frames inside it, and from its start to its first frame and from its last
    frame to its end; the whole window when no frame is inside. A camera that stalls for the rest
    of a run, or a host that froze through it, leaves its gap at an edge of the window, which the
    frame intervals alone never show."""
    a = np.sort(np.asarray(t, float).ravel())
    lo, hi = float(window[0]), float(window[1])
    inside = a[(a >= lo) & (a <= hi)]
    return np.diff(np.concatenate(([lo], inside, [hi])))


def frames_problems(grab_t: Any, trial: Any, nominal_fps: float | None) -> list[str]:
    """The frame-gap gate computed again from a recording's own frame times (`grab_t`, host s)
    over `trial.run_t` .. `trial.stop_t`, whatever its stored figures say: figures written by an
    older trial (which measured gaps between the frames inside the run only) or another tool
    can miss a gap at the run's start or end. The nominal rate is the stored one, else the
    median frame interval. Empty when the recording has no run window or no frames."""
    run_t, stop_t = _num(trial, "run_t"), _num(trial, "stop_t")
    a = np.asarray(grab_t, float).ravel()
    if run_t is None or stop_t is None or stop_t <= run_t or len(a) < 2:
        return []
    if not nominal_fps:
        d_all = np.diff(np.sort(a))
        d_all = d_all[d_all > 0]
        if not len(d_all):
            return []
        nominal_fps = 1.0 / float(np.median(d_all))
    gaps = window_gaps(a, (run_t, stop_t))
    limit = MAX_GAP_PERIODS / nominal_fps
    k = int(np.argmax(gaps))
    if gaps[k] <= limit:
        return []
    start = float(np.sum(gaps[:k]))
    return [f"camera frames: none for {gaps[k]:.1f} s from {start:.1f} s into the {stop_t - run_t:.1f} s run "
            f"(more than {MAX_GAP_PERIODS:g} frame periods, {limit * 1000:.0f} ms)"]


def _num(d: Any, key: str) -> float | None:
    v = d.get(key) if isinstance(d, dict) else None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        return None
    return float(v)


def timing_problems(timing: Any) -> list[str]:
    """The gates a trial's `timing` figures fail, one short sentence each (empty: good timing)."""
    out: list[str] = []
    if not isinstance(timing, dict):
        return out
    cam = timing.get("camera", {})
    nominal = _num(cam, "nominal_fps")
    fps = _num(cam, "fps")
    served, missed = _num(cam, "served"), _num(cam, "missed")
    # a camera whose own frame counter shows every frame it served recorded ran slowly, it lost
    # nothing: each frame still has its true time (the gap gates below still apply)
    all_kept = served is not None and served > 0 and missed is not None and missed <= MAX_MISSED_FRACTION * served
    if nominal and fps is not None and fps < MIN_FPS_FRACTION * nominal and not all_kept:
        out.append(f"camera fps {fps:.1f} is below {MIN_FPS_FRACTION:.0%} of its nominal {nominal:.1f}")
    gap = _num(cam, "max_gap_s")
    if nominal and gap is not None and gap > MAX_GAP_PERIODS / nominal:
        out.append(f"camera max frame gap {gap * 1000:.0f} ms exceeds {MAX_GAP_PERIODS:g} frame periods "
                   f"({MAX_GAP_PERIODS / nominal * 1000:.0f} ms)")
    long_gaps, intervals = _num(cam, "long_gaps"), _num(cam, "intervals")
    if long_gaps is not None and intervals and long_gaps > MAX_LONG_GAP_FRACTION * intervals:
        out.append(f"camera had {long_gaps:.0f} frame gaps over {LONG_GAP_PERIODS:g} frame periods in {intervals:.0f} "
                   f"intervals (more than {MAX_LONG_GAP_FRACTION:.0%})")
    grabbed, dropped = _num(cam, "grabbed"), _num(cam, "dropped")
    if grabbed and dropped is not None and dropped > MAX_DROPPED_FRACTION * grabbed:
        out.append(f"camera dropped {dropped:.0f} of {grabbed:.0f} grabbed frames "
                   f"(more than {MAX_DROPPED_FRACTION:.0%}: the writer fell behind)")
    tel = timing.get("telemetry", {})
    for name, t in sorted(tel.items()) if isinstance(tel, dict) else []:
        loss = _num(t, "loss")
        if loss is not None and loss > MAX_TELEMETRY_LOSS:
            out.append(f"robot {name}: telemetry loss {loss:.1%} exceeds {MAX_TELEMETRY_LOSS:.0%}")
    clocks = timing.get("clocks", {})
    for name, c in sorted(clocks.items()) if isinstance(clocks, dict) else []:
        sd = _num(c, "sd_s")
        if sd is not None and sd > MAX_CLOCK_SD_S:
            out.append(f"robot {name}: board clock uncertainty {sd * 1000:.1f} ms exceeds "
                       f"{MAX_CLOCK_SD_S * 1000:.0f} ms")
        elif isinstance(c, dict) and c.get("pings") == 0:
            out.append(f"robot {name}: no clock ping answered")
    return out


def check_timing(meta: dict[str, Any], source: str, accept: bool, grab_t: Any = None) -> list[str]:
    """Refuse a recording with poor timing (PoorTimingError naming the first figure), or, with
    `accept`, return notes saying what was accepted. With `grab_t` (the recording's frame grab
    times, host s) the frame-gap gate is also computed from the frames themselves over the run
    (`frames_problems`). Recordings with neither `trial.timing` nor a run window (synthetic ones,
    or made before they were recorded) pass: nothing is known against them."""
    trial = meta.get("trial") if isinstance(meta, dict) else None
    timing = trial.get("timing") if isinstance(trial, dict) else None
    problems = timing_problems(timing)
    if grab_t is not None and isinstance(trial, dict):
        cam = timing.get("camera", {}) if isinstance(timing, dict) else {}
        if not any(p.startswith("camera max frame gap") for p in problems):
            problems += frames_problems(grab_t, trial, _num(cam, "nominal_fps"))
    if not problems:
        return []
    if not accept:
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise PoorTimingError(f"{source}: field trial.timing: {problems[0]}{more}; its times cannot be trusted")
    return [f"{source}: poor timing accepted: {p}" for p in problems]
