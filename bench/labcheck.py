"""The lab check before trials: is the camera, as lab.toml describes it, fit to record them?

A few seconds of the live camera are grabbed (timestamps on the grab thread, as a trial takes
them) and every frame searched for markers. From those:
- each floor marker's detection rate, the camera pose fitted to all of them and each marker's
  reprojection error (large errors: a marker placed or sized otherwise than lab.toml says, or
  intrinsics that do not fit this camera);
- how much of the arena the camera sees, on the floor and at the robots' marker height, and
  the size of a pixel there;
- which robot markers are in view and how large they appear;
- the frame rate and gaps against the trial's timing gates (`calibration.timing`), and the
  camera latency lab.toml holds.
Each check passes, warns or fails; one verdict line sums them up, and `--report` writes an HTML
page with a picture of the arena as the camera sees it, the expected markers drawn over it.
"""

from __future__ import annotations

import html
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from bench.errors import CliError
from bench.lab import Lab

MIN_FLOOR_RATE = 0.8  # of frames in which each floor marker must be found
RMS_WARN_PX, RMS_FAIL_PX = 1.5, 3.0  # per-marker reprojection error
MIN_MARKER_PX = 20.0  # a robot marker smaller than this in the picture tracks poorly
EDGE_PX = 8  # an arena point this close to the image edge counts as unseen
MAX_OFF_CM = 3.0  # a floor marker further than this from where lab.toml puts it is misplaced
MAX_SIZE_ERR = 0.05  # or printed at another size
PASS, WARN, FAIL = "pass", "warn", "fail"


@dataclass
class Check:
    name: str
    status: str
    text: str


@dataclass
class Grab:
    t: list[float] = field(default_factory=list)
    seq: list[int] = field(default_factory=list)
    sightings: list[dict[int, np.ndarray]] = field(default_factory=list)
    still: np.ndarray | None = None  # the frame with the most markers found
    still_markers: int = -1
    size: tuple[int, int] | None = None
    dropped: int = 0


def grab(source: str, seconds: float, dictionary: str) -> Grab:
    """`seconds` of the camera: grab times on one thread, marker detection on another."""
    from bench.capture import CaptureError, FrameQueue, open_source
    from calibration.track import _detector

    try:
        cam = open_source(source)
    except CaptureError as exc:
        raise CliError(str(exc)) from None
    g = Grab()
    frames = FrameQueue(cam, name="labcheck-grab", seconds=seconds, maxsize=600)
    det = _detector(dictionary)
    try:
        while True:
            fr = frames.get()
            if fr is None:
                break
            data = fr.data
            img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR) if isinstance(data, bytes) else data
            if img is None:
                continue
            grey = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
            corners, ids, _ = det.detectMarkers(grey)
            g.t.append(fr.t)
            if fr.source_seq is not None:
                g.seq.append(fr.source_seq)
            g.sightings.append({} if ids is None else {int(i): c.reshape(4, 2) for i, c in zip(ids.ravel(), corners)})
            g.size = (img.shape[1], img.shape[0])
            if len(g.sightings[-1]) > g.still_markers:
                g.still, g.still_markers = img, len(g.sightings[-1])
    finally:
        frames.close()
        g.dropped = frames.dropped
        cam.close()
    if not g.t:
        raise CliError(f"camera {source}: no frames in {seconds:g} s")
    return g


def misplaced(lab: Lab, K: np.ndarray, dist: np.ndarray, sightings: list[dict[int, np.ndarray]],
              source: str) -> list[str]:
    """Floor markers that are not where, or not the size, lab.toml says. The camera pose is fitted
    to every three markers in turn and the pose most markers agree with (within MAX_OFF_CM) is
    refitted to those; each marker is then placed on the floor by it and compared with the file."""
    from itertools import combinations

    from calibration.camera import estimate_camera
    from calibration.errors import RecordingError

    frames = sightings[:: max(1, len(sightings) // 30)]
    seen = {m.id: np.median(np.stack([s[m.id] for s in frames if m.id in s]), axis=0)
            for m in lab.arena_markers if any(m.id in s for s in frames)}
    markers = tuple(m for m in lab.arena_markers if m.id in seen)
    if len(markers) < 3:
        return []

    def place(cam: Any, m: Any) -> tuple[float, float, np.ndarray]:
        floor = cam.on_plane(seen[m.id], 0.0)
        centre = floor.mean(axis=0)
        side = float(np.mean([np.linalg.norm(floor[k] - floor[(k + 1) % 4]) for k in range(4)]))
        return float(np.hypot(centre[0] - m.center_cm[0], centre[1] - m.center_cm[1])), side, centre

    best: tuple[tuple[int, float], tuple[Any, ...]] | None = None
    for sub in combinations(markers, 3):
        try:
            cam, _ = estimate_camera(K, dist, sub, frames, source)
        except RecordingError:
            continue
        offs = [place(cam, m)[0] for m in markers]
        agree = tuple(m for m, d in zip(markers, offs) if d <= MAX_OFF_CM)
        score = (len(agree), -sum(min(d, 50.0) for d in offs))
        if best is None or score > best[0]:
            best = (score, agree)
    if best is None or len(best[1]) < 2:
        return []
    cam, _ = estimate_camera(K, dist, best[1], frames, source)
    out = []
    for m in markers:
        d, side, centre = place(cam, m)
        if d > MAX_OFF_CM:
            out.append(f"id {m.id} is at ({centre[0]:.1f}, {centre[1]:.1f}) cm, lab.toml says "
                       f"({m.center_cm[0]:g}, {m.center_cm[1]:g}): {d:.1f} cm off")
        elif abs(side / m.size_cm - 1) > MAX_SIZE_ERR:
            out.append(f"id {m.id} measures {side:.1f} cm, lab.toml says {m.size_cm:g} cm")
    return out


def arena_view(cam: Any, arena_cm: tuple[float, float], size: tuple[int, int], z_cm: float) -> tuple[float, float]:
    """Fraction of the arena (a 5 cm grid) inside the image at height z, and the largest pixel
    size there (cm per px, from neighbouring grid points)."""
    w, h = arena_cm
    xs, ys = np.arange(0, w + 0.1, 5.0), np.arange(0, h + 0.1, 5.0)
    X, Y = np.meshgrid(xs, ys)
    pts = np.stack([X.ravel(), Y.ravel(), np.full(X.size, z_cm)], axis=1)
    px = cam.project(pts).reshape(len(ys), len(xs), 2)
    inside = ((px[..., 0] >= EDGE_PX) & (px[..., 0] <= size[0] - EDGE_PX) & (px[..., 1] >= EDGE_PX)
              & (px[..., 1] <= size[1] - EDGE_PX))
    step = np.hypot(*(px[:, 1:] - px[:, :-1]).transpose(2, 0, 1))
    cm_per_px = float(5.0 / step[step > 0].min()) if np.any(step > 0) else math.inf
    return float(inside.mean()), cm_per_px


def run_checks(lab: Lab, g: Grab, arena_cm: tuple[float, float], live: bool, lab_doc: dict[str, Any],
               source: str) -> tuple[list[Check], dict[str, Any]]:
    """Every check, and the figures for the report."""
    from bench.capture import CaptureStats
    from calibration.camera import estimate_camera
    from calibration.errors import RecordingError
    from calibration.timing import timing_problems

    checks: list[Check] = []
    fig: dict[str, Any] = {"frames": len(g.t), "size_px": list(g.size or ())}
    camdoc = lab_doc.get("camera", {}) if isinstance(lab_doc.get("camera"), dict) else {}
    want = camdoc.get("image_size")
    if isinstance(want, list) and len(want) == 2 and g.size is not None and tuple(want) != tuple(g.size):
        checks.append(Check("intrinsics", FAIL, f"lab.toml's camera was calibrated at {want[0]}x{want[1]} px, the "
                                                f"camera gives {g.size[0]}x{g.size[1]}: calibrate this mode"))
    elif "rms_px" not in camdoc:
        checks.append(Check("intrinsics", WARN, "camera.K and dist were not written by `gapbench camera calibrate` "
                                                "(no rms_px): check they belong to this camera"))
    else:
        checks.append(Check("intrinsics", PASS, f"calibrated at {want[0]}x{want[1]} px, "
                                                f"rms {float(camdoc['rms_px']):.2f} px" if isinstance(want, list)
                            else f"calibrated, rms {float(camdoc['rms_px']):.2f} px"))
    n = len(g.sightings)
    rates = {m.id: sum(m.id in s for s in g.sightings) / n for m in lab.arena_markers}
    fig["floor_rates"] = rates
    missing = [f"id {i} {r:.0%}" for i, r in rates.items() if r < MIN_FLOOR_RATE]
    checks.append(Check("floor markers", FAIL if missing else PASS,
                        f"seen in too few frames: {', '.join(missing)} (needs {MIN_FLOOR_RATE:.0%})" if missing
                        else f"all {len(rates)} seen (lowest rate {min(rates.values()):.0%})"))
    cam = None
    K, dist = np.array(lab.K, float), np.array(lab.dist, float)
    try:
        cam, rep = estimate_camera(K, dist, lab.arena_markers, g.sightings, source)
    except RecordingError as exc:
        checks.append(Check("camera pose", FAIL, str(exc).split(": ", 1)[-1]))
        rep = {}
    if cam is not None:
        off = misplaced(lab, K, dist, g.sightings, source)
        fig["misplaced"] = off
        if off:
            checks.append(Check("marker layout", FAIL, "; ".join(off)))
        else:
            checks.append(Check("marker layout", PASS, "every floor marker where lab.toml puts it, at its size "
                                                       f"(within {MAX_OFF_CM:g} cm and {MAX_SIZE_ERR:.0%})"))
        per = rep["per_marker_rms_px"]
        worst = max(per.values())
        st = FAIL if worst > RMS_FAIL_PX else WARN if worst > RMS_WARN_PX else PASS
        bad = ", ".join(f"id {i} {e:.2f} px" for i, e in per.items() if e > RMS_WARN_PX)
        checks.append(Check("camera pose", st, f"camera {rep['center_cm'][2]:.0f} cm above the floor; reprojection "
                                               f"rms {rep['rms_px']:.2f} px" + (f"; high: {bad} (a marker placed or "
                                               "sized otherwise than lab.toml says?)" if bad else "")))
        fig["pose"] = rep
        robot_z = max((r.marker_height_cm for r in lab.robots.values()), default=0.0)
        cover_floor, cm_px_floor = arena_view(cam, arena_cm, g.size or (0, 0), 0.0)
        cover_top, cm_px_top = arena_view(cam, arena_cm, g.size or (0, 0), robot_z)
        fig["coverage"] = {"floor": cover_floor, "marker_height": cover_top, "cm_per_px": cm_px_floor,
                           "marker_height_cm": robot_z}
        cover = min(cover_floor, cover_top)
        checks.append(Check("arena coverage", PASS if cover >= 0.999 else WARN if cover >= 0.95 else FAIL,
                            f"{cover_floor:.1%} of the {arena_cm[0]:g} x {arena_cm[1]:g} cm arena in view on the "
                            f"floor, {cover_top:.1%} at marker height {robot_z:g} cm; a pixel is at most "
                            f"{max(cm_px_floor, cm_px_top):.2f} cm"))
    robots = {}
    for name, r in lab.robots.items():
        seen = [s[r.marker_id] for s in g.sightings if r.marker_id in s]
        side = float(np.median([np.linalg.norm(c[0] - c[1]) for c in seen])) if seen else 0.0
        robots[name] = {"rate": len(seen) / n, "side_px": side}
        if not seen:
            checks.append(Check(f"robot {name}", WARN, f"marker {r.marker_id} not in view (place the robot in "
                                                       "the arena to check it)"))
        else:
            st = WARN if side < MIN_MARKER_PX or len(seen) / n < MIN_FLOOR_RATE else PASS
            checks.append(Check(f"robot {name}", st, f"marker {r.marker_id} seen in {len(seen) / n:.0%} of frames, "
                                                     f"{side:.0f} px wide" + (" (small: tracking degrades below "
                                                     f"{MIN_MARKER_PX:g} px)" if side < MIN_MARKER_PX else "")))
    fig["robots"] = robots
    if live:
        stats = CaptureStats(grabbed=len(g.t) + g.dropped, written=len(g.t), dropped=g.dropped, grab_t=list(g.t),
                             source_seq=list(g.seq) if len(g.seq) == len(g.t) else [], size_px=g.size)
        timing = stats.figures(lab.fps)
        fig["timing"] = timing
        problems = timing_problems({"camera": timing})
        gap = timing["max_gap_s"]
        checks.append(Check("frame timing", FAIL if problems else PASS,
                            "; ".join(problems) if problems else
                            f"{timing['fps']:.1f} fps (nominal {timing['nominal_fps'] or 0:.1f}, from "
                            f"{timing['nominal_from']}), largest gap {1000 * (gap or 0):.0f} ms"))
    else:
        checks.append(Check("frame timing", WARN, "a video file is read as fast as it decodes: frame timing is "
                                                  "checked on a live camera only"))
    if lab.latency_s <= 0:
        checks.append(Check("latency", WARN, "camera.latency_s is 0 (not measured): run `gapbench camera latency`"))
    else:
        checks.append(Check("latency", PASS, f"{1000 * lab.latency_s:.0f} ms (spread {1000 * lab.latency_sd_s:.1f} "
                                             f"ms) from lab.toml"))
    fig["camera_obj"] = cam
    return checks, fig


def verdict(checks: list[Check]) -> str:
    fails = [c for c in checks if c.status == FAIL]
    warns = [c for c in checks if c.status == WARN]
    if fails:
        return f"NOT READY: {len(fails)} check(s) failed ({', '.join(c.name for c in fails)})"
    if warns:
        return f"READY with {len(warns)} warning(s) ({', '.join(c.name for c in warns)})"
    return "READY: every check passed"


def picture(lab: Lab, g: Grab, fig: dict[str, Any], arena_cm: tuple[float, float]) -> np.ndarray:
    """The still with the arena's outline (floor: blue, marker height: cyan), each floor marker
    where the fitted camera expects it (green) and where it was found (red), and robots' markers."""
    from calibration.camera import arena_object_points

    img = (g.still if g.still is not None else np.zeros((480, 640, 3), np.uint8)).copy()
    cam = fig.get("camera_obj")
    last = max(range(len(g.sightings)), key=lambda k: len(g.sightings[k]))
    for i, c in g.sightings[last].items():
        cv2.polylines(img, [np.round(c).astype(np.int32)], True, (0, 0, 255), 2, cv2.LINE_AA)
        cv2.putText(img, str(i), tuple(int(v) for v in c[0]), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 0, 255), 2)
    if cam is not None:
        w, h = arena_cm
        for z, colour in ((0.0, (255, 0, 0)), (fig["coverage"]["marker_height_cm"], (255, 255, 0))):
            edge = np.array([[0, 0, z], [w, 0, z], [w, h, z], [0, h, z]], float)
            fine = np.concatenate([np.linspace(edge[k], edge[(k + 1) % 4], 40) for k in range(4)])
            cv2.polylines(img, [np.round(cam.project(fine)).astype(np.int32)], True, colour, 2, cv2.LINE_AA)
        for pts in arena_object_points(lab.arena_markers).values():
            cv2.polylines(img, [np.round(cam.project(pts)).astype(np.int32)], True, (0, 200, 0), 1, cv2.LINE_AA)
    return img


def write_report(out: Path, checks: list[Check], fig: dict[str, Any], img: np.ndarray, line: str) -> Path:
    """report.html and coverage.jpg in `out`."""
    out.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(out / "coverage.jpg"), img)
    rows = "".join(f"<tr class='{c.status}'><td>{html.escape(c.name)}</td><td>{c.status}</td>"
                   f"<td>{html.escape(c.text)}</td></tr>" for c in checks)
    pose = fig.get("pose", {})
    per = "".join(f"<tr><td>{i}</td><td>{fig['floor_rates'].get(i, 0):.0%}</td><td>{e:.3f}</td></tr>"
                  for i, e in pose.get("per_marker_rms_px", {}).items())
    timing = fig.get("timing")
    trows = "".join(f"<tr><td>{html.escape(str(k))}</td><td>{html.escape(str(v))}</td></tr>"
                    for k, v in (timing or {}).items())
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>gapbench lab check</title>
<style>body{{font-family:sans-serif;max-width:1100px}} td{{padding:2px 8px}} .fail{{background:#fcc}}
.warn{{background:#ffd}} .pass{{background:#dfd}}</style></head><body>
<h1>Lab check</h1><p><b>{html.escape(line)}</b></p>
<table><tr><th>check</th><th>result</th><th>detail</th></tr>{rows}</table>
<h2>The arena as the camera sees it</h2>
<p>Blue: the arena's edge on the floor; cyan: at the robots' marker height; green: each floor marker
where the fitted camera puts it; red: markers as detected.</p>
<img src="coverage.jpg" style="max-width:100%">
<h2>Floor markers</h2><table><tr><th>id</th><th>seen</th><th>reprojection rms (px)</th></tr>{per}</table>
<h2>Frame timing</h2><table>{trows or '<tr><td>not measured (a file)</td></tr>'}</table>
</body></html>
"""
    path = out / "report.html"
    path.write_text(page, encoding="utf-8")
    return path
