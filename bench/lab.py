"""The lab configuration (`lab.toml`): camera intrinsics, floor markers, robot markers, wheel base.

```toml
[camera]
K = [[700.0, 0.0, 639.5], [0.0, 700.0, 359.5], [0.0, 0.0, 1.0]]
dist = [0, 0, 0, 0, 0]
latency_s = 0.07      # optional: world -> grab (s), subtracted from every frame time
latency_sd_s = 0.005  # optional: its spread (s)
fps = 30              # optional: the camera's nominal frame rate, for the timing gates

[markers]
dictionary = "DICT_4X4_50"
arena = [{ id = 0, center_cm = [18, 18], size_cm = 12, yaw_deg = 90 }, ...]

[robots.pred]
marker_id = 10
marker_size_cm = 10
marker_offset_cm = [-2, 0]
marker_yaw_deg = 0
marker_height_cm = 12
wheel_base_cm = 11
```
Sensor mounting poses and footprints come from the robots' genomes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bench.errors import CliError
from calibration.recording import ArenaMarker, RobotSpec, SensorMount
from sim.chassis import BRUSH_LENGTH_CM, WHEEL_BASE_CM
from sim.files import write_atomic

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]


@dataclass(frozen=True, kw_only=True)
class LabRobot:
    """What the lab knows of one robot besides its genome."""

    marker_id: int
    marker_size_cm: float = 10.0
    marker_offset_cm: tuple[float, float] = (0.0, 0.0)
    marker_yaw_deg: float = 0.0
    marker_height_cm: float = 12.0
    wheel_base_cm: float = WHEEL_BASE_CM


@dataclass(frozen=True, kw_only=True)
class Lab:
    """lab.toml. `latency_s`/`latency_sd_s`: the camera's latency from the world to the grab and its
    spread (s); `fps`: its nominal frame rate (None: taken from the stream)."""

    K: list[list[float]]
    dist: list[float]
    dictionary: str
    arena_markers: tuple[ArenaMarker, ...]
    robots: dict[str, LabRobot]
    latency_s: float = 0.0
    latency_sd_s: float = 0.0
    fps: float | None = None


def _num(source: str, path: str, v: Any, positive: bool = False) -> float:
    def bad() -> CliError:
        shown = repr(v) if len(repr(v)) <= 40 else repr(v)[:40] + "..."
        return CliError(f"{source}: field {path} = {shown}: must be a {'positive ' if positive else ''}number")

    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise bad()
    try:
        f = float(v)
    except OverflowError:
        raise bad() from None
    if not math.isfinite(f) or abs(f) > 1e12 or (positive and f <= 0):
        raise bad()
    return f


def _pair(source: str, path: str, v: Any) -> tuple[float, float]:
    if not isinstance(v, list) or len(v) != 2:
        raise CliError(f"{source}: field {path} = {v!r}: must be [x, y]")
    return _num(source, path, v[0]), _num(source, path, v[1])


def read_lab(path: str | Path) -> Lab:
    """Read and validate lab.toml (one-line errors naming the file and the field)."""
    p = Path(path)
    src = str(p)
    try:
        doc = tomllib.loads(p.read_bytes().decode("utf-8"))
    except OSError as exc:
        raise CliError(f"{src}: cannot read: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise CliError(f"{src}: byte {exc.start}: not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise CliError(f"{src}: not valid TOML: {exc}") from None
    except (RecursionError, ValueError) as exc:  # nesting or integers beyond what the reader takes
        raise CliError(f"{src}: not a readable lab file ({str(exc)[:60] or type(exc).__name__})") from None
    cam = doc.get("camera")
    if not isinstance(cam, dict) or "K" not in cam:
        raise CliError(f"{src}: field camera.K is missing")
    K = cam["K"]
    if not isinstance(K, list) or len(K) != 3 or not all(isinstance(r, list) and len(r) == 3 for r in K):
        raise CliError(f"{src}: field camera.K = {K!r}: must be a 3x3 matrix")
    Kf = [[_num(src, "camera.K", v) for v in row] for row in K]
    dist = cam.get("dist", [0, 0, 0, 0, 0])
    if not isinstance(dist, list):
        raise CliError(f"{src}: field camera.dist = {dist!r}: must be a list")
    distf = [_num(src, "camera.dist", v) for v in dist]
    latency = _num(src, "camera.latency_s", cam.get("latency_s", 0.0))
    if not 0.0 <= latency <= 2.0:
        raise CliError(f"{src}: field camera.latency_s = {latency!r}: must be between 0 and 2 s")
    latency_sd = _num(src, "camera.latency_sd_s", cam.get("latency_sd_s", 0.0))
    if latency_sd < 0:
        raise CliError(f"{src}: field camera.latency_sd_s = {latency_sd!r}: must not be negative")
    fps = _num(src, "camera.fps", cam["fps"], True) if "fps" in cam else None
    mk = doc.get("markers", {})
    dictionary = mk.get("dictionary", "DICT_4X4_50") if isinstance(mk, dict) else None
    if not isinstance(dictionary, str):
        raise CliError(f"{src}: field markers.dictionary = {dictionary!r}: must be a name")
    arena = mk.get("arena", []) if isinstance(mk, dict) else []
    if not isinstance(arena, list) or len(arena) < 4:
        raise CliError(f"{src}: field markers.arena: needs at least 4 floor markers")
    markers = []
    for i, m in enumerate(arena):
        mp = f"markers.arena[{i}]"
        if not isinstance(m, dict) or not isinstance(m.get("id"), int):
            raise CliError(f"{src}: field {mp}.id: must be an integer")
        markers.append(
            ArenaMarker(
                m["id"],
                _pair(src, f"{mp}.center_cm", m.get("center_cm")),
                _num(src, f"{mp}.size_cm", m.get("size_cm"), True),
                _num(src, f"{mp}.yaw_deg", m.get("yaw_deg", 90.0)),
            )
        )
    robots = {}
    rd = doc.get("robots", {})
    if not isinstance(rd, dict) or not rd:
        raise CliError(f"{src}: field robots: needs a [robots.NAME] table per robot")
    for name, r in rd.items():
        rp = f"robots.{name}"
        if not isinstance(r, dict) or not isinstance(r.get("marker_id"), int):
            raise CliError(f"{src}: field {rp}.marker_id: must be an integer")
        robots[name] = LabRobot(
            marker_id=r["marker_id"],
            marker_size_cm=_num(src, f"{rp}.marker_size_cm", r.get("marker_size_cm", 10), True),
            marker_offset_cm=_pair(src, f"{rp}.marker_offset_cm", r.get("marker_offset_cm", [0, 0])),
            marker_yaw_deg=_num(src, f"{rp}.marker_yaw_deg", r.get("marker_yaw_deg", 0)),
            marker_height_cm=_num(src, f"{rp}.marker_height_cm", r.get("marker_height_cm", 12), True),
            wheel_base_cm=_num(src, f"{rp}.wheel_base_cm", r.get("wheel_base_cm", WHEEL_BASE_CM), True),
        )
    return Lab(K=Kf, dist=distf, dictionary=dictionary, arena_markers=tuple(markers), robots=robots,
               latency_s=latency, latency_sd_s=latency_sd, fps=fps)


def lab_toml(lab: Lab) -> str:
    """The lab as TOML text."""

    def num(v: float) -> str:
        return repr(float(v))

    lines = [
        "[camera]",
        "K = [" + ", ".join("[" + ", ".join(num(v) for v in r) + "]" for r in lab.K) + "]",
        "dist = [" + ", ".join(num(v) for v in lab.dist) + "]",
        f"latency_s = {num(lab.latency_s)}",
        f"latency_sd_s = {num(lab.latency_sd_s)}",
        *([f"fps = {num(lab.fps)}"] if lab.fps else []),
        "",
        "[markers]",
        f'dictionary = "{lab.dictionary}"',
        "arena = [",
    ]
    for m in lab.arena_markers:
        lines.append(
            f"  {{ id = {m.id}, center_cm = [{num(m.center_cm[0])}, {num(m.center_cm[1])}], "
            f"size_cm = {num(m.size_cm)}, yaw_deg = {num(m.yaw_deg)} }},"
        )
    lines.append("]")
    for name, r in lab.robots.items():
        lines += [
            "",
            f"[robots.{name}]",
            f"marker_id = {r.marker_id}",
            f"marker_size_cm = {num(r.marker_size_cm)}",
            f"marker_offset_cm = [{num(r.marker_offset_cm[0])}, {num(r.marker_offset_cm[1])}]",
            f"marker_yaw_deg = {num(r.marker_yaw_deg)}",
            f"marker_height_cm = {num(r.marker_height_cm)}",
            f"wheel_base_cm = {num(r.wheel_base_cm)}",
        ]
    return "\n".join(lines) + "\n"


def write_lab(lab: Lab, path: str | Path) -> None:
    write_atomic(path, lab_toml(lab).encode())


def robot_spec(name: str, lab_robot: LabRobot, genome: Any | None, genotype_name: str | None = None) -> RobotSpec:
    """A recording's robot description: marker data from the lab, footprint and sensors from the
    genome's phenotype (the bare chassis outline and no sensors without a genome)."""
    if genome is not None:
        from sim.phenotype import phenotype

        ph = phenotype(genome)
        footprint = tuple((float(x), float(y)) for x, y in ph.footprint)
        sensors = tuple(
            SensorMount(
                s.id,
                "ir" if s.type == "IR" else "brush",
                (float(s.position[0]), float(s.position[1])),
                float(s.yaw_deg),
                BRUSH_LENGTH_CM if s.type != "IR" else 0.0,
            )
            for s in ph.sensors
        )
    else:
        footprint = ((8.0, 6.5), (-8.0, 6.5), (-17.0, 1.0), (-17.0, -1.0), (-8.0, -6.5), (8.0, -6.5))
        sensors = ()
    return RobotSpec(
        name=name,
        marker_id=lab_robot.marker_id,
        marker_size_cm=lab_robot.marker_size_cm,
        marker_offset_cm=lab_robot.marker_offset_cm,
        marker_yaw_deg=lab_robot.marker_yaw_deg,
        marker_height_cm=lab_robot.marker_height_cm,
        wheel_base_cm=lab_robot.wheel_base_cm,
        footprint_cm=footprint,
        sensors=sensors,
        genotype=genotype_name,
    )


def _code(line: str) -> str:
    """A TOML line without its strings and comment, for counting brackets."""
    out, quote = [], ""
    for ch in line:
        if quote:
            if ch == quote:
                quote = ""
            continue
        if ch in "\"'":
            quote = ch
            continue
        if ch == "#":
            break
        out.append(ch)
    return "".join(out)


def set_camera_keys(text: str, values: dict[str, str], source: str = "lab.toml") -> str:
    """`text` (a lab file) with the `[camera]` keys in `values` (key -> TOML value text) set: each
    old assignment of those keys removed (multi-line arrays too), the new ones placed right under
    the table's header, everything else (other keys, tables, comments) kept as it was. A file
    without a `[camera]` table gets one at the top."""
    lines = text.splitlines(keepends=True)
    new = [f"{k} = {v}\n" for k, v in values.items()]
    header = next((i for i, ln in enumerate(lines) if _code(ln).strip() == "[camera]"), None)
    if header is None:
        out = "[camera]\n" + "".join(new) + ("\n" if text.strip() else "") + text
    else:
        keep = lines[: header + 1]
        depth, dropping, i = 0, False, header + 1
        while i < len(lines):
            code = _code(lines[i])
            if depth == 0 and code.lstrip().startswith("["):
                break  # the next table
            if depth == 0:
                key = code.split("=", 1)[0].strip() if "=" in code else None
                dropping = key in values
            depth = max(0, depth + code.count("[") - code.count("]"))
            if not dropping:
                keep.append(lines[i])
            i += 1
        out = "".join(lines[: header + 1] + new + keep[header + 1:] + lines[i:])
    try:
        doc = tomllib.loads(out)
    except tomllib.TOMLDecodeError as exc:  # the old file's own fault: refuse rather than guess
        raise CliError(f"{source}: cannot update its [camera] table: {exc}") from None
    if not isinstance(doc.get("camera"), dict) or any(k not in doc["camera"] for k in values):
        raise CliError(f"{source}: cannot update its [camera] table")
    return out


def update_camera(path: str | Path, values: dict[str, str]) -> None:
    """Set `values` (key -> TOML value text) in the lab file's `[camera]` (set_camera_keys): the
    new file is checked by `read_lab` before it replaces the old one, so a failure leaves the
    old file as it was."""
    p = Path(path)
    text = set_camera_keys(p.read_text(encoding="utf-8"), values, str(p))
    tmp = p.with_name(p.name + ".new")
    tmp.write_text(text, encoding="utf-8")
    try:
        read_lab(tmp)
    except CliError as exc:
        tmp.unlink(missing_ok=True)
        raise CliError(f"{p}: the updated [camera] would not be valid: {str(exc).split(': ', 1)[-1]}") from None
    tmp.replace(p)
