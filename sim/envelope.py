"""The Jakobi noise envelope (`gapbench.envelope/1`): model, file I/O, presets and sampling."""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sim.errors import SimError
from sim.files import BoundedJsonError, loads_bounded, write_atomic

ENVELOPE_FORMAT = "gapbench.envelope/1"
COMMANDS = ("fastforward", "slowforward", "stop", "slowreverse", "fastreverse")
WHEELS = ("left", "right")


class EnvelopeError(SimError, ValueError):
    """A malformed envelope document; the message names the file and the field."""


ROBOT_FACTOR_MAX = 4.0  # ir.robot_factor: a robot reading beyond 4 times a wall's is not a reflectance
ACCEL_MIN_CM_S2 = 1.0  # actuation_accel_cm_s2: a wheel limited below 1 cm/s^2 would take a minute to start
BEAM_HALF_ANGLE_MAX_DEG = 45.0  # ir.beam_half_angle_deg: wider than this is no beam
INCIDENCE_EXPONENT_MAX = 4.0  # ir.incidence_exponent: cos^4 is already a glossy surface's fall-off
SPEED_SCALE_RANGE = (0.1, 2.0)  # motor_speed_scale: a common factor on a robot's wheel speeds (its battery's charge)


@dataclass(frozen=True)
class Interval:
    """A point estimate inside [low, high]."""

    estimate: float
    low: float
    high: float

    @staticmethod
    def fixed(value: float) -> Interval:
        """low == estimate == high."""
        return Interval(value, value, value)

    def draw(self, rng: np.random.Generator) -> float:
        """Uniform in [low, high] (exactly the value when fixed)."""
        return float(self.low) if self.low == self.high else float(rng.uniform(self.low, self.high))

    def to_json(self) -> dict[str, float]:
        return {"estimate": self.estimate, "low": self.low, "high": self.high}


@dataclass(frozen=True)
class ResponseRow:
    """Raw IR reading (0..255) interval at a beam distance (cm)."""

    distance_cm: float
    estimate: float
    low: float
    high: float


@dataclass(frozen=True, kw_only=True)
class Envelope:
    """Every base-set aspect's range (units in the field names: s, cm, cm/s, raw 0..255)."""

    robot: str | None
    control_period_s: Interval
    motor_speed_cm_s: dict[str, dict[str, Interval]]
    actuation_latency_s: Interval
    ir_latency_s: Interval
    ir_max_range_cm: Interval
    ir_response: tuple[ResponseRow, ...]
    brush_latency_s: Interval
    brush_p_miss: Interval
    brush_p_false: Interval
    unmodelled: dict[str, Any] = field(default_factory=dict)
    fit: dict[str, Any] | None = None
    # compatible extensions (docs/envelope.md), None when the document does not give them:
    # a first-order lag of the wheels after the dead time, and a sample-and-hold IR timing model
    # (a delay plus a refresh period) that refines ir.latency_s for readers that know it
    actuation_time_constant_s: Interval | None = None
    # the wheels' acceleration limit after the dead time (cm/s^2): each wheel's speed moves toward
    # its set-point no faster than this (with the lag, when both are given); None: no limit
    actuation_accel_cm_s2: Interval | None = None
    ir_delay_s: Interval | None = None
    ir_refresh_s: Interval | None = None
    # the other robot's IR reflectance relative to the walls': a beam whose nearest surface is a
    # robot reads this times the response at its distance (None: 1, robots read as walls do)
    ir_robot_factor: Interval | None = None
    # the other robot's own response table and range (both or neither): a beam whose nearest
    # surface is the other robot reads from this table (instead of the factor times the walls'
    # response) and 0 beyond this range; robots seldom fall off with distance as flat walls do
    ir_robot_response: tuple[ResponseRow, ...] | None = None
    ir_robot_max_range_cm: Interval | None = None
    # one factor on all of a robot's wheel speeds, drawn per trial and robot (a battery's charge:
    # both wheels and every command faster or slower together); motor_speed_cm_s then holds the
    # speeds at the factor 1. None: 1, each speed drawn on its own as the spec says
    motor_speed_scale: Interval | None = None
    # the robots of a contest draw the factor together (batteries charged together run down
    # together): the prey takes the predator's point of the interval. False: each its own
    motor_speed_scale_shared: bool = False
    # how a wall's return falls with the angle of incidence: a beam meeting an arena wall at angle
    # theta from its normal reads cos(theta)^p times the response at its distance, and reads 0
    # where the response's estimate times that factor is below the estimate at the drawn range
    # (the sensor's threshold acts on the returned signal). None: 0, every angle reads alike
    ir_incidence_exponent: Interval | None = None
    # the IR beam's half-angle (deg): the simulator's cone of rays (`[contest] ir_cone_rays`) opened
    # to this instead of `[contest] ir_cone_half_angle_deg`; 0 is the beam's axis alone (a sensor
    # that reads one ray, as calibration finds where the walls' cut-off is flattest by the axis).
    # None: the contest set-up's cone
    ir_beam_half_angle_deg: Interval | None = None

    def to_json(self) -> dict[str, Any]:
        """The document as JSON-ready data."""
        doc: dict[str, Any] = {
            "format": ENVELOPE_FORMAT,
            "robot": self.robot,
            "control_period_s": self.control_period_s.to_json(),
            "motor_speed_cm_s": {w: {c: self.motor_speed_cm_s[w][c].to_json() for c in COMMANDS}
                                 for w in WHEELS},
            "actuation_latency_s": self.actuation_latency_s.to_json(),
            "ir": {
                "latency_s": self.ir_latency_s.to_json(),
                "max_range_cm": self.ir_max_range_cm.to_json(),
                "response": _rows_json(self.ir_response),
            },
            "brush": {"latency_s": self.brush_latency_s.to_json(), "p_miss": self.brush_p_miss.to_json(),
                      "p_false": self.brush_p_false.to_json()},
            "unmodelled": self.unmodelled,
        }
        if self.actuation_time_constant_s is not None:
            doc["actuation_time_constant_s"] = self.actuation_time_constant_s.to_json()
        if self.actuation_accel_cm_s2 is not None:
            doc["actuation_accel_cm_s2"] = self.actuation_accel_cm_s2.to_json()
        if self.motor_speed_scale is not None:
            doc["motor_speed_scale"] = self.motor_speed_scale.to_json()
            if self.motor_speed_scale_shared:
                doc["motor_speed_scale_shared"] = True
        if self.ir_delay_s is not None and self.ir_refresh_s is not None:
            doc["ir"]["delay_s"] = self.ir_delay_s.to_json()
            doc["ir"]["refresh_s"] = self.ir_refresh_s.to_json()
        if self.ir_robot_factor is not None:
            doc["ir"]["robot_factor"] = self.ir_robot_factor.to_json()
        if self.ir_incidence_exponent is not None:
            doc["ir"]["incidence_exponent"] = self.ir_incidence_exponent.to_json()
        if self.ir_beam_half_angle_deg is not None:
            doc["ir"]["beam_half_angle_deg"] = self.ir_beam_half_angle_deg.to_json()
        if self.robot_own is not None:
            doc["ir"]["robot_response"] = _rows_json(self.robot_own[0])
            doc["ir"]["robot_max_range_cm"] = self.robot_own[1].to_json()
        if self.fit is not None:
            doc["fit"] = self.fit
        return doc

    @property
    def robot_table(self) -> bool:
        """True when the document gives the other robot's own response table and range."""
        return self.robot_own is not None

    @property
    def robot_own(self) -> tuple[tuple[ResponseRow, ...], Interval] | None:
        """The other robot's own response table and range, when the document gives both."""
        if self.ir_robot_response is None or self.ir_robot_max_range_cm is None:
            return None
        return self.ir_robot_response, self.ir_robot_max_range_cm

    @property
    def sample_and_hold(self) -> bool:
        """True when the document gives the IR delay and refresh (the simulator then uses them)."""
        return self.ir_delay_s is not None and self.ir_refresh_s is not None

    def ir_timing(self) -> tuple[float, float]:
        """(delay, refresh) estimates (s): a reading is sampled every refresh and shown after the
        delay; without the sample-and-hold extension every reading is ir.latency_s old (refresh 0)."""
        if self.ir_delay_s is not None and self.ir_refresh_s is not None:
            return self.ir_delay_s.estimate, self.ir_refresh_s.estimate
        return self.ir_latency_s.estimate, 0.0

    @property
    def lag_s(self) -> float:
        """The wheels' first-order time constant after the dead time (0 without the extension)."""
        return 0.0 if self.actuation_time_constant_s is None else self.actuation_time_constant_s.estimate

    @property
    def accel_cm_s2(self) -> float:
        """The wheels' acceleration limit after the dead time (inf without the extension)."""
        return math.inf if self.actuation_accel_cm_s2 is None else self.actuation_accel_cm_s2.estimate

    @property
    def speed_scale(self) -> float:
        """The common factor on the wheel speeds' estimates (1 without the extension)."""
        return 1.0 if self.motor_speed_scale is None else self.motor_speed_scale.estimate

    def speed(self, wheel: str, command: str) -> float:
        """A wheel's estimated speed (cm/s) for a command: its estimate times the common factor's."""
        return self.motor_speed_cm_s[wheel][command].estimate * self.speed_scale


def _rows_json(rows: tuple[ResponseRow, ...]) -> list[dict[str, float]]:
    return [{"distance_cm": r.distance_cm, "estimate": r.estimate, "low": r.low, "high": r.high} for r in rows]


def typed_timing(env: Envelope) -> Envelope:
    """A reality profile with the older `unmodelled` timing keys moved into the envelope's typed
    fields: `ir_refresh_s` (with `ir.latency_s` the pure delay, or `ir.delay_s` when given) and
    `motor_time_constant_s`. Idempotent; a no-op for documents without those keys."""
    um = dict(env.unmodelled)
    refresh = um.pop("ir_refresh_s", None)
    tau = um.pop("motor_time_constant_s", None)
    if refresh is not None:
        r = float(refresh)
        delay = env.ir_delay_s.estimate if env.ir_delay_s is not None else env.ir_latency_s.estimate
        if r > 0:
            env = dataclasses.replace(env, ir_delay_s=Interval.fixed(delay), ir_refresh_s=Interval.fixed(r),
                                      ir_latency_s=Interval.fixed(round(delay + r / 2, 6)))
        else:
            env = dataclasses.replace(env, ir_delay_s=None, ir_refresh_s=None, ir_latency_s=Interval.fixed(delay))
    if tau is not None:
        t = float(tau)
        env = dataclasses.replace(env, actuation_time_constant_s=Interval.fixed(t) if t > 0 else None)
    return dataclasses.replace(env, unmodelled=um)


# --- reading and validation -------------------------------------------------------------------
class _Reader:
    def __init__(self, source: str):
        self.source = source

    def fail(self, path: str, value: object, reason: str) -> EnvelopeError:
        shown = json.dumps(value) if not isinstance(value, str) else repr(value)
        if len(shown) > 60:
            shown = shown[:57] + "..."
        return EnvelopeError(f"{self.source}: field {path} = {shown}: {reason}")

    def get(self, obj: Any, key: str, path: str) -> Any:
        if not isinstance(obj, dict):
            raise self.fail(path, obj, "must be an object")
        if key not in obj:
            raise EnvelopeError(f"{self.source}: field {path}.{key} is missing" if path else
                                f"{self.source}: field {key} is missing")
        return obj[key]

    def number(self, value: Any, path: str) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise self.fail(path, value, "must be a finite number")
        return float(value)

    def interval(self, obj: Any, path: str, lo: float = -math.inf, hi: float = math.inf) -> Interval:
        vals = [self.number(self.get(obj, k, path), f"{path}.{k}") for k in ("estimate", "low", "high")]
        e, low, high = vals
        if not low <= e <= high:
            raise self.fail(path, obj, "needs low <= estimate <= high")
        if low < lo or high > hi:
            raise self.fail(path, obj, f"must lie within [{lo:g}, {hi:g}]")
        return Interval(e, low, high)

    def envelope(self, doc: Any) -> Envelope:
        if not isinstance(doc, dict):
            raise self.fail("(document)", doc, "must be a JSON object")
        fmt = doc.get("format", ENVELOPE_FORMAT)
        if fmt != ENVELOPE_FORMAT:
            raise self.fail("format", fmt, f"unknown format (expected {ENVELOPE_FORMAT})")
        robot = doc.get("robot")
        if robot is not None and not isinstance(robot, str):
            raise self.fail("robot", robot, "must be a robot name or null")
        period = self.interval(self.get(doc, "control_period_s", ""), "control_period_s", 1e-6)
        speeds_doc = self.get(doc, "motor_speed_cm_s", "")
        speeds: dict[str, dict[str, Interval]] = {}
        for w in WHEELS:
            wd = self.get(speeds_doc, w, "motor_speed_cm_s")
            speeds[w] = {c: self.interval(self.get(wd, c, f"motor_speed_cm_s.{w}"),
                                          f"motor_speed_cm_s.{w}.{c}") for c in COMMANDS}
        act = self.interval(self.get(doc, "actuation_latency_s", ""), "actuation_latency_s", 0.0)
        tau = (self.interval(doc["actuation_time_constant_s"], "actuation_time_constant_s", 0.0)
               if "actuation_time_constant_s" in doc else None)
        accel = (self.interval(doc["actuation_accel_cm_s2"], "actuation_accel_cm_s2", ACCEL_MIN_CM_S2)
                 if "actuation_accel_cm_s2" in doc else None)
        scale = (self.interval(doc["motor_speed_scale"], "motor_speed_scale", *SPEED_SCALE_RANGE)
                 if "motor_speed_scale" in doc else None)
        shared = doc.get("motor_speed_scale_shared", False)
        if not isinstance(shared, bool):
            raise self.fail("motor_speed_scale_shared", shared, "must be true or false")
        if shared and scale is None:
            raise EnvelopeError(f"{self.source}: field motor_speed_scale is missing "
                                "(it comes with motor_speed_scale_shared)")
        ir = self.get(doc, "ir", "")
        ir_lat = self.interval(self.get(ir, "latency_s", "ir"), "ir.latency_s", 0.0)
        ir_delay = self.interval(ir["delay_s"], "ir.delay_s", 0.0) if "delay_s" in ir else None
        ir_refresh = self.interval(ir["refresh_s"], "ir.refresh_s", 0.0) if "refresh_s" in ir else None
        if (ir_delay is None) != (ir_refresh is None):
            given, other = ("ir.delay_s", "ir.refresh_s") if ir_delay is not None else ("ir.refresh_s", "ir.delay_s")
            raise EnvelopeError(f"{self.source}: field {other} is missing (it comes with {given})")
        ir_range = self.interval(self.get(ir, "max_range_cm", "ir"), "ir.max_range_cm", 0.0)
        robot_factor = (self.interval(ir["robot_factor"], "ir.robot_factor", 0.0, ROBOT_FACTOR_MAX)
                        if "robot_factor" in ir else None)
        incidence = (self.interval(ir["incidence_exponent"], "ir.incidence_exponent", 0.0, INCIDENCE_EXPONENT_MAX)
                     if "incidence_exponent" in ir else None)
        beam = (self.interval(ir["beam_half_angle_deg"], "ir.beam_half_angle_deg", 0.0, BEAM_HALF_ANGLE_MAX_DEG)
                if "beam_half_angle_deg" in ir else None)
        rows = self.rows(self.get(ir, "response", "ir"), "ir.response")
        robot_rows = self.rows(ir["robot_response"], "ir.robot_response") if "robot_response" in ir else None
        robot_range = (self.interval(ir["robot_max_range_cm"], "ir.robot_max_range_cm", 0.0)
                       if "robot_max_range_cm" in ir else None)
        if (robot_rows is None) != (robot_range is None):
            given, other = (("ir.robot_response", "ir.robot_max_range_cm") if robot_rows is not None
                            else ("ir.robot_max_range_cm", "ir.robot_response"))
            raise EnvelopeError(f"{self.source}: field {other} is missing (it comes with {given})")
        brush = self.get(doc, "brush", "")
        b_lat = self.interval(self.get(brush, "latency_s", "brush"), "brush.latency_s", 0.0)
        p_miss = self.interval(self.get(brush, "p_miss", "brush"), "brush.p_miss", 0.0, 1.0)
        p_false = self.interval(self.get(brush, "p_false", "brush"), "brush.p_false", 0.0, 1.0)
        unmodelled = doc.get("unmodelled", {})
        if not isinstance(unmodelled, dict):
            raise self.fail("unmodelled", unmodelled, "must be an object")
        fit = doc.get("fit")
        if fit is not None and not isinstance(fit, dict):
            raise self.fail("fit", fit, "must be an object")
        return Envelope(robot=robot, control_period_s=period, motor_speed_cm_s=speeds, actuation_latency_s=act,
                        ir_latency_s=ir_lat, ir_max_range_cm=ir_range, ir_response=tuple(rows),
                        brush_latency_s=b_lat, brush_p_miss=p_miss, brush_p_false=p_false,
                        unmodelled=unmodelled, fit=fit, actuation_time_constant_s=tau, actuation_accel_cm_s2=accel,
                        ir_delay_s=ir_delay,
                        ir_refresh_s=ir_refresh, ir_robot_factor=robot_factor, ir_robot_response=robot_rows,
                        ir_robot_max_range_cm=robot_range, motor_speed_scale=scale,
                        motor_speed_scale_shared=shared, ir_incidence_exponent=incidence,
                        ir_beam_half_angle_deg=beam)

    def rows(self, rows_doc: Any, path: str) -> tuple[ResponseRow, ...]:
        """A response table: a non-empty list of rows in ascending distance, readings in 0..255."""
        if not isinstance(rows_doc, list) or not rows_doc:
            raise self.fail(path, rows_doc, "must be a non-empty list of rows")
        rows: list[ResponseRow] = []
        for i, r in enumerate(rows_doc):
            p = f"{path}[{i}]"
            d = self.number(self.get(r, "distance_cm", p), f"{p}.distance_cm")
            if d < 0:
                raise self.fail(f"{p}.distance_cm", d, "must be >= 0")
            if rows and d <= rows[-1].distance_cm:
                raise self.fail(f"{p}.distance_cm", d, "rows must be in ascending distance")
            iv = self.interval(r, p, 0.0, 255.0)
            rows.append(ResponseRow(d, iv.estimate, iv.low, iv.high))
        return tuple(rows)


def parse_envelope(text: str | bytes, source: str = "<string>") -> Envelope:
    """Parse and validate an envelope document.

    Raises:
        EnvelopeError: naming the source and the field.
    """
    try:
        doc = loads_bounded(text)
    except BoundedJsonError as exc:
        raise EnvelopeError(exc.located(source)) from None
    return _Reader(source).envelope(doc)


def read_envelope(path: str | Path) -> Envelope:
    """Read and validate an envelope file."""
    p = Path(path)
    try:
        text = p.read_bytes()
    except OSError as exc:
        raise EnvelopeError(f"{p}: cannot read file: {exc.strerror or exc}") from None
    return parse_envelope(text, str(p))


def envelope_json(env: Envelope) -> str:
    """Stable, indented JSON text."""
    return json.dumps(env.to_json(), indent=2) + "\n"


def write_envelope(env: Envelope, path: str | Path) -> None:
    """Write atomically (temporary file renamed into place)."""
    write_atomic(path, envelope_json(env).encode("utf-8"))


# --- presets ------------------------------------------------------------------------------------
THESIS_SPEEDS = {"fastforward": 33.0, "slowforward": 20.0, "stop": 0.0, "slowreverse": -20.0, "fastreverse": -33.0}


def thesis_preset() -> Envelope:
    """LEGACY preset from the thesis's hand-set noise (thesis-facts.md), not a measurement.

    Motor speeds: Table 3.1 with the widest per-trial noise (+-1.5 cm/s) on moving commands,
    stop exactly 0. Latencies 0 (the thesis's instantaneous sensing). IR: 90 cm range; the
    response rows are the reading of the garbled noise functions (band levels 1.0 / 0.8 /
    0.5 / 0.2 / 0.0 with function 1's uniform term taken as the full width of the interval),
    times 255. Brush: contact missed / false 1..5 % of readings.
    """
    def speed(v: float) -> Interval:
        return Interval.fixed(0.0) if v == 0 else Interval(v, v - 1.5, v + 1.5)

    bands = [(5.0, 1.0, 0.0), (20.0, 0.8, 0.8), (40.0, 0.5, 0.5), (60.0, 0.2, 0.2), (80.0, 0.0, 1.0)]
    rows = []
    for d, level, amp in bands:
        lo, hi = max(0.0, level - amp / 2), min(1.0, level + amp / 2)
        rows.append(ResponseRow(d, round(level * 255, 3), round(lo * 255, 3), round(hi * 255, 3)))
    return Envelope(
        robot=None, control_period_s=Interval.fixed(0.1),
        motor_speed_cm_s={w: {c: speed(v) for c, v in THESIS_SPEEDS.items()} for w in WHEELS},
        actuation_latency_s=Interval.fixed(0.0), ir_latency_s=Interval.fixed(0.0),
        ir_max_range_cm=Interval.fixed(90.0), ir_response=tuple(rows), brush_latency_s=Interval.fixed(0.0),
        brush_p_miss=Interval(0.02, 0.01, 0.05), brush_p_false=Interval(0.02, 0.01, 0.05),
        unmodelled={}, fit={"recordings": [], "samples": {"motor": 0, "ir": 0, "brush": 0},
                            "notes": ["legacy preset from the thesis's hand-set noise, not a measurement"]})


def perfect_preset() -> Envelope:
    """A perfect world: the thesis preset's estimates with no noise and zero latency."""
    t = thesis_preset()

    def fix(iv: Interval) -> Interval:
        return Interval.fixed(iv.estimate)

    return Envelope(
        robot=None, control_period_s=fix(t.control_period_s),
        motor_speed_cm_s={w: {c: fix(iv) for c, iv in d.items()} for w, d in t.motor_speed_cm_s.items()},
        actuation_latency_s=Interval.fixed(0.0), ir_latency_s=Interval.fixed(0.0),
        ir_max_range_cm=fix(t.ir_max_range_cm),
        ir_response=tuple(ResponseRow(r.distance_cm, r.estimate, r.estimate, r.estimate) for r in t.ir_response),
        brush_latency_s=Interval.fixed(0.0), brush_p_miss=Interval.fixed(0.0), brush_p_false=Interval.fixed(0.0),
        unmodelled={}, fit={"recordings": [], "samples": {"motor": 0, "ir": 0, "brush": 0},
                            "notes": ["perfect world: no noise, no latency"]})


PRESETS = {"thesis": thesis_preset, "perfect": perfect_preset}


# --- sampling -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TrialDraw:
    """One trial's per-robot draws (spec: drawn once per trial, uniformly from the intervals)."""

    control_period_s: float
    wheel_speed_cm_s: dict[str, dict[str, float]]
    actuation_latency_s: float
    ir_latency_s: float
    ir_max_range_cm: float
    brush_latency_s: float
    brush_p_miss: float
    brush_p_false: float
    actuation_time_constant_s: float = 0.0  # 0: the wheels take a new speed at once
    ir_delay_s: float | None = None  # sample-and-hold timing (None: every reading ir_latency_s old)
    ir_refresh_s: float = 0.0
    ir_phase_s: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)  # each IR sensor's first sample
    ir_robot_factor: float = 1.0  # a beam meeting the other robot reads this times the response
    ir_robot_max_range_cm: float | None = None  # with the robot's own table: 0 beyond this (None: no table)
    actuation_accel_cm_s2: float = math.inf  # the wheels' acceleration limit (inf: none)
    motor_speed_scale: float = 1.0  # the common factor wheel_speed_cm_s already holds (1: none)
    ir_incidence_exponent: float = 0.0  # a wall met at theta reads cos(theta)^this of the response (0: none)
    ir_beam_half_angle_deg: float | None = None  # the beam's cone half-angle (None: the contest set-up's)

    def latency_steps(self, dt_s: float) -> tuple[int, int, int]:
        """(actuation, IR, brush) latencies in physics steps of dt_s (IR: the delay under sample-and-hold)."""
        ir = self.ir_latency_s if self.ir_delay_s is None else self.ir_delay_s
        return (round(self.actuation_latency_s / dt_s), round(ir / dt_s), round(self.brush_latency_s / dt_s))

    def ir_age_s(self, t_s: float, sensor: int) -> float:
        """How old the world is that IR `sensor`'s reading at time t_s shows (s; clamped at the start).

        Sample-and-hold: the sensor samples at phase + j * refresh and a sample shows `delay`
        later, so a reading is delay plus the time since the last sample it can show."""
        if self.ir_delay_s is None or self.ir_refresh_s <= 0:
            return min(self.ir_latency_s, t_s)
        return min(float(held_age(t_s, self.ir_delay_s, self.ir_refresh_s, self.ir_phase_s[sensor])), t_s)


def wheel_step(v: float, target: float, dt_s: float, tau_s: float, accel_cm_s2: float) -> float:
    """A wheel's speed (cm/s) after dt_s toward `target`: the first-order lag's step (tau_s 0: all
    of the way), clipped to accel_cm_s2 * dt_s (inf: no limit). Worlds that step their wheels one
    by one (the twin, synthetic recordings) share this; the engine steps its batch in a kernel."""
    step = (target - v) * (1 - math.exp(-dt_s / tau_s) if tau_s > 0 else 1.0)
    if math.isfinite(accel_cm_s2):  # dt_s may be 0 (inf * 0 would be nan)
        lim = accel_cm_s2 * dt_s
        step = max(-lim, min(lim, step))
    return v + step


def held_age(t_s: Any, delay_s: Any, refresh_s: Any, phase_s: Any) -> Any:
    """The age (s) of a sample-and-hold reading at time t_s (arrays broadcast): the sensor samples
    at phase + j * refresh and a sample shows `delay` later, so a reading is the delay plus the
    time since the last sample it can show (a sample due exactly now is seen now)."""
    return delay_s + np.mod(t_s - delay_s - phase_s + 1e-9, refresh_s)


def draw_trial(env: Envelope, rng: np.random.Generator) -> TrialDraw:
    """The per-trial draws for one robot, in a fixed order (reproducible).

    The spec's aspects come first, in the spec's order; the extensions (lag, then IR delay,
    refresh and the four sensors' phases) are drawn after them and only when the envelope
    gives them, so an envelope without them draws exactly what it always did (the robot factor,
    the robot's own range, the acceleration limit, then the speeds' common factor, which
    multiplies every drawn wheel speed, then the walls' incidence exponent, then the beam's
    half-angle last of all)."""
    period = env.control_period_s.draw(rng)
    speeds = {w: {c: env.motor_speed_cm_s[w][c].draw(rng) for c in COMMANDS} for w in WHEELS}
    base = (period, speeds, env.actuation_latency_s.draw(rng), env.ir_latency_s.draw(rng),
            env.ir_max_range_cm.draw(rng), env.brush_latency_s.draw(rng), env.brush_p_miss.draw(rng),
            env.brush_p_false.draw(rng))
    tau = env.actuation_time_constant_s.draw(rng) if env.actuation_time_constant_s is not None else 0.0
    held: dict[str, Any] = {}
    if env.ir_delay_s is not None and env.ir_refresh_s is not None:
        delay, refresh = env.ir_delay_s.draw(rng), env.ir_refresh_s.draw(rng)
        p = rng.uniform(0.0, refresh, 4) if refresh > 0 else np.zeros(4)
        held = {"ir_delay_s": delay, "ir_refresh_s": refresh,
                "ir_phase_s": (float(p[0]), float(p[1]), float(p[2]), float(p[3]))}
    factor = env.ir_robot_factor.draw(rng) if env.ir_robot_factor is not None else 1.0
    robot_range = env.robot_own[1].draw(rng) if env.robot_own is not None else None
    accel = env.actuation_accel_cm_s2.draw(rng) if env.actuation_accel_cm_s2 is not None else math.inf
    scale = 1.0
    if env.motor_speed_scale is not None:
        scale = env.motor_speed_scale.draw(rng)
        speeds = {w: {c: v * scale for c, v in speeds[w].items()} for w in WHEELS}
        base = (period, speeds, *base[2:])
    incidence = env.ir_incidence_exponent.draw(rng) if env.ir_incidence_exponent is not None else 0.0
    beam = env.ir_beam_half_angle_deg.draw(rng) if env.ir_beam_half_angle_deg is not None else None
    return TrialDraw(*base, actuation_time_constant_s=tau, ir_robot_factor=factor,
                     ir_robot_max_range_cm=robot_range, actuation_accel_cm_s2=accel, motor_speed_scale=scale,
                     ir_incidence_exponent=incidence, ir_beam_half_angle_deg=beam, **held)


def at_estimates(env: Envelope) -> Envelope:
    """The envelope with every interval at its estimate (a forecast at calibration's best values:
    benchmarks/envelope_forecast.py --at-estimates). The response tables keep their bands, which
    are each reading's noise, and the IR sensors' phases are still drawn per trial."""
    fixed: dict[str, Any] = {f.name: Interval.fixed(getattr(env, f.name).estimate)
                             for f in dataclasses.fields(env) if isinstance(getattr(env, f.name), Interval)}
    fixed["motor_speed_cm_s"] = {w: {c: Interval.fixed(iv.estimate) for c, iv in d.items()}
                                 for w, d in env.motor_speed_cm_s.items()}
    return dataclasses.replace(env, **fixed)


def fixed_at(env: Envelope, draw: TrialDraw) -> Envelope:
    """The envelope that draws `draw` at every trial: each interval the draw took a value from
    holds that value alone (a reality that is one point of the envelope, the same in every
    trial). Kept as they are: the response tables (their bands are each reading's noise), the
    IR sensors' phases (each trial starts the sensors afresh) and the speeds' common factor,
    which must not have been drawn (`draw.motor_speed_scale` 1; the factor is a battery's
    charge, known per trial, `bench.score.at_charge`)."""
    if draw.motor_speed_scale != 1.0:
        raise ValueError("fixed_at: draw the speeds without their common factor (motor_speed_scale None)")
    fix = Interval.fixed
    out = dataclasses.replace(
        env, control_period_s=fix(draw.control_period_s),
        motor_speed_cm_s={w: {c: fix(v) for c, v in draw.wheel_speed_cm_s[w].items()} for w in WHEELS},
        actuation_latency_s=fix(draw.actuation_latency_s), ir_latency_s=fix(draw.ir_latency_s),
        ir_max_range_cm=fix(draw.ir_max_range_cm), brush_latency_s=fix(draw.brush_latency_s),
        brush_p_miss=fix(draw.brush_p_miss), brush_p_false=fix(draw.brush_p_false))
    if env.actuation_time_constant_s is not None:
        out = dataclasses.replace(out, actuation_time_constant_s=fix(draw.actuation_time_constant_s))
    if env.ir_delay_s is not None and env.ir_refresh_s is not None and draw.ir_delay_s is not None:
        out = dataclasses.replace(out, ir_delay_s=fix(draw.ir_delay_s), ir_refresh_s=fix(draw.ir_refresh_s))
    if env.ir_robot_factor is not None:
        out = dataclasses.replace(out, ir_robot_factor=fix(draw.ir_robot_factor))
    if env.ir_robot_max_range_cm is not None and draw.ir_robot_max_range_cm is not None:
        out = dataclasses.replace(out, ir_robot_max_range_cm=fix(draw.ir_robot_max_range_cm))
    if env.actuation_accel_cm_s2 is not None:
        out = dataclasses.replace(out, actuation_accel_cm_s2=fix(draw.actuation_accel_cm_s2))
    if env.ir_incidence_exponent is not None:
        out = dataclasses.replace(out, ir_incidence_exponent=fix(draw.ir_incidence_exponent))
    if env.ir_beam_half_angle_deg is not None and draw.ir_beam_half_angle_deg is not None:
        out = dataclasses.replace(out, ir_beam_half_angle_deg=fix(draw.ir_beam_half_angle_deg))
    return out


def shared_speed_scale(envs: tuple[Envelope, Envelope], draws: tuple[TrialDraw, TrialDraw]
                       ) -> tuple[TrialDraw, TrialDraw]:
    """The contest's two draws with the speeds' common factor drawn together, where both envelopes
    say so (`motor_speed_scale_shared`): the second robot takes the first's point of its own
    interval (the same fraction of the way from low to high), its speeds rescaled to match.
    Each robot's draws are made first, in their order, so nothing else a contest draws changes."""
    a, b = envs
    if not (a.motor_speed_scale_shared and b.motor_speed_scale_shared) or a.motor_speed_scale is None \
            or b.motor_speed_scale is None:
        return draws
    ia, ib = a.motor_speed_scale, b.motor_speed_scale
    q = 0.5 if ia.high <= ia.low else (draws[0].motor_speed_scale - ia.low) / (ia.high - ia.low)
    scale = ib.low + q * (ib.high - ib.low)
    k = scale / draws[1].motor_speed_scale  # both >= SPEED_SCALE_RANGE[0] > 0
    speeds = {w: {c: v * k for c, v in draws[1].wheel_speed_cm_s[w].items()} for w in WHEELS}
    return draws[0], dataclasses.replace(draws[1], wheel_speed_cm_s=speeds, motor_speed_scale=scale)


def response_bounds(env: Envelope, distance_cm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Low and high raw reading at each distance (linear interpolation between rows, flat outside)."""
    return table_bounds(env.ir_response, distance_cm)


def table_bounds(rows: tuple[ResponseRow, ...], distance_cm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A response table's low and high at each distance (linear between rows, flat outside)."""
    d = np.array([r.distance_cm for r in rows])
    return np.interp(distance_cm, d, [r.low for r in rows]), np.interp(distance_cm, d, [r.high for r in rows])


def wall_incidence(rows: tuple[ResponseRow, ...], distance_cm: float, cos_incidence: float, exponent: float,
                   max_range_cm: float) -> tuple[float, bool]:
    """A wall's reading at an angle of incidence (extension `ir.incidence_exponent`): the factor on
    the response, cos ** exponent, and whether the reading is seen, the response's estimate at the
    distance times the factor at least its estimate at the range (the threshold acts on the
    returned signal; the estimate as `signal_curve` takes it). A wall met square on, or an
    exponent of 0, is (1, True): the spec's reading, cut off by distance alone. The simulator's
    kernel (`sim.world.kernels.readings`) does the same."""
    f = max(cos_incidence, 0.0) ** exponent if exponent > 0 else 1.0
    if f >= 1.0:
        return 1.0, True
    x = [r.distance_cm for r in rows]
    est = signal_curve(rows)
    return f, float(np.interp(distance_cm, x, est)) * f >= float(np.interp(max_range_cm, x, est))


def signal_curve(rows: tuple[ResponseRow, ...]) -> np.ndarray:
    """The response's estimate at each row as the incidence extension's signal test takes it:
    never rising with distance (each row at most the lowest of the rows before it), so that a
    measured table whose last row sits a little above the one before it (readings near a
    cut-off are the brighter ones) cannot cut off a wall met almost square on short of the range."""
    return np.minimum.accumulate(np.array([r.estimate for r in rows], float))


def sample_ir(env: Envelope, distance_cm: np.ndarray, max_range_cm: np.ndarray | float,
              rng: np.random.Generator) -> np.ndarray:
    """Raw IR readings (int, 0..255) for beam distances; 0 beyond the drawn maximum range.

    `distance_cm` may hold inf (nothing hit). Shapes broadcast; one uniform draw per reading.
    """
    dist = np.asarray(distance_cm, dtype=float)
    lo, hi = response_bounds(env, np.where(np.isfinite(dist), dist, 0.0))
    u = rng.random(dist.shape)
    raw = np.rint(lo + u * (hi - lo))
    raw = np.where(dist > max_range_cm, 0.0, raw)
    return np.clip(raw, 0, 255).astype(np.int64)


def sample_brush(touching: np.ndarray, p_miss: np.ndarray | float, p_false: np.ndarray | float,
                 rng: np.random.Generator) -> np.ndarray:
    """Switch readings (0/1): a touch is missed with p_miss, a false contact appears with p_false."""
    t = np.asarray(touching, dtype=bool)
    u = rng.random(t.shape)
    return np.where(t, u >= p_miss, u < p_false).astype(np.int64)


class DelayLine:
    """A per-channel delay of whole steps: push the current value, get the value `delay` steps ago.

    Args:
        initial: the value reported before `delay` steps have been pushed, shape (C,).
        delay_steps: per-channel delays (C,) in steps (>= 0).
    """

    def __init__(self, initial: np.ndarray, delay_steps: np.ndarray):
        self.delay = np.asarray(delay_steps, dtype=np.int64)
        if (self.delay < 0).any():
            raise ValueError("delays must be >= 0")
        init = np.asarray(initial)
        self.size = int(self.delay.max(initial=0)) + 1
        self.buf = np.repeat(init[None, ...], self.size, axis=0)
        self.t = 0
        self.cols = np.arange(init.shape[0])

    def push(self, value: np.ndarray) -> np.ndarray:
        """Store this step's value; return each channel's value from `delay` steps ago."""
        self.buf[self.t % self.size] = value
        out = self.buf[(self.t - self.delay) % self.size, self.cols]
        self.t += 1
        return out
