"""Recordings (`gapbench.recording/1`): read and validate a recording directory, or write one."""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from calibration.clock import BoardClock, clock_from_json, from_arrivals
from calibration.errors import RecordingError
from sim.config import Obstacle  # the one obstacle type (the recording's boxes are the simulator's)
from sim.envelope import COMMANDS
from sim.files import BoundedJsonError, loads_bounded

RECORDING_FORMAT = "gapbench.recording/1"
FRAMES_COLUMNS = ("frame", "t")
TELEMETRY_COLUMNS = (
    "t",
    "robot",
    "board_ms",
    "seq",
    "ir1",
    "ir2",
    "ir3",
    "ir4",
    "b1",
    "b2",
    "b3",
    "b4",
    "hall",
    "motor_left",
    "motor_right",
)
SENSOR_TYPES = ("ir", "brush")


@dataclass(frozen=True)
class ArenaMarker:
    """A marker lying on the floor: id, centre (cm), side of the black square (cm), yaw (deg)."""

    id: int
    center_cm: tuple[float, float]
    size_cm: float
    yaw_deg: float = 90.0


@dataclass(frozen=True)
class SensorMount:
    """A sensor's mounting pose in the robot frame (cm, deg); `length_cm` for brushes."""

    id: str
    type: str
    pos_cm: tuple[float, float]
    yaw_deg: float
    length_cm: float = 0.0

    @property
    def channel(self) -> int:
        """Telemetry column index 0..3 (IR1 -> ir1, Brush3 -> b3)."""
        return int(self.id[-1]) - 1


@dataclass(frozen=True, kw_only=True)
class RobotSpec:
    """Everything the recording says about one robot."""

    name: str
    marker_id: int
    marker_size_cm: float
    marker_offset_cm: tuple[float, float]
    marker_yaw_deg: float
    marker_height_cm: float
    wheel_base_cm: float
    footprint_cm: tuple[tuple[float, float], ...]
    sensors: tuple[SensorMount, ...]
    genotype: str | None = None

    def sensors_of(self, kind: str) -> tuple[SensorMount, ...]:
        return tuple(s for s in self.sensors if s.type == kind)


@dataclass
class Telemetry:
    """One robot's telemetry rows, in arrival order (arrays of equal length)."""

    t: np.ndarray
    board_ms: np.ndarray
    seq: np.ndarray
    ir: np.ndarray  # (n, 4) raw 0..255
    brush: np.ndarray  # (n, 4) 0/1
    hall: np.ndarray
    motor_left: np.ndarray  # command index into sim.envelope.COMMANDS
    motor_right: np.ndarray

    @property
    def lost(self) -> int:
        """Lines lost in transit (gaps in seq)."""
        if len(self.seq) < 2:
            return 0
        d = np.diff(self.seq)
        return int(np.clip(d - 1, 0, None).sum())


@dataclass(kw_only=True)
class Recording:
    """A validated recording; `issues` counts what was degraded (bad rows, losses)."""

    path: Path
    kind: str
    protocol: str
    arena_cm: tuple[float, float]
    obstacles: tuple[Obstacle, ...]
    video: Path
    K: np.ndarray
    dist: np.ndarray
    dictionary: str
    arena_markers: tuple[ArenaMarker, ...]
    robots: dict[str, RobotSpec]
    frame_index: np.ndarray  # video frame numbers with a timestamp, ascending
    frame_t: np.ndarray  # when each frame shows the world: frames.csv's grab time minus camera.latency_s
    telemetry: dict[str, Telemetry]
    issues: dict[str, int] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)
    camera_latency_s: float = 0.0  # camera.latency_s: world -> grab (s)
    camera_latency_sd_s: float = 0.0
    clocks: dict[str, BoardClock] = field(default_factory=dict)  # trial.clocks: each board's clock on the host's

    def board_clock(self, robot: str) -> BoardClock:
        """The robot's board clock on the host clock: the trial's ping estimate where the recording
        has one, else the lower envelope of telemetry arrival minus board time."""
        if robot in self.clocks:
            return self.clocks[robot]
        tel = self.telemetry.get(robot)
        if tel is None:
            return from_arrivals(np.zeros(0), np.zeros(0))
        return from_arrivals(tel.t, tel.board_ms)

    @property
    def grab_t(self) -> np.ndarray:
        """frames.csv's grab times (host s): `frame_t` with the camera latency added back."""
        return self.frame_t + self.camera_latency_s

    def frame_times(self) -> dict[int, float]:
        return dict(zip(self.frame_index.tolist(), self.frame_t.tolist(), strict=True))


# --- reading ---------------------------------------------------------------------------------------
class _Doc:
    """Typed access to recording.json with messages naming the file and the field."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, path: str, value: object, reason: str) -> RecordingError:
        shown = value if isinstance(value, str) else json.dumps(value, default=str)
        if len(shown) > 60:
            shown = shown[:57] + "..."
        return RecordingError(
            f"{self.source}: field {path} = {shown!r}: {reason}"
            if isinstance(value, str)
            else f"{self.source}: field {path} = {shown}: {reason}"
        )

    def get(self, obj: Any, key: str, path: str, default: Any = ...) -> Any:
        if not isinstance(obj, dict):
            raise self.fail(path or "(document)", obj, "must be an object")
        if key not in obj:
            if default is not ...:
                return default
            raise RecordingError(f"{self.source}: field {path + '.' if path else ''}{key} is missing")
        return obj[key]

    def number(self, obj: Any, key: str, path: str, default: Any = ..., positive: bool = False) -> float:
        v = self.get(obj, key, path, default)
        p = f"{path}.{key}" if path else key
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise self.fail(p, v, "must be a finite number")
        if positive and v <= 0:
            raise self.fail(p, v, "must be > 0")
        return float(v)

    def point(self, obj: Any, key: str, path: str, default: Any = ...) -> tuple[float, float]:
        v = self.get(obj, key, path, default)
        p = f"{path}.{key}"
        if (
            not isinstance(v, (list, tuple))
            or len(v) != 2
            or not all(isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c) for c in v)
        ):
            raise self.fail(p, v, "must be [x, y] in cm")
        return float(v[0]), float(v[1])

    def integer(self, obj: Any, key: str, path: str) -> int:
        v = self.get(obj, key, path)
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise self.fail(f"{path}.{key}", v, "must be a non-negative integer")
        return v


def _matrix(doc: _Doc, cam: Any) -> tuple[np.ndarray, np.ndarray]:
    K = doc.get(cam, "K", "camera")
    try:
        Km = np.array(K, dtype=float)
    except (TypeError, ValueError):
        raise doc.fail("camera.K", K, "must be a 3x3 matrix of numbers") from None
    if Km.shape != (3, 3) or not np.isfinite(Km).all() or Km[0, 0] <= 0 or Km[1, 1] <= 0 or Km[2, 2] != 1:
        raise doc.fail("camera.K", K, "must be [[fx,0,cx],[0,fy,cy],[0,0,1]] with fx, fy > 0")
    dist = doc.get(cam, "dist", "camera", [0, 0, 0, 0, 0])
    try:
        dm = np.array(dist, dtype=float).ravel()
    except (TypeError, ValueError):
        raise doc.fail("camera.dist", dist, "must be a list of numbers") from None
    if dm.size not in (4, 5, 8, 12, 14) or not np.isfinite(dm).all():
        raise doc.fail("camera.dist", dist, "must hold 4, 5, 8, 12 or 14 OpenCV distortion coefficients")
    return Km, dm


def _robot(doc: _Doc, name: str, rd: Any, marker: Any) -> RobotSpec:
    p = f"robots.{name}"
    mp = f"markers.robots.{name}"
    fp = doc.get(rd, "footprint_cm", p)
    if not isinstance(fp, list) or len(fp) < 3:
        raise doc.fail(f"{p}.footprint_cm", fp, "must be a polygon of >= 3 [x, y] points")
    footprint = tuple(doc.point({"v": q}, "v", f"{p}.footprint_cm[{i}]") for i, q in enumerate(fp))
    sensors = []
    sd = doc.get(rd, "sensors", p, [])
    if not isinstance(sd, list):
        raise doc.fail(f"{p}.sensors", sd, "must be a list")
    for i, s in enumerate(sd):
        sp = f"{p}.sensors[{i}]"
        kind = doc.get(s, "type", sp)
        if kind not in SENSOR_TYPES:
            raise doc.fail(f"{sp}.type", kind, f"must be one of {', '.join(SENSOR_TYPES)}")
        sid = doc.get(s, "id", sp)
        prefix = "IR" if kind == "ir" else "Brush"
        if not isinstance(sid, str) or sid not in {f"{prefix}{k}" for k in range(1, 5)}:
            raise doc.fail(f"{sp}.id", sid, f"must be {prefix}1..{prefix}4 for a {kind} sensor")
        length = doc.number(s, "length_cm", sp, 20.0 if kind == "brush" else 0.0)
        sensors.append(SensorMount(sid, kind, doc.point(s, "pos_cm", sp), doc.number(s, "yaw_deg", sp, 0.0), length))
    genotype = doc.get(rd, "genotype", p, None)
    if genotype is not None and not isinstance(genotype, str):
        raise doc.fail(f"{p}.genotype", genotype, "must be a relative path")
    return RobotSpec(
        name=name,
        marker_id=doc.integer(marker, "id", mp),
        marker_size_cm=doc.number(marker, "size_cm", mp, positive=True),
        marker_offset_cm=doc.point(rd, "marker_offset_cm", p, [0, 0]),
        marker_yaw_deg=doc.number(rd, "marker_yaw_deg", p, 0.0),
        marker_height_cm=doc.number(rd, "marker_height_cm", p),
        wheel_base_cm=doc.number(rd, "wheel_base_cm", p, positive=True),
        footprint_cm=footprint,
        sensors=tuple(sensors),
        genotype=genotype,
    )


def _csv_rows(path: Path, columns: tuple[str, ...]) -> tuple[list[list[str]], int]:
    """Rows of a CSV file whose header must be `columns`; returns (rows, header line number)."""
    if not path.is_file():
        raise RecordingError(f"{path}: file is missing")
    try:
        with path.open(newline="") as fh:
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise RecordingError(f"{path}: cannot read: {exc}") from None
    if not rows:
        raise RecordingError(f"{path}: header is missing (expected {','.join(columns)})")
    header = [c.strip() for c in rows[0]]
    if tuple(header) != columns:
        raise RecordingError(f"{path}: field header = {','.join(header)!r}: expected {','.join(columns)}")
    return rows[1:], 1


MAX_TIME_S = 1e9  # host clock stamps beyond 30 years are corrupt, not late
MAX_COUNT = 2**53  # frame numbers, board milliseconds and sequence numbers


def _frames(path: Path) -> tuple[np.ndarray, np.ndarray, int]:
    rows, _ = _csv_rows(path, FRAMES_COLUMNS)
    idx, ts, bad = [], [], 0
    for r in rows:
        try:
            i, t = int(r[0]), float(r[1])
        except (ValueError, IndexError):
            bad += 1
            continue
        if len(r) != 2 or not 0 <= i < MAX_COUNT or not math.isfinite(t) or abs(t) > MAX_TIME_S:
            bad += 1
            continue
        idx.append(i)
        ts.append(t)
    fi, ft = np.array(idx, dtype=np.int64), np.array(ts, dtype=float)
    order = np.argsort(fi, kind="stable")
    fi, ft = fi[order], ft[order]
    keep = np.ones(len(fi), bool)
    keep[1:] = (np.diff(fi) > 0) & (np.diff(ft) > 0)  # duplicate frame numbers / time going back
    bad += int((~keep).sum())
    return fi[keep], ft[keep], bad


def _telemetry(path: Path, names: set[str]) -> tuple[dict[str, Telemetry], int]:
    rows, _ = _csv_rows(path, TELEMETRY_COLUMNS)
    cmd = {c: i for i, c in enumerate(COMMANDS)}
    cols: dict[str, list[list[float]]] = {n: [] for n in names}
    bad = 0
    for lineno, r in enumerate(rows, start=2):
        if len(r) != len(TELEMETRY_COLUMNS):
            bad += 1
            continue
        robot = r[1].strip()
        if robot not in names:
            raise RecordingError(
                f"{path}:{lineno}: field robot = {robot!r}: not a robot of recording.json ({', '.join(sorted(names))})"
            )
        try:
            vals = [float(r[0]), int(r[2]), int(r[3])] + [int(v) for v in r[4:13]]
            vals += [cmd[r[13].strip()], cmd[r[14].strip()]]
        except (ValueError, KeyError):
            bad += 1
            continue
        if (
            not math.isfinite(vals[0])
            or abs(vals[0]) > MAX_TIME_S
            or not (0 <= vals[1] < MAX_COUNT and 0 <= vals[2] < MAX_COUNT)
            or not all(0 <= v <= 255 for v in vals[3:7])
            or not all(v in (0, 1) for v in vals[7:12])
        ):
            bad += 1
            continue
        cols[robot].append(vals)
    out = {}
    for n, rows_of in cols.items():
        a = np.array(rows_of, dtype=float).reshape(-1, 14)
        a = a[np.argsort(a[:, 0], kind="stable")]
        out[n] = Telemetry(
            t=a[:, 0],
            board_ms=a[:, 1].astype(np.int64),
            seq=a[:, 2].astype(np.int64),
            ir=a[:, 3:7].astype(np.int64),
            brush=a[:, 7:11].astype(np.int64),
            hall=a[:, 11].astype(np.int64),
            motor_left=a[:, 12].astype(np.int64),
            motor_right=a[:, 13].astype(np.int64),
        )
    return out, bad


def read_recording(path: str | Path) -> Recording:
    """Read and validate a recording directory.

    Raises:
        RecordingError: a missing file, a wrong column, an unknown dictionary, inconsistent robot
            names, ... with the file and the field named.
    """
    root = Path(path)
    if not root.is_dir():
        raise RecordingError(f"{root}: not a recording directory")
    meta_path = root / "recording.json"
    if not meta_path.is_file():
        raise RecordingError(f"{meta_path}: file is missing")
    try:
        meta = loads_bounded(meta_path.read_bytes())
    except BoundedJsonError as exc:
        raise RecordingError(exc.located(str(meta_path))) from None
    except OSError as exc:
        raise RecordingError(f"{meta_path}: cannot read: {exc.strerror or exc}") from None
    doc = _Doc(str(meta_path))
    fmt = doc.get(meta, "format", "")
    if fmt != RECORDING_FORMAT:
        raise doc.fail("format", fmt, f"unknown format (expected {RECORDING_FORMAT})")
    kind = doc.get(meta, "kind", "")
    if kind not in ("calibration", "contest"):
        raise doc.fail("kind", kind, "must be calibration or contest")
    protocol = doc.get(meta, "protocol", "", "")
    if not isinstance(protocol, str):
        raise doc.fail("protocol", protocol, "must be a string")
    arena = doc.get(meta, "arena", "")
    arena_cm = (
        doc.number(arena, "width_cm", "arena", positive=True),
        doc.number(arena, "height_cm", "arena", positive=True),
    )
    obstacles = []
    obs = doc.get(arena, "obstacles", "arena", [])
    if not isinstance(obs, list):
        raise doc.fail("arena.obstacles", obs, "must be a list")
    for i, o in enumerate(obs):
        op = f"arena.obstacles[{i}]"
        size = doc.point(o, "size_cm", op)
        if min(size) <= 0:
            raise doc.fail(f"{op}.size_cm", list(size), "must be positive")
        obstacles.append(
            Obstacle(center_cm=doc.point(o, "center_cm", op), size_cm=size, yaw_deg=doc.number(o, "yaw_deg", op, 0.0))
        )
    cam = doc.get(meta, "camera", "")
    K, dist = _matrix(doc, cam)
    video_name = doc.get(cam, "video", "camera", "video.mp4")
    frames_name = doc.get(cam, "frames", "camera", "frames.csv")
    for key, name in (("video", video_name), ("frames", frames_name)):
        if not isinstance(name, str) or not name:
            raise doc.fail(f"camera.{key}", name, "must be a file name")
    video = root / video_name
    if not video.is_file():
        raise RecordingError(f"{video}: file is missing (camera.video in {meta_path})")
    markers = doc.get(meta, "markers", "")
    dictionary = doc.get(markers, "dictionary", "markers")
    if not isinstance(dictionary, str) or not dictionary.startswith("DICT_") or not hasattr(cv2.aruco, dictionary):
        raise doc.fail("markers.dictionary", dictionary, "not an OpenCV predefined ArUco dictionary")
    n_ids = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary)).bytesList.shape[0]
    am = doc.get(markers, "arena", "markers")
    if not isinstance(am, list) or len(am) < 4:
        raise doc.fail("markers.arena", am, "needs at least 4 floor markers")
    arena_markers = []
    for i, m in enumerate(am):
        mp = f"markers.arena[{i}]"
        arena_markers.append(
            ArenaMarker(
                doc.integer(m, "id", mp),
                doc.point(m, "center_cm", mp),
                doc.number(m, "size_cm", mp, positive=True),
                doc.number(m, "yaw_deg", mp, 90.0),
            )
        )
    rm = doc.get(markers, "robots", "markers")
    robots_doc = doc.get(meta, "robots", "")
    if not isinstance(rm, dict) or not isinstance(robots_doc, dict) or not robots_doc:
        raise doc.fail("robots", robots_doc, "must be a non-empty object of robots")
    if set(rm) != set(robots_doc):
        raise doc.fail(
            "markers.robots", sorted(rm), f"robot names disagree with robots ({', '.join(sorted(robots_doc))})"
        )
    robots = {n: _robot(doc, n, robots_doc[n], rm[n]) for n in sorted(robots_doc)}
    ids = [m.id for m in arena_markers] + [r.marker_id for r in robots.values()]
    for i in ids:
        if i >= n_ids:
            raise doc.fail("markers", i, f"marker id not in {dictionary} (0..{n_ids - 1})")
    if len(set(ids)) != len(ids):
        raise doc.fail("markers", ids, "marker ids must be distinct")
    tel_name = doc.get(meta, "telemetry", "", "telemetry.csv")
    if not isinstance(tel_name, str) or not tel_name:
        raise doc.fail("telemetry", tel_name, "must be a file name")
    latency = doc.number(cam, "latency_s", "camera", 0.0)
    latency_sd = doc.number(cam, "latency_sd_s", "camera", 0.0)
    if not 0.0 <= latency <= 2.0:
        raise doc.fail("camera.latency_s", latency, "must be between 0 and 2 s")
    if latency_sd < 0:
        raise doc.fail("camera.latency_sd_s", latency_sd, "must not be negative")
    clocks = {}
    trial = meta.get("trial", {})
    clocks_doc = trial.get("clocks", {}) if isinstance(trial, dict) else {}
    if not isinstance(clocks_doc, dict):
        raise doc.fail("trial.clocks", clocks_doc, "must be an object of robots")
    for name, cd in clocks_doc.items():
        if name not in robots:
            raise doc.fail(f"trial.clocks.{name}", name, "not a robot of the recording")
        try:
            clock = clock_from_json(cd)
        except ValueError as exc:
            raise doc.fail(f"trial.clocks.{name}", cd, str(exc)) from None
        if clock is not None:
            clocks[name] = clock
    fi, ft, bad_frames = _frames(root / frames_name)
    telemetry, bad_tel = _telemetry(root / tel_name, set(robots))
    issues = {
        "bad_frame_rows": bad_frames,
        "bad_telemetry_rows": bad_tel,
        "lost_telemetry_lines": sum(t.lost for t in telemetry.values()),
    }
    return Recording(
        path=root,
        kind=kind,
        protocol=protocol,
        arena_cm=arena_cm,
        obstacles=tuple(obstacles),
        video=video,
        K=K,
        dist=dist,
        dictionary=dictionary,
        arena_markers=tuple(arena_markers),
        robots=robots,
        frame_index=fi,
        frame_t=ft - latency,
        telemetry=telemetry,
        issues=issues,
        meta=meta,
        camera_latency_s=latency,
        camera_latency_sd_s=latency_sd,
        clocks=clocks,
    )
