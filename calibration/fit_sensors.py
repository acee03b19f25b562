"""Fitting the sensors: IR latency, response and range against ray-cast beam distances, brush errors
and latency against contact geometry, all from the smoothed poses at the telemetry times."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from calibration.fit_motion import RobotRun, _refine
from calibration.geometry import IR_CONE_HALF_ANGLE_DEG, beam_axis_hits, beam_distances, brush_reach
from calibration.recording import SensorMount
from sim.envelope import INCIDENCE_EXPONENT_MAX

IR_LATENCY_GRID_S = np.round(np.arange(0.0, 0.6001, 0.01), 4)
BRUSH_LATENCY_GRID_S = np.round(np.arange(0.0, 0.4001, 0.01), 4)
BLOCK_S = 2.0  # the IR latency's bootstrap resamples stretches of each channel this long
SURFACE_MIN_READINGS = 30  # in-range readings of the other robot before its response is judged or fitted
ROBOT_BIN_MIN = 8  # readings of the other robot in a 5 cm bin before the bin is a row of its own table
ROBOT_MIN_ROWS = 3  # rows before the other robot's own table (ir.robot_response) is written
FAR_CM = 400.0  # nothing hit within the arena: a distance beyond any range
SQUARE_ON_DEG = 20.0  # a wall met at less than this angle of incidence is met square on (the range's definition)
INCIDENCE_BINS_DEG = (0.0, 20.0, 40.0, 60.0, 90.0)
MIN_EDGE_READINGS = 10  # readings on each side of a range, within RANGE_WINDOW_CM of it, to place it
RANGE_WINDOW_CM = 15.0
# the walls' return against the angle of incidence (envelope extension ir.incidence_exponent)
INCIDENCE_FIT_MAX_DEG = 75.0  # readings met more obliquely than this do not fit the exponent
INCIDENCE_MIN_RAW = 20  # nor readings this low, whose ratio to the table is mostly noise
INCIDENCE_SLANTED_DEG = 30.0
INCIDENCE_MIN_SLANTED = 100  # in-range wall readings met at least INCIDENCE_SLANTED_DEG to fit one
INCIDENCE_ROUNDS = 30  # at most, of the exponent and the square-on table fitted in turn (until it moves < 0.001)
INCIDENCE_MIN_EXPONENT = 0.05  # the exponent's 5th percentile must exceed this for it to be written


def _poses_at(run: RobotRun, t: np.ndarray) -> dict[str, np.ndarray]:
    """Every robot's smoothed pose (x, y, yaw) at host times t (NaN outside its track)."""
    out = {}
    for name in run.rec.robots:
        x, _ = run.tracks.at(name, t)
        out[name] = x[:, :3]
    return out


@dataclass
class IrChannel:
    """One IR sensor's telemetry samples: host sample times and raw readings."""

    run: str
    sensor: str
    t: np.ndarray
    raw: np.ndarray
    distance: np.ndarray = field(default_factory=lambda: np.zeros(0))  # at the fitted latency
    axis_distance: np.ndarray = field(default_factory=lambda: np.zeros(0))  # the beam axis's, at the fitted latency
    incidence_deg: np.ndarray = field(default_factory=lambda: np.zeros(0))  # where the axis meets (NaN: nothing)
    robot_hit: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))  # the axis meets another robot


def _tracked(run: RobotRun, st: np.ndarray, lead: float) -> np.ndarray:
    """Samples whose time, and the time `lead` earlier, every robot's track covers."""
    keep = np.ones(len(st), bool)
    for name in run.rec.robots:
        sm = run.tracks.smoothed[name]
        ok = np.isfinite(sm.x[:, 0])
        if not ok.any():
            return np.zeros(len(st), bool)
        t0, t1 = sm.t[ok][0], sm.t[ok][-1]
        keep &= (st >= t0 + lead) & (st <= t1)
    return keep


def ir_channels(runs: list[RobotRun]) -> list[tuple[RobotRun, SensorMount, IrChannel]]:
    out = []
    for run in runs:
        st = run.sample_t
        keep = _tracked(run, st, IR_LATENCY_GRID_S[-1])
        for s in run.rec.robots[run.robot].sensors_of("ir"):
            out.append((run, s, IrChannel(run.label, s.id, st[keep], run.tel.ir[keep, s.channel])))
    return out


def _distances(run: RobotRun, sensor: SensorMount, t: np.ndarray, half_angle: float) -> np.ndarray:
    poses = _poses_at(run, t)
    d = beam_distances(run.rec, run.robot, sensor, poses, half_angle)
    return np.where(np.isfinite(d), d, FAR_CM)


def roughness(distance: np.ndarray, raw: np.ndarray) -> float:
    """How badly readings follow a function of distance: the mean squared difference between
    readings adjacent in distance order (small when the latency aligns them)."""
    if len(raw) < 3:
        return math.inf
    order = np.argsort(distance, kind="stable")
    r = raw[order].astype(float)
    return float(np.mean(np.diff(r) ** 2))


@dataclass
class IrFit:
    latency_grid: np.ndarray
    latency_objective: np.ndarray
    latency_s: float
    per_sensor_latency: list[float]
    refresh_s: float
    max_range_cm: float
    per_sensor_range: list[float]
    response: list[tuple[float, float, float, float, int]]  # distance, estimate, low, high, n
    channels: list[IrChannel]
    samples: int
    latency_boot: tuple[float, float] = (math.nan, math.nan)  # 5-95 % over channel stretches resampled
    square_on_range_cm: float = math.nan  # the cut-off for walls met square on (NaN: too few readings near it)
    pooled_range_cm: float = math.nan  # the cut-off over every angle and surface, by the cone's distance
    range_by_incidence: list[RangeBin] = field(default_factory=list)
    range_measure: str = "cone"  # the beam distance the range is by: "cone" or "axis" (choose_range)
    # in-range readings of each surface against the response table at their distances: the
    # median of reading / table estimate, and how many (robots: the axis meets the other robot)
    surface_response: dict[str, tuple[float, int]] = field(default_factory=dict)
    # the other robot's readings over the walls' response table (envelope extension
    # ir.robot_factor): median, 5-95 % over stretches resampled, readings; None: too few
    robot_factor: tuple[float, float, float, int] | None = None
    # the other robot's own response rows (as `response`) and cut-off by its readings alone
    # (extension ir.robot_response / ir.robot_max_range_cm); empty / NaN: too few readings to place them
    robot_response: list[tuple[float, float, float, float, int]] = field(default_factory=list)
    robot_range_cm: float = math.nan
    # how the walls' return falls with the angle of incidence (ir.incidence_exponent); None: not
    # fitted (too few slanted readings); when `significant`, the range, its bins, the sensors'
    # cut-offs and the response table above are by walls met square on (`IncidenceFit`)
    incidence: IncidenceFit | None = None


@dataclass(frozen=True)
class IncidenceFit:
    """The walls' readings against their angle of incidence: reading = cos(theta)^exponent times
    the square-on response at the distance, least squares on the logarithms of in-range readings.
    With it, each wall reading has an equivalent square-on distance (where the square-on response's
    estimate is the reading's expected signal), and the cut-offs by it should not move with the
    angle if the model holds: `by_angle` and `per_sensor` are those cut-offs, `raw_by_angle` the
    same bins by the beam's own distance."""

    exponent: float
    p5: float  # 5-95 % over BLOCK_S stretches of each channel resampled
    p95: float
    readings: int  # in-range wall readings that fit it
    slanted: int  # of which met at INCIDENCE_SLANTED_DEG or more
    significant: bool  # p5 above INCIDENCE_MIN_EXPONENT with enough slanted readings: written
    range_cm: float  # walls met square on, by the equivalent distance (NaN: not placed)
    by_angle: list[RangeBin]
    raw_by_angle: list[RangeBin]
    per_sensor: list[float]


@dataclass(frozen=True)
class RangeBin:
    """Where readings of one kind of surface, met at angles of incidence in [lo, hi), stop: the
    cut-off by the beam axis's distance, with the readings behind it."""

    surface: str  # "wall" (walls and obstacles) or "robot"
    lo_deg: float
    hi_deg: float
    range_cm: float  # NaN: too few readings on either side of it
    readings: int
    near: tuple[int, int]  # readings within RANGE_WINDOW_CM of it: seen (inside), zero (beyond)


def _max_range(distance: np.ndarray, raw: np.ndarray) -> float:
    """The distance threshold that best separates non-zero readings (inside) from zeros (beyond)."""
    order = np.argsort(distance)
    d, seen = distance[order], raw[order] > 0
    # errors if the threshold sits after position i: zeros before + non-zeros after
    zeros_before = np.cumsum(~seen)
    nonzero_after = seen[::-1].cumsum()[::-1]
    nonzero_after = np.concatenate([nonzero_after[1:], [0]])
    err = zeros_before + nonzero_after
    i = int(np.argmin(err))
    nxt = d[i + 1] if i + 1 < len(d) else d[i]
    return float((d[i] + nxt) / 2)


def _placed_range(d: np.ndarray, raw: np.ndarray) -> tuple[float, tuple[int, int]]:
    """A cut-off and the readings that place it (seen inside it, zeros beyond it, each within
    RANGE_WINDOW_CM); NaN when either side has fewer than MIN_EDGE_READINGS."""
    if len(d) < 2 * MIN_EDGE_READINGS:
        return math.nan, (int((raw > 0).sum()), int((raw == 0).sum()))
    r = _max_range(d, raw)
    seen = int(((d <= r) & (d > r - RANGE_WINDOW_CM) & (raw > 0)).sum())
    zero = int(((d > r) & (d < r + RANGE_WINDOW_CM) & (raw == 0)).sum())
    ok = seen >= MIN_EDGE_READINGS and zero >= MIN_EDGE_READINGS
    return (r if ok else math.nan), (seen, zero)


def by_measure(measure: str) -> Callable[[IrChannel], np.ndarray]:
    """A channel's beam distances by `measure`: "cone" (the nearest of the beam's rays, the
    simulator's beam) or "axis" (the beam's axis)."""
    return (lambda c: c.distance) if measure == "cone" else (lambda c: c.axis_distance)


def range_by_incidence(chans: list[IrChannel], measure: str,
                       distance: Callable[[IrChannel], np.ndarray] | None = None) -> tuple[float, list[RangeBin]]:
    """The range of walls met square on (the profile's and the thesis's meaning of "range"), and
    the cut-off per angle of incidence and surface, with distances by `measure` ("cone" or
    "axis", `by_measure`) or by `distance` where given."""
    d = np.concatenate([(distance or by_measure(measure))(c) for c in chans])
    ang = np.concatenate([c.incidence_deg for c in chans])
    robot = np.concatenate([c.robot_hit for c in chans])
    raw = np.concatenate([c.raw for c in chans])
    bins = []
    for surface, sel in (("wall", ~robot), ("robot", robot)):
        edges = INCIDENCE_BINS_DEG if surface == "wall" else (0.0, 90.0)
        for lo, hi in zip(edges[:-1], edges[1:], strict=True):
            m = sel & (ang >= lo) & (ang < hi)
            r, near = _placed_range(d[m], raw[m])
            if m.any():
                bins.append(RangeBin(surface, lo, hi, r, int(m.sum()), near))
    square = (~robot) & (ang < SQUARE_ON_DEG)
    r, _ = _placed_range(d[square], raw[square])
    return r, bins


def angle_slope(bins: list[RangeBin]) -> float:
    """How much the walls' cut-off moves with the angle of incidence: the least-squares slope
    (cm per 10 degrees) over the placed bins, weighted by their readings near the cut-off; NaN
    with fewer than two."""
    b = [x for x in bins if x.surface == "wall" and np.isfinite(x.range_cm)]
    if len(b) < 2:
        return math.nan
    x = np.array([(v.lo_deg + v.hi_deg) / 20 for v in b])
    y = np.array([v.range_cm for v in b])
    w = np.array([float(min(v.near)) for v in b])
    xm, ym = np.average(x, weights=w), np.average(y, weights=w)
    return float(np.sum(w * (x - xm) * (y - ym)) / max(np.sum(w * (x - xm) ** 2), 1e-12))


def choose_range(chans: list[IrChannel]) -> tuple[str, float, list[RangeBin]]:
    """The square-on range by the beam measure under which the cut-off depends least on the angle
    of incidence. Where the world's beam is a cone with one range (the simulator's), the cone's
    distance gives the same cut-off at every angle and the axis's grows with it; where the return
    falls with the angle (a reflectance), neither is flat, and the axis, which meets a wall square
    on first, moves less. Ties and too few placed angles keep the cone."""
    fits = {m: range_by_incidence(chans, m) for m in ("cone", "axis")}
    slope = {m: abs(angle_slope(fits[m][1])) for m in fits}
    pick = "axis" if np.isfinite(fits["axis"][0]) and slope["axis"] < slope["cone"] else "cone"
    return (pick, *fits[pick])


def _refresh(channels: list[IrChannel]) -> float:
    """The sensor's refresh period: the median time between changes of a non-zero reading."""
    gaps = []
    for ch in channels:
        if len(ch.t) < 3:
            continue
        changed = np.flatnonzero((np.diff(ch.raw) != 0) & (ch.raw[1:] > 0) & (ch.raw[:-1] > 0)) + 1
        if len(changed) > 2:
            gaps.append(np.diff(ch.t[changed]))
    if not gaps:
        return 0.0
    return float(np.median(np.concatenate(gaps)))


def smooth(obj: np.ndarray, width: int = 5) -> np.ndarray:
    """The objective averaged over `width` grid points (50 ms): the roughness of a few thousand
    readings is noisy from one latency to the next, and readings of sample-and-hold sensors are
    spread over their refresh period anyway."""
    if len(obj) < width:
        return obj
    pad = np.pad(obj, width // 2, mode="edge")
    return np.convolve(pad, np.ones(width) / width, mode="valid")


def _bootstrap(grid: np.ndarray, curves: np.ndarray, weights: np.ndarray, draws: int = 200,
               seed: int = 0) -> tuple[float, float]:
    """5th and 95th percentiles of the pooled latency over units resampled with replacement (each
    unit a BLOCK_S stretch of one channel: readings within one are not independent)."""
    if len(curves) < 2:
        return math.nan, math.nan
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(draws):
        k = rng.integers(0, len(curves), len(curves))
        out.append(_refine(grid, smooth(curves[k].sum(axis=0) / weights[k].sum())))
    lo, hi = np.percentile(out, [5, 95])
    return float(lo), float(hi)


def fit_ir(runs: list[RobotRun], bin_cm: float = 5.0, half_angle: float = IR_CONE_HALF_ANGLE_DEG) -> IrFit | None:
    """Latency (by alignment), refresh, maximum range and the response table."""
    chans = ir_channels(runs)
    chans = [c for c in chans if len(c[2].t) >= 20 and (c[2].raw > 0).sum() >= 10]
    if not chans:
        return None
    grid = IR_LATENCY_GRID_S
    curves = []
    per_sensor = []
    units: list[np.ndarray] = []  # weighted curves of BLOCK_S stretches of each channel (bootstrap units)
    unit_w: list[float] = []
    for run, sensor, ch in chans:
        blocks = np.floor((ch.t - ch.t[0]) / BLOCK_S).astype(int)
        obj = np.zeros(len(grid))
        per_block = np.zeros((blocks.max() + 1, len(grid)))
        for i, lat in enumerate(grid):
            d = _distances(run, sensor, ch.t - lat, half_angle)
            obj[i] = roughness(d, ch.raw)
            for b in range(blocks.max() + 1):
                m = blocks == b
                if m.sum() >= 10:
                    per_block[b, i] = roughness(d[m], ch.raw[m]) * m.sum()
        per_sensor.append(_refine(grid, smooth(obj)))
        curves.append(obj * len(ch.t))
        for b in range(blocks.max() + 1):
            if (blocks == b).sum() >= 10 and (ch.raw[blocks == b] > 0).any():
                units.append(per_block[b])
                unit_w.append(float((blocks == b).sum()))
    n = sum(len(c[2].t) for c in chans)
    obj = np.sum(curves, axis=0) / n
    lat = _refine(grid, smooth(obj))
    boot = _bootstrap(grid, np.array(units), np.array(unit_w)) if units else (math.nan, math.nan)
    for run, sensor, ch in chans:
        ch.distance = _distances(run, sensor, ch.t - lat, half_angle)
        axis, cos_i, ch.robot_hit = beam_axis_hits(run.rec, run.robot, sensor, _poses_at(run, ch.t - lat))
        ch.axis_distance = np.where(np.isfinite(axis), axis, FAR_CM)
        ch.incidence_deg = np.degrees(np.arccos(np.clip(cos_i, 0.0, 1.0)))
    d = np.concatenate([c[2].distance for c in chans])
    raw = np.concatenate([c[2].raw for c in chans])
    on_robot = np.concatenate([c[2].robot_hit for c in chans])
    pooled = _max_range(d, raw)
    measure, square, by_angle = choose_range([c[2] for c in chans])
    rng = square if np.isfinite(square) else pooled
    # with enough readings of the other robot its response is fitted on its own (ir.robot_factor)
    # and the table is the walls'; with too few the table pools every surface, as it always did
    separate = int((on_robot & (raw > 0) & (d < rng)).sum()) >= SURFACE_MIN_READINGS
    per_range = sensor_ranges(chans, separate)
    # a return that falls with the angle of incidence (ir.incidence_exponent): the range, its bins,
    # the sensors' cut-offs and the table are then those of walls met square on
    incidence = fit_incidence(chans, measure, rng, bin_cm, separate)
    table_raw = raw.astype(float)
    if incidence is not None and incidence.significant:
        if np.isfinite(incidence.range_cm):
            square = rng = incidence.range_cm
        by_angle, per_range = incidence.by_angle, incidence.per_sensor
        table_raw = raw / np.concatenate([wall_cosines(c[2]) for c in chans]) ** incidence.exponent
    # the table by the chosen measure's distances: the beam the simulator is to cast
    # (ir.beam_half_angle_deg 0 for the axis); by the cone's, an axis beam's slanted readings sat
    # nearer than they were met, and the table read low (by 9 raw units on the independent world)
    d_table = d if measure == "cone" else np.concatenate([by_measure(measure)(c[2]) for c in chans])
    rows = _response_rows(d_table, table_raw, ~(on_robot & separate), rng, bin_cm, 5)
    # the other robot's own cut-off and rows, from its readings alone, when both sides of the
    # cut-off hold enough of them (contest recordings; the ir-robot script sees it only close up)
    # the other robot's rows, cut-off and factor by the same distances as the table
    robot_rows, robot_range = robot_table(d_table, raw, on_robot, bin_cm) if separate else ([], math.nan)
    dist = by_measure(measure)
    return IrFit(
        grid, obj, lat, per_sensor, _refresh([c[2] for c in chans]), rng, per_range, rows, [c[2] for c in chans], n,
        boot, square, pooled, by_angle, measure, surface_response([c[2] for c in chans], rows, rng, distance=dist),
        robot_response([c[2] for c in chans], rows, rng, distance=dist) if separate else None, robot_rows,
        robot_range, incidence,
    )


def sensor_ranges(chans: list[tuple[RobotRun, SensorMount, IrChannel]], walls_only: bool,
                  distance: Callable[[IrChannel], np.ndarray] | None = None) -> list[float]:
    """Each sensor's own cut-off: its readings pooled over every recording (one robot's sensor
    is the same part in all of them), placed as the walls' is (`_placed_range`: enough readings
    seen inside it and zeros beyond it), else left out; without the other robot's readings when
    `walls_only` (the robot has a response of its own). One cut-off per recording and channel
    instead would give the interval the lowest of many noisy ones, lower with every recording.
    Distances are the cone's, or `distance`'s where given."""
    groups: dict[tuple[str, str], list[IrChannel]] = {}
    for run, sensor, ch in chans:
        groups.setdefault((run.robot, sensor.id), []).append(ch)
    out = []
    for chs in groups.values():
        d = np.concatenate([(distance or (lambda c: c.distance))(c) for c in chs])
        raw = np.concatenate([c.raw for c in chs])
        if walls_only:
            keep = ~np.concatenate([c.robot_hit for c in chs])
            d, raw = d[keep], raw[keep]
        r, _ = _placed_range(d, raw)
        if np.isfinite(r):
            out.append(r)
    return out


def estimate_curve(rows: list[tuple[float, float, float, float, int]]) -> tuple[np.ndarray, np.ndarray]:
    """A response table's estimate as a curve that never rises with distance (distances, values),
    carried on past its last row along its last two rows' slope down to 0, so that any signal
    weaker than the last row has a distance."""
    x = np.array([r[0] for r in rows], float)
    est = np.minimum.accumulate(np.array([r[1] for r in rows], float))
    slope = (est[-2] - est[-1]) / max(x[-1] - x[-2], 1e-9) if len(x) >= 2 else 0.0
    if slope > 1e-9 and est[-1] > 0:
        x, est = np.append(x, x[-1] + est[-1] / slope), np.append(est, 0.0)
    return x, est


def square_on_distance(d: np.ndarray, factor: np.ndarray, x: np.ndarray, est: np.ndarray) -> np.ndarray:
    """Each reading's equivalent square-on distance: where the curve (`estimate_curve`) equals the
    signal the reading's wall returns, the curve at its distance times `factor` (its cosine power);
    never nearer than the distance itself, and the distance itself where the factor is 1."""
    v = np.interp(np.where(np.isfinite(d), d, x[-1]), x, est) * factor
    grid = np.linspace(x[0], x[-1], 4001)
    eg = np.interp(grid, x, est)
    inv = np.interp(-v, -eg, grid)  # -eg never falls
    far = v <= eg[-1]  # at or past the curve's end: beyond it by the distance's own share
    inv = np.where(far, np.maximum(x[-1], d / np.maximum(factor, 1e-3)), inv)
    return np.where(factor >= 1.0, d, np.maximum(d, inv))


def wall_cosines(c: IrChannel) -> np.ndarray:
    """The cosine of each reading's angle of incidence on a wall (at least 0.05); 1 where the axis
    meets the other robot or nothing."""
    wall = ~c.robot_hit & np.isfinite(c.incidence_deg)
    return np.where(wall, np.maximum(np.cos(np.radians(np.nan_to_num(c.incidence_deg))), 0.05), 1.0)


def fit_incidence(chans: list[tuple[RobotRun, SensorMount, IrChannel]], measure: str, range_cm: float,
                  bin_cm: float, walls_only: bool, seed: int = 0) -> IncidenceFit | None:
    """How the walls' readings fall with the angle of incidence (`IncidenceFit`): the exponent
    alternately with a square-on table (readings divided by their cosine power) until it settles,
    by the beam distances of `measure`; None with fewer than INCIDENCE_MIN_SLANTED slanted
    in-range readings or a table of fewer than two rows."""
    chs = [c for _, _, c in chans]
    if not chs or not np.isfinite(range_cm):
        return None
    dist = by_measure(measure)
    d = np.concatenate([dist(c) for c in chs])
    raw = np.concatenate([c.raw for c in chs]).astype(float)
    ang = np.concatenate([c.incidence_deg for c in chs])
    walls = ~np.concatenate([c.robot_hit for c in chs]) & np.isfinite(ang)
    cos_i = np.concatenate([wall_cosines(c) for c in chs])
    fit = walls & (raw >= INCIDENCE_MIN_RAW) & (ang <= INCIDENCE_FIT_MAX_DEG) & (d < range_cm)
    slanted = int((fit & (ang >= INCIDENCE_SLANTED_DEG)).sum())
    if slanted < INCIDENCE_MIN_SLANTED:
        return None
    X = np.log(cos_i[fit])
    p = 0.0
    x = est = Y = np.zeros(0)
    for _ in range(INCIDENCE_ROUNDS):
        rows = _response_rows(d, raw / cos_i ** p, walls & (raw > 0), range_cm, bin_cm, 5)
        if len(rows) < 2:
            return None
        x, est = estimate_curve(rows)
        Y = np.log(raw[fit] / np.maximum(np.interp(d[fit], x, est), 1.0))
        p, last = float(np.clip(np.sum(X * Y) / max(np.sum(X * X), 1e-12), 0.0, INCIDENCE_EXPONENT_MAX)), p
        if abs(p - last) < 1e-3:
            break
    # the bootstrap's units: BLOCK_S stretches of each channel, their sums of X Y and X X
    unit = np.concatenate([np.full(len(c.t), i * 100000) + np.floor((c.t - c.t[0]) / BLOCK_S).astype(int)
                           for i, c in enumerate(chs)])[fit]
    ids, inv = np.unique(unit, return_inverse=True)
    sxy, sxx = np.bincount(inv, X * Y, len(ids)), np.bincount(inv, X * X, len(ids))
    rng = np.random.default_rng(seed)
    draws = []
    for _ in range(200):
        k = rng.integers(0, len(ids), len(ids))
        draws.append(np.clip(sxy[k].sum() / max(sxx[k].sum(), 1e-12), 0.0, INCIDENCE_EXPONENT_MAX))
    p5, p95 = (float(v) for v in np.percentile(draws, [5, 95]))
    factor = {id(c): wall_cosines(c) ** p for c in chs}
    square = {id(c): square_on_distance(dist(c), factor[id(c)], x, est) for c in chs}

    def by_square(c: IrChannel) -> np.ndarray:
        return square[id(c)]

    range_sq, bins = range_by_incidence(chs, measure, by_square)
    _, raw_bins = range_by_incidence(chs, measure)
    return IncidenceFit(p, p5, p95, int(fit.sum()), slanted, p5 > INCIDENCE_MIN_EXPONENT, range_sq, bins, raw_bins,
                        sensor_ranges(chans, walls_only, by_square))


def robot_table(d: np.ndarray, raw: np.ndarray, on_robot: np.ndarray,
                bin_cm: float = 5.0) -> tuple[list[tuple[float, float, float, float, int]], float]:
    """The other robot's own response rows and cut-off from its readings alone (`on_robot`): the
    cut-off placed as the walls' is (enough readings seen inside it and zeros beyond), rows of at
    least ROBOT_BIN_MIN readings up to it; ([], NaN) when the cut-off cannot be placed or fewer
    than ROBOT_MIN_ROWS rows fill (the ir-robot script alone sees the robot only close up)."""
    rng, _ = _placed_range(d[on_robot], raw[on_robot])
    rows = _response_rows(d, raw, on_robot, rng, bin_cm, ROBOT_BIN_MIN) if np.isfinite(rng) else []
    return (rows, rng) if len(rows) >= ROBOT_MIN_ROWS else ([], math.nan)


def _response_rows(d: np.ndarray, raw: np.ndarray, use: np.ndarray, range_cm: float, bin_cm: float,
                   min_n: int) -> list[tuple[float, float, float, float, int]]:
    """Response rows from the non-zero readings `use` selects, in bins of `bin_cm` up to the
    range: at each bin's median distance, a local line through its readings (readings fall with
    distance inside a bin too) gives the estimate, its 1st and 99th residual percentiles the band;
    bins with fewer than `min_n` readings are left out."""
    rows = []
    edges = np.arange(0.0, range_cm + bin_cm, bin_cm)
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        m = (d >= a) & (d < min(b, range_cm)) & (raw > 0) & use
        if m.sum() < min_n:
            continue
        v, dm = raw[m].astype(float), d[m]
        slope, icpt = np.polyfit(dm, v, 1) if np.ptp(dm) > 0.5 else (0.0, float(np.mean(v)))
        at = float(np.median(dm))
        res = v - (slope * dm + icpt)
        est = slope * at + icpt
        rows.append((at, float(np.clip(est, 0, 255)), float(np.clip(est + np.percentile(res, 1), 0, 255)),
                     float(np.clip(est + np.percentile(res, 99), 0, 255)), int(m.sum())))
    return rows


def _ratios(c: IrChannel, mask: np.ndarray, at: np.ndarray, est: np.ndarray,
            distance: Callable[[IrChannel], np.ndarray] | None = None) -> np.ndarray:
    d = (distance or (lambda ch: ch.distance))(c)
    return c.raw[mask] / np.maximum(np.interp(d[mask], at, est), 1.0)


def robot_response(chans: list[IrChannel], rows: list[tuple[float, float, float, float, int]], range_cm: float,
                   draws: int = 400, seed: int = 0,
                   distance: Callable[[IrChannel], np.ndarray] | None = None) -> tuple[float, float, float, int] | None:
    """The other robot's in-range readings over the (walls') response table at their distances
    (the cone's, or `distance`'s where given: the table's own measure): the median ratio, its 5th
    and 95th percentiles over BLOCK_S stretches of each channel resampled with replacement
    (readings within a stretch are one encounter, not independent), and the number of readings."""
    dist = distance or (lambda ch: ch.distance)
    if not rows:
        return None
    at, est = np.array([r[0] for r in rows]), np.array([r[1] for r in rows])
    units: list[np.ndarray] = []
    for c in chans:
        m = c.robot_hit & (c.raw > 0) & (dist(c) < range_cm)
        if not m.any():
            continue
        block = np.floor((c.t[m] - c.t[0]) / BLOCK_S).astype(int)
        ratio = _ratios(c, m, at, est, dist)
        units.extend(ratio[block == b] for b in np.unique(block))
    if not units:
        return None
    allr = np.concatenate(units)
    rng = np.random.default_rng(seed)
    meds = [float(np.median(np.concatenate([units[i] for i in rng.integers(0, len(units), len(units))])))
            for _ in range(draws)]
    lo, hi = np.percentile(meds, [5, 95])
    return float(np.median(allr)), float(lo), float(hi), int(len(allr))


def surface_response(chans: list[IrChannel], rows: list[tuple[float, float, float, float, int]],
                     range_cm: float,
                     distance: Callable[[IrChannel], np.ndarray] | None = None) -> dict[str, tuple[float, int]]:
    """Per surface ("wall", "robot"): the median of in-range readings over the response table's
    estimate at their distance (the cone's, or `distance`'s), and their number. The envelope
    has one response for every surface; a robot that returns less light than a wall reads below it."""
    dist = distance or (lambda ch: ch.distance)
    if not rows:
        return {}
    at, est = np.array([r[0] for r in rows]), np.array([r[1] for r in rows])
    out = {}
    for surface in ("wall", "robot"):
        ratios = []
        for c in chans:
            m = (c.robot_hit if surface == "robot" else ~c.robot_hit) & (c.raw > 0) & (dist(c) < range_cm)
            if m.any():
                ratios.append(_ratios(c, m, at, est, dist))
        if ratios:
            r = np.concatenate(ratios)
            out[surface] = (float(np.median(r)), int(len(r)))
    return out


# A wire whose tip is this close to a surface (along the wire) is not counted for the error rates:
# the tracks place the tip to about half a centimetre (a 1 degree heading error moves a 20 cm
# wire's tip by 0.35 cm), so there the geometry cannot say whether the wire touches. A robot that
# stops with its wire's tip at a wall would otherwise count every sample of the stop as a miss
# or as a false contact (docs/calibration.md, brushes).
BRUSH_GUARD_CM = 1.0


@dataclass
class BrushFit:
    latency_grid: np.ndarray
    mismatch: np.ndarray
    latency_s: float
    p_miss: tuple[float, int, int]  # estimate, misses, touching samples (beyond the guard)
    p_false: tuple[float, int, int]  # estimate, false contacts, free samples (beyond the guard)
    samples: int
    guard_cm: float = BRUSH_GUARD_CM
    undecided: int = 0  # samples whose wire tip was within the guard of a surface


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion k / n."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return max(0.0, mid - half), min(1.0, mid + half)


def fit_brush(runs: list[RobotRun], min_touching: int = 10, guard_cm: float = BRUSH_GUARD_CM) -> BrushFit | None:
    """Latency minimising disagreements between switch readings and contact geometry; then p_miss
    and p_false at that latency, from the samples whose wire reaches `guard_cm` past a surface
    (touching) or stops `guard_cm` short of one (free)."""
    data = []
    for run in runs:
        st = run.sample_t
        keep = _tracked(run, st, BRUSH_LATENCY_GRID_S[-1])
        for s in run.rec.robots[run.robot].sensors_of("brush"):
            data.append((run, s, st[keep], run.tel.brush[keep, s.channel].astype(bool)))
    if not data:
        return None
    grid = BRUSH_LATENCY_GRID_S
    reaches = []
    for run, s, t, _ in data:
        reaches.append(np.stack([brush_reach(run.rec, run.robot, s, _poses_at(run, t - lat)) for lat in grid]))
    touches = [rr <= s.length_cm for rr, (_, s, _, _) in zip(reaches, data, strict=True)]
    mism = np.zeros(len(grid))
    for (_, _, _, r), tt in zip(data, touches, strict=True):
        mism += (tt != r[None, :]).sum(axis=1)
    if sum(int(tt.max(axis=0).sum()) for tt in touches) < min_touching:
        return None
    lat = _refine(grid, mism.astype(float))
    j = int(np.argmin(np.abs(grid - lat)))
    reach = np.concatenate([rr[j] for rr in reaches])
    length = np.concatenate([np.full(len(d[2]), d[1].length_cm) for d in data])
    reading = np.concatenate([d[3] for d in data])
    touch, free = reach <= length - guard_cm, reach > length + guard_cm
    misses, n_touch = int((touch & ~reading).sum()), int(touch.sum())
    falses, n_free = int((free & reading).sum()), int(free.sum())
    if n_touch < min_touching:
        return None
    return BrushFit(
        grid, mism, lat, (misses / n_touch, misses, n_touch), (falses / max(n_free, 1), falses, n_free),
        int(len(reach)), guard_cm, int(len(reach) - n_touch - n_free),
    )
