"""The IR range by angle of incidence (calibration.fit_sensors.choose_range).

Truth: two analytic worlds built here from their definitions, not from the fits' geometry.
Readings are placed at axis distances and angles of incidence drawn at random; what each
world's detector does with them is written out below.
- *Cone world* (the simulator's beam): a reading is seen when the nearest of the beam's rays
  (axis and edges 10 degrees off) is within 45 cm. The edge ray nearest a wall's normal meets
  a wall at axis incidence t after axis * cos(t) / cos(t - 10) (for t > 10).
- *Reflectance world*: the return is R(d) * cos(t) with R falling linearly from 255 at 0 to
  100 at 45 cm; seen when it is at least R(45).
In both the range for a wall met square on is 45 cm.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from calibration.fit_sensors import IrChannel, choose_range

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)

HALF = 10.0


def _cone_distance(axis: np.ndarray, ang: np.ndarray) -> np.ndarray:
    off = np.maximum(np.radians(ang) - math.radians(HALF), 0.0)
    return axis * np.cos(np.radians(ang)) / np.cos(off)


def _channel(world: str, n: int = 6000, seed: int = 0) -> IrChannel:
    rng = np.random.default_rng(seed)
    axis = rng.uniform(5.0, 90.0, n)
    ang = rng.uniform(0.0, 70.0, n)
    cone = _cone_distance(axis, ang)
    if world == "cone":
        seen = cone <= 45.0
    else:
        resp = lambda d: 255.0 - (255.0 - 100.0) * d / 45.0  # noqa: E731
        seen = resp(axis) * np.cos(np.radians(ang)) >= resp(45.0)
    raw = np.where(seen, 120, 0).astype(np.int64)
    ch = IrChannel("r", "IR1", np.arange(n) * 0.1, raw)
    ch.distance, ch.axis_distance, ch.incidence_deg = cone, axis, ang
    ch.robot_hit = np.zeros(n, bool)
    return ch


@pytest.mark.parametrize("world, measure", [("cone", "cone"), ("reflectance", "axis")])
def test_the_square_on_range_in_either_world(world: str, measure: str) -> None:
    """The measure under which the cut-off moves least with the angle is picked, and the walls met
    square on give 45 cm within 2 % (the fits' pooled cut-off in the reflectance world is nearer)."""
    got, square, bins = choose_range([_channel(world)])
    assert got == measure
    assert square == pytest.approx(45.0, rel=0.02)
    walls = {b.lo_deg: b.range_cm for b in bins if b.surface == "wall"}
    if world == "cone":  # one range at every angle
        assert all(abs(r - 45.0) < 1.5 for r in walls.values() if np.isfinite(r)), walls
    else:  # R(d) * cos(50 deg) = R(45) at d = 28.9 cm: at 40-60 deg the cut-off is far nearer than 45
        assert walls[40.0] < 0.85 * 45.0, walls


def test_too_few_readings_near_the_cut_off_leave_the_range_unplaced() -> None:
    """Readings only far inside and far beyond 45 cm: no square-on range is claimed (NaN)."""
    ch = _channel("cone", n=400)
    keep = (ch.distance < 25) | (ch.distance > 70)
    for f in ("t", "raw", "distance", "axis_distance", "incidence_deg", "robot_hit"):
        setattr(ch, f, getattr(ch, f)[keep])
    _, square, _ = choose_range([ch])
    assert math.isnan(square)


def test_an_unresolved_refresh_still_gives_an_interval_over_the_sample_ages(monkeypatch) -> None:
    """A sensor refreshing every 20 ms read by telemetry every 25 ms: the refresh cannot be seen,
    and the true sample ages are spread evenly over [delay, delay + 20 ms] (here delay 20 ms, as
    the benign profile). With the latency estimate 5 ms early and a narrow bootstrap, the
    interval must still cover >= 90 % of those ages (the bootstrap's alone covered 40 % on the
    independent world). Truth: the sample-and-hold definition; the fit is stubbed out."""
    from types import SimpleNamespace

    from calibration import calibrate as cal
    from calibration.fit_sensors import IrFit
    from sim.envelope import thesis_preset

    delay, refresh = 0.020, 0.020
    est = delay + refresh / 2 - 0.005
    fit = IrFit(np.zeros(1), np.zeros(1), est, [est], 0.0, 45.0, [45.0], [(10.0, 100.0, 90.0, 110.0, 50)], [], 500,
                (est, est + 0.005), 45.0, 45.0, [], "cone")
    monkeypatch.setattr(cal, "fit_ir", lambda runs: fit)
    runs = [SimpleNamespace(sample_t=np.arange(0.0, 20.0, 0.025))]
    notes: list[str] = []
    env, _ = cal._ir(thesis_preset(), thesis_preset(), runs, 0.0, notes)  # type: ignore[arg-type]
    iv = env.ir_latency_s
    covered = (min(iv.high, delay + refresh) - max(iv.low, delay)) / refresh
    assert covered >= 0.9, iv
    assert any(n.startswith("ir refresh not resolved") for n in notes)


def test_a_robot_that_reads_dimmer_than_walls_is_fitted_and_said() -> None:
    """`robot_response` (ir.robot_factor) and its note on constructed readings whose truth is
    set by construction: walls read the response table exactly, the other robot 0.6 of it (a
    dark robot), with noise; the fitted factor's 5-95 % interval covers 0.6, the note says it,
    and a robot as bright as the walls is fitted near 1 and not remarked on."""
    import numpy as np

    from calibration.calibrate import _robot_factor, surface_notes
    from calibration.fit_sensors import IrChannel, IrFit, robot_response, surface_response
    from sim.envelope import thesis_preset

    rows = [(d, 200.0 - 4 * d, 0.0, 255.0, 50) for d in (5.0, 15.0, 25.0, 35.0)]

    def chans(factor: float, robots: int) -> list[IrChannel]:
        rng = np.random.default_rng(3)
        d = rng.uniform(5, 35, 400)
        hit = np.zeros(400, bool)
        hit[:robots] = True
        raw = np.rint((200.0 - 4 * d) * np.where(hit, factor, 1.0) + rng.normal(0, 3, 400)).astype(int)
        return [IrChannel("rec:pred", "IR1", np.arange(400) * 0.04, raw, distance=d, robot_hit=hit)]

    def fit(chs: list[IrChannel]) -> IrFit:
        return IrFit(np.zeros(1), np.zeros(1), 0.1, [0.1], 0.0, 40.0, [40.0], rows, chs, 400,
                     surface_response=surface_response(chs, rows, 40.0),
                     robot_factor=robot_response(chs, rows, 40.0))

    dark = fit(chans(0.6, 80))
    assert dark.robot_factor is not None
    est, lo, hi, n = dark.robot_factor
    assert n == 80 and abs(est - 0.6) < 0.02 and lo < est < hi and hi - lo < 0.1
    said = surface_notes(dark)
    assert len(said) == 1 and said[0].startswith("ir.robot_factor: the other robot reads 0.60 of the walls'")
    notes: list[str] = []
    iv = _robot_factor(dark, 0.0, notes, thesis_preset())
    assert iv is not None and notes == []
    assert (iv.estimate, iv.low, iv.high) == pytest.approx((est, lo, hi), abs=1e-4)  # margin 0: as fitted
    bright = fit(chans(1.0, 80))
    assert bright.robot_factor is not None and abs(bright.robot_factor[0] - 1.0) < 0.03
    assert surface_notes(bright) == []
    # without a fitted factor (fewer readings of the robot than fit_ir needs) nothing is said,
    # and the prior's factor (none here) stands
    few = fit(chans(0.6, 20))
    few.robot_factor = None
    assert surface_notes(few) == [] and _robot_factor(few, 0.0, notes, thesis_preset()) is None


def test_the_latency_interval_only_widens_with_the_bootstrap() -> None:
    """`latency_bounds`, by its definition: the ages spread +-refresh/2 about the estimate, and
    the bootstrap's 5-95 % adds where it reaches past that. A bootstrap wholly above the
    estimate (seen on the independent world under load: estimate 0.187 s, bootstrap from about
    0.23 s) once raised the low end to 0.178 s and left out a third of the true ages 0.15-0.25 s;
    it must leave the low end at estimate - refresh/2."""
    import math

    from calibration.calibrate import latency_bounds

    assert latency_bounds(0.2, 0.1, (0.18, 0.23)) == pytest.approx((0.13, 0.28))
    assert latency_bounds(0.187, 0.1, (0.23, 0.39)) == pytest.approx((0.137, 0.44))
    assert latency_bounds(0.3, 0.1, (0.1, 0.28)) == pytest.approx((0.05, 0.35))
    assert latency_bounds(0.2, 0.04, (math.nan, math.nan)) == pytest.approx((0.18, 0.22))


def test_a_robot_that_falls_off_flatter_than_walls_gets_its_own_table_and_range() -> None:
    """`robot_table` (ir.robot_response, ir.robot_max_range_cm) and its envelope fields, on
    constructed readings whose truth is set by construction: walls fall from 200 by 4 a cm, the
    other robot reads a flat 100 (+-3 noise) out to 50 cm and 0 beyond. Its rows come out near
    100 at every distance and its cut-off near 50 cm; the envelope carries them (margin 0: as
    fitted) and a note says so. Readings of the robot only close up (20-35 cm, as the ir-robot
    script gives) place no cut-off: no table, and the prior's (none) stands."""
    import numpy as np

    from calibration.calibrate import _robot_table
    from calibration.fit_sensors import IrFit, robot_table
    from sim.envelope import thesis_preset

    rng = np.random.default_rng(5)
    d = rng.uniform(5, 80, 3000)
    on_robot = rng.random(3000) < 0.3
    walls = np.where(d < 40, 200.0 - 4 * d, 0.0)
    robot = np.where(d < 50, 100.0, 0.0)
    raw = np.rint(np.where(on_robot, robot, walls) + np.where(np.where(on_robot, robot, walls) > 0,
                                                               rng.normal(0, 3, 3000), 0)).astype(int)
    rows, cut = robot_table(d, raw, on_robot)
    assert abs(cut - 50.0) < 1.0, cut
    assert len(rows) >= 8 and all(abs(est - 100) < 3 and lo < est < hi for _, est, lo, hi, _ in rows), rows
    assert max(r[0] for r in rows) < 50.0
    fit = IrFit(np.zeros(1), np.zeros(1), 0.1, [0.1], 0.0, 40.0, [40.0], [(20.0, 120.0, 110.0, 130.0, 50)], [],
                3000, robot_response=rows, robot_range_cm=cut)
    notes: list[str] = []
    env = _robot_table(thesis_preset(), fit, 0.0, notes, thesis_preset())
    assert env.robot_table and env.ir_robot_max_range_cm is not None
    assert env.ir_robot_max_range_cm.estimate == pytest.approx(cut, abs=1e-3)
    assert [r.estimate for r in env.ir_robot_response or ()] == pytest.approx([r[1] for r in rows], abs=1e-3)
    assert len(notes) == 1 and notes[0].startswith("ir.robot_response: the other robot's own response")
    close = on_robot & (d > 20) & (d < 35)
    assert robot_table(d, raw, close) == ([], pytest.approx(float("nan"), nan_ok=True))
    none = _robot_table(thesis_preset(), IrFit(np.zeros(1), np.zeros(1), 0.1, [0.1], 0.0, 40.0, [40.0], [], [], 0),
                        0.0, notes, thesis_preset())
    assert not none.robot_table and len(notes) == 1


def test_each_sensor_has_one_cut_off_over_every_recording() -> None:
    """`sensor_ranges`: a sensor's cut-off from its readings pooled over the recordings, not one
    per recording. Truth: a detector written here that sees a wall with probability
    1 / (1 + exp((d - 40) / 1.5)), a cut-off of 40 cm, in 40 recordings of 40 readings each
    (the other robot, where its own readings are set apart, cut off at 25 cm). One cut-off per
    recording puts the lowest of them far below 40; pooled, each sensor's is within 2 cm."""
    from types import SimpleNamespace

    from calibration.fit_sensors import _max_range, sensor_ranges

    rng = np.random.default_rng(11)
    chans = []
    for rec in range(40):
        run = SimpleNamespace(robot="pred" if rec % 2 else "prey")
        for sid in ("IR1", "IR2"):
            d = rng.uniform(0.0, 80.0, 40)
            robot = rng.random(40) < 0.7  # mostly the other robot: pooled with it, its cut-off wins
            cut = np.where(robot, 25.0, 40.0)
            seen = rng.random(40) < 1 / (1 + np.exp((d - cut) / 1.5))
            ch = IrChannel(f"rec{rec}:{run.robot}", sid, np.arange(40) * 0.1, np.where(seen, 120, 0))
            ch.distance, ch.robot_hit = d, robot
            chans.append((run, SimpleNamespace(id=sid), ch))
    walls = sensor_ranges(chans, walls_only=True)
    assert len(walls) == 4  # two robots, two sensors each
    assert all(abs(r - 40.0) < 2.0 for r in walls)
    one_each = [_max_range(c.distance[~c.robot_hit], c.raw[~c.robot_hit]) for _, _, c in chans]
    assert min(one_each) < 34.0  # what the interval's low end was before
    mixed = sensor_ranges(chans, walls_only=False)
    assert all(r < 30.0 for r in mixed)


def _graded(world: str, n: int = 6000, seed: int = 1) -> IrChannel:
    """As `_channel`, with graded readings: the response R(d) (255 at 0 to 100 at 45 cm, linear)
    at the cone's distance (cone world) or R(axis) * cos(t) (reflectance world), plus noise of
    sd 4, rounded; 0 where unseen."""
    rng = np.random.default_rng(seed)
    axis = rng.uniform(5.0, 90.0, n)
    ang = rng.uniform(0.0, 70.0, n)
    cone = _cone_distance(axis, ang)
    resp = lambda d: 255.0 - (255.0 - 100.0) * d / 45.0  # noqa: E731
    if world == "cone":
        signal, seen = resp(cone), cone <= 45.0
    else:
        signal = resp(axis) * np.cos(np.radians(ang))
        seen = signal >= resp(45.0)
    raw = np.where(seen, np.clip(np.rint(signal + rng.normal(0.0, 4.0, n)), 1, 255), 0).astype(np.int64)
    ch = IrChannel("r", "IR1", np.arange(n) * 0.1, raw)
    ch.distance, ch.axis_distance, ch.incidence_deg = cone, axis, ang
    ch.robot_hit = np.zeros(n, bool)
    return ch


def test_the_walls_return_against_the_angle_of_incidence_in_either_world() -> None:
    """`fit_incidence` (envelope extension ir.incidence_exponent). Truth: the two worlds above,
    by their definitions. In the reflectance world the return is R(d) * cos(t), an exponent of 1
    exactly: it is fitted within 0.1, its 5-95 % interval covers 1, it is written, and by the
    readings' square-on distances the walls' cut-off is 45 cm at every angle (by distance alone
    it falls to below 38 cm at 40-60 deg). In the cone world (the simulator's beam, no angle
    effect) the exponent is near 0 and not written."""
    from types import SimpleNamespace

    from calibration.fit_sensors import fit_incidence

    def fit(world: str, measure: str):  # type: ignore[no-untyped-def]
        ch = _graded(world)
        return fit_incidence([(SimpleNamespace(robot="pred"), SimpleNamespace(id="IR1"), ch)], measure, 45.0, 5.0,
                             walls_only=False)

    refl = fit("reflectance", "axis")
    assert refl is not None and refl.significant
    assert refl.exponent == pytest.approx(1.0, abs=0.1) and refl.p5 <= 1.0 <= refl.p95 + 0.05, refl
    raw = {b.lo_deg: b.range_cm for b in refl.raw_by_angle if b.surface == "wall"}
    square = {b.lo_deg: b.range_cm for b in refl.by_angle if b.surface == "wall"}
    assert raw[40.0] < 38.0, raw
    assert all(abs(r - 45.0) < 2.0 for r in square.values() if np.isfinite(r)), square
    assert refl.range_cm == pytest.approx(45.0, rel=0.03)
    assert len(refl.per_sensor) == 1 and abs(refl.per_sensor[0] - 45.0) < 2.0
    cone = fit("cone", "cone")
    assert cone is not None and not cone.significant and cone.exponent < 0.05, cone
