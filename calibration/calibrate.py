"""Calibration: track recordings, run every fit, and assemble the envelope (unfitted aspects from a prior)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from calibration.errors import CalibrationError, RecordingError
from calibration.fit_loop import LoopFit, fit_loop_period
from calibration.fit_motion import (
    LatencyFit,
    MotorFit,
    RobotRun,
    SpeedDrift,
    at_reference_charge,
    fit_actuation_latency,
    fit_motor_speeds,
    make_run,
    speed_drift,
)
from calibration.fit_sensors import (
    INCIDENCE_MIN_SLANTED,
    INCIDENCE_SLANTED_DEG,
    SQUARE_ON_DEG,
    BrushFit,
    IrFit,
    RangeBin,
    fit_brush,
    fit_ir,
    wilson,
)
from calibration.protocols import PROTOCOLS
from calibration.recording import Recording, read_recording
from calibration.sanity import find_problems, from_prior
from calibration.timing import check_timing
from calibration.track import TrackConfig, Tracks, track_recording
from sim.envelope import (
    ACCEL_MIN_CM_S2,
    COMMANDS,
    INCIDENCE_EXPONENT_MAX,
    ROBOT_FACTOR_MAX,
    SPEED_SCALE_RANGE,
    WHEELS,
    Envelope,
    Interval,
    ResponseRow,
    thesis_preset,
)

INITIAL_LATENCY_S = 0.3  # assumed while speeds are first fitted (segments then start late enough)


@dataclass
class Calibration:
    """The fitted envelope and everything behind it (for the report)."""

    envelope: Envelope
    recordings: list[Recording]
    tracks: list[Tracks]
    runs: list[RobotRun]
    motor: MotorFit
    actuation: LatencyFit | None
    ir: IrFit | None
    brush: BrushFit | None
    notes: list[str] = field(default_factory=list)


def _widen(
    lo: float, est: float, hi: float, margin: float, floor: float | None = None, ceil: float | None = None
) -> Interval:
    pad = margin * abs(est)
    lo, hi = min(lo, est) - pad, max(hi, est) + pad
    if floor is not None:
        lo = max(lo, floor)
    if ceil is not None:
        hi = min(hi, ceil)
    r = lambda v: round(float(v), 4)  # noqa: E731
    return Interval(r(est), r(min(lo, est)), r(max(hi, est)))


def _cm(v: float) -> float | None:
    return round(float(v), 2) if np.isfinite(v) else None


def _inliers(vals: list[float], k: float = 4.0, floor: float = 0.5) -> list[float]:
    """Values within k robust standard deviations (MAD, at least `floor`) of the median."""
    if len(vals) < 3:
        return list(vals)
    a = np.asarray(vals)
    med = float(np.median(a))
    sd = max(1.4826 * float(np.median(np.abs(a - med))), floor)
    return [float(v) for v in a if abs(v - med) <= k * sd]


def _control_period(
    env: Envelope, runs: list[RobotRun], margin: float, notes: list[str]
) -> tuple[Envelope, LoopFit | None]:
    """The control period the boards ran, from the motor-word changes of recordings of controllers
    (calibration scripts hold each command for seconds: they show no loop); else the prior's."""
    loops = [r for r in runs if r.rec.protocol not in PROTOCOLS]
    planned = env.control_period_s.estimate
    if not loops:
        notes.append("control_period_s: no recording of a controller (calibration scripts do not loop); from the prior")
        return env, None
    fit = fit_loop_period([(r.tel.board_ms, r.tel.motor_left, r.tel.motor_right) for r in loops])
    if fit is None:
        notes.append(
            "control_period_s: the motor-word changes show no loop longer than two telemetry periods; from the prior"
        )
        return env, None
    slow = fit.period_s / planned - 1
    notes.append(
        f"control_period_s: {fit.period_s:.4f} s measured from {fit.changes} motor-word changes in {fit.windows} "
        f"windows (planned {planned:g} s: the boards loop {slow * 100:+.0f} %)"
    )
    return replace(env, control_period_s=_widen(fit.low_s, fit.period_s, fit.high_s, margin, floor=0.0)), fit


def calibrate(
    paths: list[str],
    *,
    prior: Envelope | None = None,
    margin: float = 0.05,
    robot: str | None = None,
    track_cfg: TrackConfig | None = None,
    progress: Callable[[str, int, int], None] | None = None,
    tracks: list[Tracks] | None = None,
    accept_poor_timing: bool = False,
    allow_prior: bool = False,
) -> Calibration:
    """Fit an envelope from recording directories.

    Args:
        paths: recording directories (each validated per `gapbench.recording/1`).
        prior: where unfitted aspects come from (default: the thesis preset).
        margin: each fitted interval is widened on both sides by this fraction of its estimate.
        robot: fit one robot's data only (the envelope then names it); default all robots pooled.
        tracks: already computed tracks, one per path (skips tracking).
        accept_poor_timing: fit recordings whose timing fails the gates (calibration.timing)
            instead of refusing them (PoorTimingError); each is noted.
        allow_prior: an aspect that fails the sanity checks (calibration.sanity: an impossible
            value, too few samples) is taken from the prior with a note, instead of refusing
            the whole calibration (CalibrationError naming the aspect).
    """
    prior = prior or thesis_preset()
    if margin < 0:
        raise CalibrationError(f"margin = {margin}: must be >= 0")
    recs = [read_recording(p) for p in paths]
    notes: list[str] = [n for r in recs for n in check_timing(r.meta, str(r.path), accept_poor_timing, r.grab_t)]
    if robot is not None:
        for r in recs:
            if robot not in r.robots:
                raise RecordingError(
                    f"{r.path / 'recording.json'}: field robots = {sorted(r.robots)}: no robot named {robot!r}"
                )
    all_tracks = []
    for i, rec in enumerate(recs):
        if tracks is not None:
            all_tracks.append(tracks[i])
            continue
        cb = (lambda k, n, name=rec.path.name: progress(name, k, n)) if progress else None
        all_tracks.append(track_recording(rec, track_cfg, cb))
    runs = [
        make_run(rec, name, tr)
        for rec, tr in zip(recs, all_tracks, strict=True)
        for name in rec.robots
        if (robot is None or name == robot) and len(rec.telemetry[name].t) > 0
    ]
    env, motor, actuation, segments = _drive(prior, runs, margin, notes)
    env, ir = _ir(env, prior, runs, margin, notes)
    env, brush = _brush(env, runs, margin)
    counts = {
        "motor": segments,
        "actuation": len(actuation.per_change) if actuation is not None else 0,
        "ir": ir.samples if ir is not None else 0,
        "brush": brush.p_miss[2] if brush is not None else 0,
    }
    fitted = {a for a, f in (("ir", ir), ("brush", brush), ("actuation", actuation)) if f is not None}
    problems = find_problems(env, counts, fitted)
    if problems and not allow_prior:
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise CalibrationError(f"{problems[0]}{more}: not written")
    for pr in problems:
        env = from_prior(env, prior, pr.aspect)
        notes.append(f"{pr}; from the prior")
    env, loop = _control_period(env, runs, margin, notes)
    fit = _fit_record(recs, all_tracks, prior, margin, notes, motor, actuation, ir, brush, loop)
    env = replace(env, robot=robot, unmodelled={}, fit=fit)
    return Calibration(env, recs, all_tracks, runs, motor, actuation, ir, brush, notes)


def _telemetry_period(runs: list[RobotRun]) -> float:
    return float(np.median(np.concatenate([np.diff(r.sample_t) for r in runs if len(r.sample_t) > 1])))


# with this many kept segments of a wheel and command, its interval is their 5th-95th percentile
# (contest recordings: hundreds of segments, whose extremes are pushes at the other robot, which
# the Hall sensor does not see, and slips); with fewer, their whole range
SPREAD_MIN_SEGMENTS = 20


def _drive(
    prior: Envelope, runs: list[RobotRun], margin: float, notes: list[str]
) -> tuple[Envelope, MotorFit, LatencyFit | None, dict[str, dict[str, int]]]:
    """Wheel speeds and actuation timing: a first speed pass with a generous latency, then the
    latency (and the transient's shape), then the final speed pass after it."""
    env = prior
    motor = fit_motor_speeds(runs, INITIAL_LATENCY_S)
    first = motor.per_command()
    speed_est = {
        w: {
            c: (float(np.median(first[w][c])) if first[w][c] else prior.motor_speed_cm_s[w][c].estimate)
            for c in COMMANDS
        }
        for w in WHEELS
    }
    actuation = fit_actuation_latency(runs, speed_est)
    if actuation is not None and actuation.verdict():
        notes.append(f"actuation: {actuation.verdict()}")
    if actuation is not None:
        # the dead time of the transient model the envelope holds: the ramp where it explains the
        # changes better than the lag (an acceleration limit, envelope extension), else the lag
        dead, spread, _ = actuation.held_dead_time  # the interval: the runs' own dead times, or changes'
        motor = fit_motor_speeds(runs, max(dead, 0.0))
        p10, p90 = np.percentile(spread, [10, 90]) if spread else (dead, dead)
        env = replace(env, actuation_latency_s=_widen(p10, dead, p90, margin, floor=0.0))
        if actuation.ramp:  # the wheels' acceleration limit after the dead time, without a lag
            a = actuation.accel_cm_s2
            env = replace(env, actuation_time_constant_s=None,
                          actuation_accel_cm_s2=_widen(a, a, a, margin, floor=ACCEL_MIN_CM_S2))
        elif actuation.time_constant_s > 0:  # the wheels' lag after the dead time (envelope extension)
            tau = actuation.time_constant_s
            env = replace(env, actuation_time_constant_s=_widen(tau, tau, tau, margin, floor=0.0),
                          actuation_accel_cm_s2=None)
        else:  # fitted without a transient: a prior's lag or ramp does not apply
            env = replace(env, actuation_time_constant_s=None, actuation_accel_cm_s2=None)
    env, segments = speed_envelope(env, prior, motor, margin, notes)
    if env.motor_speed_scale is not None:
        env = replace(env, motor_speed_scale_shared=charged_together(runs, speed_drift(motor), notes))
    return env, motor, actuation, segments


SHARED_CHARGE_GAP = 0.02  # the robots' charges this close (relative speed) in every recording: drawn together


def uptime_gaps_min(runs: list[RobotRun]) -> list[float]:
    """Per recording with two or more robots, how far apart their boards' uptimes were (minutes):
    the spread of their clocks' offsets on the host's clock (a board's uptime is host time minus
    its offset, so two boards started together have the same)."""
    by_rec: dict[int, list[float]] = {}
    for r in runs:
        by_rec.setdefault(id(r.rec), []).append(float(r.clock.offset_s))
    return [(max(v) - min(v)) / 60.0 for v in by_rec.values() if len(v) >= 2]


def charged_together(runs: list[RobotRun], drift: SpeedDrift | None, notes: list[str]) -> bool:
    """Whether a contest's robots should draw the speeds' common factor together
    (`motor_speed_scale_shared`): in every recording with two robots their boards' uptimes were
    so close that, at the fitted drift, their charges differed by at most SHARED_CHARGE_GAP. With
    no such recording nothing says so, and each robot draws its own."""
    gaps = uptime_gaps_min(runs)
    if drift is None or not gaps:
        return False
    worst = max(gaps) * abs(drift.per_min)
    if worst > SHARED_CHARGE_GAP:
        notes.append(f"motor_speed_scale: each robot draws its own factor: in {len(gaps)} recordings with two robots "
                     f"the boards' uptimes were up to {max(gaps):.1f} min apart, {worst * 100:.1f} % of speed "
                     "at the fitted drift")
        return False
    notes.append(f"motor_speed_scale_shared: the robots draw one factor together: in {len(gaps)} recordings with "
                 f"two robots their boards' uptimes were at most {max(gaps) * 60:.0f} s apart ({worst * 100:.2f} % "
                 "of speed at the fitted drift), as batteries charged together run down together")
    return True


def speed_envelope(env: Envelope, prior: Envelope, motor: MotorFit, margin: float, notes: list[str]
                   ) -> tuple[Envelope, dict[str, dict[str, int]]]:
    """`env` with the wheel speeds' intervals (and their common factor, when the speeds drift with
    uptime) from the steady segments, and the segments kept per wheel and command."""
    drift = speed_drift(motor)
    if drift is not None and drift.verdict():
        notes.append(str(drift.verdict()))
    env, per = _speed_basis(env, motor, drift)
    speeds: dict[str, dict[str, Interval]] = {}
    segments: dict[str, dict[str, int]] = {w: {} for w in WHEELS}
    for w in WHEELS:
        speeds[w] = {}
        for c in COMMANDS:
            vals = _inliers(per[w][c])
            if len(vals) < len(per[w][c]):
                notes.append(
                    f"motor_speed_cm_s.{w}.{c}: {len(per[w][c]) - len(vals)} of {len(per[w][c])} segments "
                    "rejected as outliers (e.g. pushing a wall)"
                )
            segments[w][c] = len(vals)
            if len(vals) >= SPREAD_MIN_SEGMENTS:  # many segments: their extremes are pushes and slips
                lo, hi = (float(v) for v in np.percentile(vals, [5, 95]))
                speeds[w][c] = _widen(lo, float(np.median(vals)), hi, margin)
            elif vals:
                speeds[w][c] = _widen(min(vals), float(np.median(vals)), max(vals), margin)
            else:  # checked by the sanity checks: too few segments
                speeds[w][c] = prior.motor_speed_cm_s[w][c]
    return replace(env, motor_speed_cm_s=speeds), segments


def _speed_basis(env: Envelope, motor: MotorFit, drift: SpeedDrift | None
                 ) -> tuple[Envelope, dict[str, dict[str, list[float]]]]:
    """The segments' speeds the intervals are taken from, and the envelope with its common speed
    factor (envelope extension `motor_speed_scale`). Where the speeds drift with the boards'
    uptime, as a battery running down makes them, each segment's speeds are taken back to the
    drift's reference uptime and the factor spans the drift over the segments' uptimes: a robot
    then draws one charge per trial for both wheels and every command, instead of each speed its
    own point in the whole span (two wheels at opposite ends of it turn a robot that drives
    straight). Without a clear drift the speeds are as measured and there is no factor."""
    if drift is None or not drift.significant:
        return replace(env, motor_speed_scale=None, motor_speed_scale_shared=False), motor.per_command()
    lo, hi = drift.factor_span
    scale = _widen(lo, 1.0, hi, 0.0, floor=SPEED_SCALE_RANGE[0], ceil=SPEED_SCALE_RANGE[1])
    return replace(env, motor_speed_scale=scale), at_reference_charge(motor, drift).per_command()


def latency_bounds(estimate: float, spread: float, boot: tuple[float, float]) -> tuple[float, float]:
    """The IR latency's interval before the margin: the sample ages spread over `spread` about the
    estimate, widened by how far the bootstrap's 5-95 % (`boot`, NaN: none) reaches past it on
    each side. It only widens: a bootstrap lying wholly to one side of the estimate, as an
    objective with two minima gives, must not pull the other end of the ages' spread in."""
    lo, hi = estimate - spread / 2, estimate + spread / 2
    b_lo, b_hi = boot
    if np.isfinite(b_lo) and np.isfinite(b_hi):
        lo, hi = lo - max(estimate - b_lo, 0.0), hi + max(b_hi - estimate, 0.0)
    return lo, hi


def _ir(
    env: Envelope, prior: Envelope, runs: list[RobotRun], margin: float, notes: list[str]
) -> tuple[Envelope, IrFit | None]:
    """IR latency (the distribution of sample ages), range, response and sample-and-hold timing."""
    ir = fit_ir(runs)
    if ir is None:
        return env, None
    tel_period = _telemetry_period(runs)
    resolved = ir.refresh_s > 1.5 * tel_period  # a resolved sample-and-hold period: ages spread over it
    # the ages of the samples spread over the refresh period; one shorter than the telemetry can
    # resolve may still be up to a telemetry period long, and the interval must cover the ages
    spread = ir.refresh_s if resolved else tel_period
    lo, hi = latency_bounds(ir.latency_s, spread, ir.latency_boot)
    # the simulator's beam has one range for every angle and sensor: the interval spans the
    # cut-offs of every sensor and of walls met at every angle, the estimate is walls met square on
    walls = [b.range_cm for b in ir.range_by_incidence if b.surface == "wall" and np.isfinite(b.range_cm)]
    rng_lo = min(ir.per_sensor_range + walls, default=ir.max_range_cm)
    rng_hi = max(ir.per_sensor_range + walls, default=ir.max_range_cm)
    notes.extend(range_notes(ir))
    notes.extend(surface_notes(ir))
    rows = _table(ir.response, margin)
    if not rows:
        rows = prior.ir_response
        notes.append("ir.response: no in-range readings; from the prior")
    env = replace(
        env,
        ir_latency_s=_widen(lo, ir.latency_s, hi, margin, floor=0.0),
        ir_max_range_cm=_widen(rng_lo, ir.max_range_cm, rng_hi, margin, floor=0.0),
        ir_response=rows,
        ir_robot_factor=_robot_factor(ir, margin, notes, prior),
    )
    env = _robot_table(env, ir, margin, notes, prior)
    env = _incidence(env, ir, margin, notes, prior)
    env = _beam(env, ir, notes, prior)
    if resolved:  # the sample-and-hold model itself (envelope extension)
        half = ir.refresh_s / 2
        b_lo, b_hi = ir.latency_boot if np.isfinite(ir.latency_boot[0]) else (ir.latency_s, ir.latency_s)
        return replace(
            env,
            ir_delay_s=_widen(b_lo - half, ir.latency_s - half, b_hi - half, margin, floor=0.0),
            ir_refresh_s=_widen(ir.refresh_s, ir.refresh_s, ir.refresh_s, margin, floor=0.0),
        ), ir
    # the fitted latency stands alone; a prior's sample-and-hold timing does not apply
    notes.append(
        f"ir refresh not resolved (telemetry every {tel_period * 1000:.0f} ms): the latency interval spans half "
        "a telemetry period each side of the estimate (sample ages within one refresh), and the channels' bootstrap"
    )
    return replace(env, ir_delay_s=None, ir_refresh_s=None), ir


def _beam(env: Envelope, ir: IrFit, notes: list[str], prior: Envelope) -> Envelope:
    """ir.beam_half_angle_deg (envelope extension): 0 where the walls' cut-off moves least with the
    angle of incidence by the beam's axis (`choose_range`: a sensor that reads along one ray), so
    the simulator casts the axis alone, as the range, the incidence fit and the square-on
    distances were measured; none where it moves least by the simulator's cone (the contest
    set-up's beam); the prior's where fewer than two angles placed a cut-off, so neither could be
    told."""
    placed = [b for b in ir.range_by_incidence if b.surface == "wall" and np.isfinite(b.range_cm)]
    if ir.range_measure == "axis":
        notes.append("ir.beam_half_angle_deg: 0, the beam's axis alone: the walls' cut-off moves least with the "
                     "angle of incidence by the axis's distance, not by the simulator's cone")
        return replace(env, ir_beam_half_angle_deg=Interval.fixed(0.0))
    if len(placed) < 2:
        return replace(env, ir_beam_half_angle_deg=prior.ir_beam_half_angle_deg)
    return replace(env, ir_beam_half_angle_deg=None)


def _incidence(env: Envelope, ir: IrFit, margin: float, notes: list[str], prior: Envelope) -> Envelope:
    """ir.incidence_exponent (envelope extension) when the walls' readings clearly fall with the
    angle of incidence (`IncidenceFit.significant`); none when they clearly do not; the prior's
    when too few slanted readings could say."""
    inc = ir.incidence
    if inc is None:
        if prior.ir_incidence_exponent is not None:
            notes.append(f"ir.incidence_exponent: too few readings of slanted walls (< {INCIDENCE_MIN_SLANTED} at "
                         f"{INCIDENCE_SLANTED_DEG:g} deg or more); from the prior")
        return replace(env, ir_incidence_exponent=prior.ir_incidence_exponent)
    if not inc.significant:
        return replace(env, ir_incidence_exponent=None)

    def spread(bins: list[RangeBin]) -> str:
        placed = [b.range_cm for b in bins if b.surface == "wall" and np.isfinite(b.range_cm)]
        return f"{min(placed):.1f}-{max(placed):.1f} cm" if placed else "none placed"

    notes.append(f"ir.incidence_exponent: the walls' readings fall as cos^{inc.exponent:.2f} of the angle of "
                 f"incidence (5-95 % {inc.p5:.2f}-{inc.p95:.2f}, {inc.readings} readings, {inc.slanted} at "
                 f"{INCIDENCE_SLANTED_DEG:g} deg or more); the walls' cut-offs by angle are {spread(inc.raw_by_angle)} "
                 f"by distance and {spread(inc.by_angle)} square on, the range and the table are square on")
    return replace(env, ir_incidence_exponent=_widen(inc.p5, inc.exponent, inc.p95, margin, floor=0.0,
                                                     ceil=INCIDENCE_EXPONENT_MAX))


SURFACE_TOLERANCE = 0.10  # a robot's median reading this far (as a fraction) from the table's


def _robot_factor(ir: IrFit, margin: float, notes: list[str], prior: Envelope) -> Interval | None:
    """ir.robot_factor (envelope extension) from the other robot's readings against the walls'
    table; the prior's with too few readings of it."""
    if ir.robot_factor is None:
        return prior.ir_robot_factor
    est, lo, hi, n = ir.robot_factor
    if not 0.0 < est <= ROBOT_FACTOR_MAX:
        notes.append(f"ir.robot_factor: the other robot reads {est:.2f} of the walls' response ({n} readings), "
                     f"outside (0, {ROBOT_FACTOR_MAX:g}]: not fitted, from the prior")
        return prior.ir_robot_factor
    return _widen(lo, est, hi, margin, floor=0.0, ceil=ROBOT_FACTOR_MAX)


def _table(fitted: list[tuple[float, float, float, float, int]], margin: float) -> tuple[ResponseRow, ...]:
    """Fitted response rows (distance, estimate, low, high, n) as the envelope's, widened by the margin."""
    out = []
    for d, est, lo, hi, _ in fitted:
        iv = _widen(lo, est, hi, margin, 0.0, 255.0)
        out.append(ResponseRow(round(d, 2), iv.estimate, iv.low, iv.high))
    return tuple(out)


def _robot_table(env: Envelope, ir: IrFit, margin: float, notes: list[str], prior: Envelope) -> Envelope:
    """ir.robot_response and ir.robot_max_range_cm (envelope extension) from the other robot's
    readings alone, when they place its cut-off and fill enough rows; else the prior's (normally none)."""
    if not ir.robot_response or not np.isfinite(ir.robot_range_cm):
        return replace(env, ir_robot_response=prior.ir_robot_response,
                       ir_robot_max_range_cm=prior.ir_robot_max_range_cm)
    rows = _table(ir.robot_response, margin)
    rng = ir.robot_range_cm
    wall_d, wall_est = [r[0] for r in ir.response], [r[1] for r in ir.response]
    shown = ", ".join(f"{est:.0f} at {d:.0f} cm" + (f" (walls {np.interp(d, wall_d, wall_est):.0f})" if wall_d else "")
                      for d, est, *_ in ir.robot_response)
    notes.append(f"ir.robot_response: the other robot's own response from {sum(r[4] for r in ir.robot_response)} "
                 f"readings, {shown}; seen to {rng:.1f} cm (walls {ir.max_range_cm:.1f}); the simulator reads "
                 "robots from it (envelope extension)")
    return replace(env, ir_robot_response=rows, ir_robot_max_range_cm=_widen(rng, rng, rng, margin, floor=0.0))


def surface_notes(ir: IrFit) -> list[str]:
    """How far the other robot reads from the walls' response, when it has enough in-range
    readings to be fitted (ir.robot_factor) and is more than SURFACE_TOLERANCE off; with fewer
    (>= SURFACE_MIN_READINGS are needed) the table pools every surface and nothing is said."""
    if ir.robot_factor is None:
        return []
    est, lo, hi, n = ir.robot_factor
    if abs(est - 1.0) <= SURFACE_TOLERANCE:
        return []
    return [f"ir.robot_factor: the other robot reads {est:.2f} of the walls' response at the same distance "
            f"(median of {n} in-range readings, 5-95 % {lo:.2f}-{hi:.2f}); the simulator scales readings of "
            "robots by it (envelope extension)"]


# a slanted wall's cut-off this much nearer than square on (the range's goal is 5 %) is said
RANGE_ANGLE_TOLERANCE = 0.05


def range_notes(ir: IrFit) -> list[str]:
    """What the IR range rests on, when it is not simply every reading pooled: too few readings of
    walls met square on, or a cut-off that moves with the angle of incidence."""
    if not np.isfinite(ir.square_on_range_cm):
        return [f"ir.max_range_cm: too few readings of walls met square on (< {SQUARE_ON_DEG:g} deg) near the "
                f"cut-off; the range ({ir.max_range_cm:.1f} cm) pools every angle and surface"]
    walls = [b for b in ir.range_by_incidence if b.surface == "wall" and np.isfinite(b.range_cm)]
    far = min(walls, key=lambda b: b.range_cm, default=None)
    if far is None or far.range_cm >= (1 - RANGE_ANGLE_TOLERANCE) * ir.square_on_range_cm:
        return []
    return [f"ir.max_range_cm: the cut-off comes nearer with the angle of incidence ({ir.square_on_range_cm:.1f} cm "
            f"square on, {far.range_cm:.1f} cm at {far.lo_deg:g}-{far.hi_deg:g} deg, by the beam's "
            f"{ir.range_measure}): the simulator's beam has one range for every angle, so the interval spans them"]


def _brush(env: Envelope, runs: list[RobotRun], margin: float) -> tuple[Envelope, BrushFit | None]:
    """Brush latency (+- half a telemetry period) and error rates (Wilson intervals)."""
    brush = fit_brush(runs)
    if brush is None:
        return env, None
    half = _telemetry_period(runs) / 2
    m_lo, m_hi = wilson(brush.p_miss[1], brush.p_miss[2])
    f_lo, f_hi = wilson(brush.p_false[1], brush.p_false[2])
    return replace(
        env,
        brush_latency_s=_widen(brush.latency_s - half, brush.latency_s, brush.latency_s + half, margin, floor=0.0),
        brush_p_miss=_widen(m_lo, brush.p_miss[0], m_hi, 0.0, 0.0, 1.0),
        brush_p_false=_widen(f_lo, brush.p_false[0], f_hi, 0.0, 0.0, 1.0),
    ), brush


def _fit_record(
    recs: list[Recording], all_tracks: list[Tracks], prior: Envelope, margin: float, notes: list[str],
    motor: MotorFit, actuation: LatencyFit | None, ir: IrFit | None, brush: BrushFit | None, loop: LoopFit | None,
) -> dict[str, Any]:
    """The envelope's `fit` block: what was fitted from what, with the extensions' details."""
    fit: dict[str, Any] = {
        "recordings": [str(r.path) for r in recs],
        "samples": {"motor": len(motor.samples), "ir": ir.samples if ir else 0, "brush": brush.samples if brush else 0},
        "notes": notes,
        "prior": "thesis preset"
        if prior.fit and "legacy preset" in " ".join(prior.fit.get("notes", []))
        else "user prior",
        "margin": margin,
        "tracking": {
            r.path.name: {"camera_rms_px": t.camera_report["rms_px"], **t.stats, "recording_issues": r.issues}
            for r, t in zip(recs, all_tracks, strict=True)
        },
    }
    if ir is not None:
        fit["ir_refresh_s"] = round(ir.refresh_s, 4)
        fit["ir_surface_response"] = {k: {"median_ratio": round(v[0], 3), "readings": v[1]}
                                      for k, v in ir.surface_response.items()}
        if ir.incidence is not None:
            inc = ir.incidence
            fit["ir_incidence"] = {
                "exponent": round(inc.exponent, 4), "p5": round(inc.p5, 4), "p95": round(inc.p95, 4),
                "readings": inc.readings, "slanted": inc.slanted, "written": inc.significant,
                "range_cm_by_angle": [
                    {"lo_deg": b.lo_deg, "hi_deg": b.hi_deg, "by_distance": _cm(r.range_cm),
                     "square_on": _cm(b.range_cm)}
                    for b, r in zip(inc.by_angle, inc.raw_by_angle, strict=True) if b.surface == "wall"],
            }
        if ir.robot_factor is not None:
            fit["ir_robot_factor"] = {"median_ratio": round(ir.robot_factor[0], 3),
                                      "p5": round(ir.robot_factor[1], 3), "p95": round(ir.robot_factor[2], 3),
                                      "readings": ir.robot_factor[3]}
    if actuation is not None:
        fit["motor_time_constant_s"] = actuation.time_constant_s
        if actuation.ramp:
            fit["motor_accel_cm_s2"] = actuation.accel_cm_s2
        best = actuation.best_shape()
        if best is not None:  # the dead time by the model that explains the transients best
            fit["actuation_dead_time_s"] = {"model": best.model, "estimate": round(best.latency_s, 4)}
        fit["actuation_shapes"] = {
            k: {"latency_s": round(v.latency_s, 4), "parameter": v.parameter, "rms_cm_s": round(v.rms, 3)}
            for k, v in actuation.shapes.items()
        }
        # the ramp against the lag change by change (paired t; LatencyFit.ramp)
        fit["actuation_ramp_t"] = {"t": actuation.ramp_t, "changes": len(actuation.per_change)}
        # what the dead time's interval spans: the runs' own dead times, or single changes'
        fit["actuation_latency_spread"] = {
            "from": actuation.held_dead_time[2],
            "runs": len(actuation.ramp_per_run if actuation.ramp else actuation.per_run),
            "changes": len(actuation.per_change)}
    drift = speed_drift(motor)
    if drift is not None:
        fit["motor_speed_drift"] = {"per_min": round(drift.per_min, 5), "se_per_min": round(drift.se_per_min, 5),
                                    "uptime_min": [round(v, 2) for v in drift.uptime_min],
                                    "segments": drift.samples, "significant": drift.significant,
                                    "ref_uptime_min": round(drift.ref_min, 3)}
    if loop is not None:
        fit["control_loop"] = {"period_s": round(loop.period_s, 5), "changes": loop.changes, "windows": loop.windows,
                               "per_run_s": [round(v, 5) for v in loop.per_run]}
    return fit
