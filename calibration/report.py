"""The calibration report: every fit with its data and residuals, the latency objective curves,
overlay stills, and the envelope as a table (HTML page + PNG figures)."""

from __future__ import annotations

import html
import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from calibration.calibrate import Calibration
from calibration.fit_motion import commanded, wheel_speeds
from calibration.fit_sensors import INCIDENCE_SLANTED_DEG, RANGE_WINDOW_CM, wall_cosines
from calibration.overlay import stills
from calibration.sanity import MAX_SPEED_CM_S
from sim.envelope import COMMANDS, WHEELS, Envelope, Interval, response_bounds, signal_curve
from sim.files import write_atomic

REPORT_STYLE = (
    "body{font-family:sans-serif;margin:2em;max-width:1200px}table{border-collapse:collapse;margin:1em 0}"
    "td,th{border:1px solid #bbb;padding:2px 8px;text-align:right}td:first-child{text-align:left}"
    "figure{margin:1em 0}img{max-width:100%}"
)


def pyplot() -> Any:
    """matplotlib.pyplot on the headless Agg backend (imported on first use: it is slow to load)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def envelope_rows(env: Envelope) -> list[tuple[str, Interval]]:
    rows = [("control_period_s", env.control_period_s)]
    rows += [(f"motor_speed_cm_s.{w}.{c}", env.motor_speed_cm_s[w][c]) for w in WHEELS for c in COMMANDS]
    rows += [
        ("actuation_latency_s", env.actuation_latency_s),
        ("ir.latency_s", env.ir_latency_s),
        ("ir.max_range_cm", env.ir_max_range_cm),
        ("brush.latency_s", env.brush_latency_s),
        ("brush.p_miss", env.brush_p_miss),
        ("brush.p_false", env.brush_p_false),
    ]
    extensions = [("actuation_time_constant_s", env.actuation_time_constant_s),
                  ("actuation_accel_cm_s2", env.actuation_accel_cm_s2), ("motor_speed_scale", env.motor_speed_scale),
                  ("ir.delay_s", env.ir_delay_s),
                  ("ir.refresh_s", env.ir_refresh_s), ("ir.robot_factor", env.ir_robot_factor),
                  ("ir.robot_max_range_cm", env.ir_robot_max_range_cm),
                  ("ir.incidence_exponent", env.ir_incidence_exponent),
                  ("ir.beam_half_angle_deg", env.ir_beam_half_angle_deg)]
    rows += [(name, iv) for name, iv in extensions if iv is not None]
    return rows


def _from_prior(name: str, notes: list[str]) -> bool:
    head = name.split(".")[0]
    return any(n.startswith(name) or (n.split(":")[0] == head and "prior" in n) for n in notes)


def rejected_speeds(cal: Calibration) -> list[str]:
    """Segment speeds outside the plausible range (calibration.sanity's limit), left off the plot."""
    out = []
    for w, per in cal.motor.per_command().items():
        for c, vals in per.items():
            out += [f"{w}.{c}: {v:.4g} cm/s" for v in vals if not abs(v) <= MAX_SPEED_CM_S]
    return out


def plot_motor(cal: Calibration, path: Path) -> None:
    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(11, 7))
    per = cal.motor.per_command()
    for j, w in enumerate(WHEELS):
        ax, res = axes[0, j], axes[1, j]
        for i, c in enumerate(COMMANDS):
            iv = cal.envelope.motor_speed_cm_s[w][c]
            vals = [v for v in per[w][c] if abs(v) <= MAX_SPEED_CM_S]  # the rest are listed on the page
            ax.add_patch(plt.Rectangle((i - 0.3, iv.low), 0.6, iv.high - iv.low, alpha=0.2, color="C0"))
            if (sc := cal.envelope.motor_speed_scale) is not None:  # the speeds times the common factor
                ends = [e * f for e in (iv.low, iv.high) for f in (sc.low, sc.high)]
                ax.add_patch(plt.Rectangle((i - 0.3, min(ends)), 0.6, max(ends) - min(ends), fill=False,
                                           ls=":", color="C0"))
            ax.plot([i - 0.3, i + 0.3], [iv.estimate] * 2, color="C0")
            if vals:
                jitter = np.linspace(-0.15, 0.15, len(vals))
                ax.scatter(i + jitter, vals, s=10, color="C1", zorder=3)
                res.scatter(i + jitter, np.array(vals) - iv.estimate, s=10, color="C1")
        for a in (ax, res):
            a.set_xticks(range(len(COMMANDS)))
            a.set_xticklabels(COMMANDS, fontsize=8)
        ax.set_title(f"{w} wheel: steady-segment speeds (dots) and envelope (band)")
        ax.set_ylabel("ground speed, cm/s")
        res.axhline(0, color="k", lw=0.5)
        res.set_ylabel("residual, cm/s")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plot_latency(cal: Calibration, path: Path) -> None:
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    curves = [
        (
            "actuation",
            cal.actuation and (cal.actuation.grid, cal.actuation.objective),
            cal.envelope.actuation_latency_s,
            "mean sq. wheel speed error, (cm/s)^2",
        ),
        (
            "IR",
            cal.ir and (cal.ir.latency_grid, cal.ir.latency_objective),
            cal.envelope.ir_latency_s,
            "roughness of readings vs distance",
        ),
        (
            "brush",
            cal.brush and (cal.brush.latency_grid, cal.brush.mismatch),
            cal.envelope.brush_latency_s,
            "readings disagreeing with contact",
        ),
    ]
    curve: Any
    for ax, (name, curve, iv, ylabel) in zip(axes, curves, strict=True):
        ax.axvspan(iv.low, iv.high, alpha=0.2, color="C0")
        ax.axvline(iv.estimate, color="C0")
        if curve:
            ax.plot(curve[0], curve[1], color="C1")
        else:
            ax.text(0.5, 0.5, "not fitted (prior)", transform=ax.transAxes, ha="center")
        ax.set_title(f"{name} latency: {iv.estimate * 1000:.0f} ms")
        ax.set_xlabel("latency, s")
        ax.set_ylabel(ylabel, fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plot_ir(cal: Calibration, path: Path) -> None:
    plt = pyplot()
    fig, (ax, res) = plt.subplots(1, 2, figsize=(12, 4.2))
    env = cal.envelope
    if cal.ir is not None:
        d = np.concatenate([c.distance for c in cal.ir.channels])
        raw = np.concatenate([c.raw for c in cal.ir.channels]).astype(float)
        near = d < 2.5 * env.ir_max_range_cm.high
        ax.scatter(d[near], raw[near], s=3, alpha=0.3, color="C1", label="readings at the fitted latency")
        lo, hi = response_bounds(env, d[near])
        inside = d[near] <= env.ir_max_range_cm.estimate
        mid = (lo + hi) / 2
        res.scatter(d[near][inside], raw[near][inside] - mid[inside], s=3, alpha=0.3, color="C1")
        res.axhline(0, color="k", lw=0.5)
        res.set_xlabel("beam distance, cm")
        res.set_ylabel("reading - band centre")
        res.set_title("residuals inside the range")
    xs = np.linspace(0, env.ir_max_range_cm.estimate, 200)
    lo, hi = response_bounds(env, xs)
    ax.fill_between(xs, lo, hi, alpha=0.25, color="C0", label="response band (envelope)")
    ax.plot([r.distance_cm for r in env.ir_response], [r.estimate for r in env.ir_response], "o-", color="C0")
    ax.axvspan(env.ir_max_range_cm.low, env.ir_max_range_cm.high, alpha=0.1, color="C2")
    ax.axvline(env.ir_max_range_cm.estimate, color="C2", label="max range")
    ax.set_xlabel("beam distance, cm")
    ax.set_ylabel("raw reading")
    ax.legend(fontsize=8)
    ax.set_title("IR response")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plot_tracks(cal: Calibration, path: Path) -> None:
    plt = pyplot()
    n = len(cal.recordings)
    fig, axes = plt.subplots(2, n, figsize=(5 * n, 7), squeeze=False)
    for j, (rec, tr) in enumerate(zip(cal.recordings, cal.tracks, strict=True)):
        ax = axes[0, j]
        w, h = rec.arena_cm
        ax.plot([0, w, w, 0, 0], [0, 0, h, h, 0], color="k")
        for name, s in tr.smoothed.items():
            ax.plot(s.x[:, 0], s.x[:, 1], lw=1, label=name)
        ax.set_aspect("equal")
        ax.set_title(f"{rec.path.name}: smoothed paths", fontsize=9)
        ax.legend(fontsize=7)
        sp = axes[1, j]
        for run in cal.runs:
            if run.rec is not rec:
                continue
            sm = tr.smoothed[run.robot]
            left, right = wheel_speeds(sm.x[:, 3], sm.x[:, 4], run.wheel_base)
            speeds = {wh: {c: cal.envelope.speed(wh, c) for c in COMMANDS} for wh in WHEELS}
            cl, _ = commanded(run, speeds, sm.t, cal.envelope.actuation_latency_s.estimate, cal.envelope.lag_s,
                              cal.envelope.accel_cm_s2)
            sp.plot(sm.t - sm.t[0], left, lw=0.8, label=f"{run.robot} left (tracked)")
            sp.plot(sm.t - sm.t[0], cl, lw=0.8, ls="--", label=f"{run.robot} left (commands + latency)")
        sp.set_xlabel("time, s")
        sp.set_ylabel("cm/s")
        sp.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def plot_table(env: Envelope, notes: list[str], path: Path) -> None:
    plt = pyplot()
    rows = envelope_rows(env)
    fig, ax = plt.subplots(figsize=(8, 0.28 * len(rows) + 0.8))
    ax.axis("off")
    cells = [
        [n, f"{iv.estimate:.4g}", f"{iv.low:.4g}", f"{iv.high:.4g}", "prior" if _from_prior(n, notes) else "fitted"]
        for n, iv in rows
    ]
    tab = ax.table(cellText=cells, colLabels=["aspect", "estimate", "low", "high", "source"], loc="center")
    tab.auto_set_font_size(False)
    tab.set_fontsize(8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def residuals(cal: Calibration) -> list[tuple[str, str, int]]:
    """Each fitted aspect's residual: (aspect, figure with its unit, samples behind it)."""
    env = cal.envelope
    out: list[tuple[str, str, int]] = []
    per = cal.motor.per_command()
    for w in WHEELS:
        res = [v - env.motor_speed_cm_s[w][c].estimate for c in COMMANDS for v in per[w][c]
               if abs(v) <= MAX_SPEED_CM_S]
        if res:
            out.append((f"motor_speed_cm_s.{w}", f"RMS {np.sqrt(np.mean(np.square(res))):.2f} cm/s "
                        "(segment speed - estimate)", len(res)))
    if cal.actuation is not None:
        n = len(cal.actuation.per_change)
        for name, sh in cal.actuation.shapes.items():
            par = {"step": "", "lag": f", tau {sh.parameter:g} s", "ramp": f", {sh.parameter:g} cm/s^2"}[name]
            out.append((f"actuation ({name})", f"RMS {sh.rms:.2f} cm/s, dead time {sh.latency_s:.3f} s{par}", n))
    if cal.ir is not None:
        d = np.concatenate([c.distance for c in cal.ir.channels])
        raw = np.concatenate([c.raw for c in cal.ir.channels]).astype(float)
        rng = env.ir_max_range_cm.estimate
        # the walls' cosine power where the envelope holds the incidence extension (1 elsewhere)
        p = env.ir_incidence_exponent.estimate if env.ir_incidence_exponent is not None else 0.0
        f = np.concatenate([wall_cosines(c) for c in cal.ir.channels]) ** p
        said = " times the walls' cosine power" if p > 0 else ""
        inside = (d <= rng) & (raw > 0)
        if inside.any():
            lo, hi = response_bounds(env, d[inside])
            out.append(("ir.response", f"RMS {np.sqrt(np.mean((raw[inside] - f[inside] * (lo + hi) / 2) ** 2)):.1f} "
                        f"(reading - band centre{said}, inside the range)", int(inside.sum())))
        da = np.concatenate([c.distance if cal.ir.range_measure == "cone" else c.axis_distance
                             for c in cal.ir.channels])
        table = ([r.distance_cm for r in env.ir_response], signal_curve(env.ir_response))  # as the simulator
        seen = (da <= rng) & ((f >= 1.0) | (np.interp(da, *table) * f >= np.interp(rng, *table)))
        wrong = int((seen != (raw > 0)).sum())
        out.append(("ir.max_range_cm", f"{wrong / len(d):.1%} of readings on the wrong side of the range "
                    f"(by the beam's {cal.ir.range_measure}{'; slanted walls by their signal' if p > 0 else ''})",
                    len(d)))
        inc = cal.ir.incidence
        bins = [("", b) for b in cal.ir.range_by_incidence]
        if inc is not None and inc.significant:  # the bins above are square on; by distance too
            bins = [(" (square on)", b) for b in inc.by_angle] + [(" (by distance)", b) for b in inc.raw_by_angle]
        for how, b in bins:
            fig = f"{b.range_cm:.1f} cm" if np.isfinite(b.range_cm) else "not placed"
            out.append((f"ir cut-off, {b.surface}s at {b.lo_deg:g}-{b.hi_deg:g} deg{how}",
                        f"{fig} ({b.near[0]} seen inside, {b.near[1]} zero beyond, within "
                        f"{RANGE_WINDOW_CM:g} cm)", b.readings))
        if inc is not None:
            out.append(("ir.incidence_exponent", f"{inc.exponent:.2f} (5-95 % {inc.p5:.2f}-{inc.p95:.2f}; "
                        f"{inc.slanted} at {INCIDENCE_SLANTED_DEG:g} deg or more)"
                        + ("" if inc.significant else ": not clear, not written"), inc.readings))
    if cal.brush is not None:
        k = int(np.argmin(np.abs(cal.brush.latency_grid - cal.brush.latency_s)))
        out.append(("brush", f"{cal.brush.mismatch[k] / max(cal.brush.samples, 1):.1%} of readings disagree "
                    "with contact at the fitted latency", cal.brush.samples))
        out.append(("brush error rates", f"{cal.brush.p_miss[2]} touching and {cal.brush.p_false[2]} free samples; "
                    f"{cal.brush.undecided} with the wire's tip within {cal.brush.guard_cm:g} cm of a surface "
                    "are not counted", cal.brush.p_miss[2] + cal.brush.p_false[2]))
    return out


def adequacy_html(rows: list[dict[str, Any]], verdicts: list[str]) -> str:
    """The replay section: divergence of the envelope-driven simulator from the tracks."""
    if not rows:
        return "<h2>Model adequacy</h2><p>No replay (no tracked robot with telemetry).</p>"
    body = "".join(
        f"<tr><td>{html.escape(str(r['recording']))}</td><td>{html.escape(str(r['robot']))}</td>"
        f"<td>{r['horizon_s']:g}</td><td>{r['replays']}</td><td>{r['median_cm']:.1f}</td><td>{r['p90_cm']:.1f}</td>"
        f"<td>{r['median_deg']:.1f}</td></tr>"
        for r in rows
    )
    verdict = "".join(f"<li>{html.escape(v)}</li>" for v in verdicts) or "<li>no verdict against the envelope</li>"
    return (
        "<h2>Model adequacy</h2><p>Each recording replayed in the simulator with the fitted envelope from "
        "tracked start poses, driven by the telemetry's commands; divergence from the tracked path.</p>"
        "<table><tr><th>recording</th><th>robot</th><th>horizon s</th><th>replays</th><th>median cm</th>"
        f"<th>p90 cm</th><th>median heading deg</th></tr>{body}</table><ul>{verdict}</ul>"
    )


def write_report(
    cal: Calibration, out: str | Path, adequacy: tuple[list[dict[str, Any]], list[str]] | None = None
) -> Path:
    """Write report.html and its figures into directory `out`; returns the page's path.

    `adequacy`: the replay's rows and verdicts (bench.adequacy: it needs the simulator, which
    calibration does not import)."""
    root = Path(out)
    root.mkdir(parents=True, exist_ok=True)
    plot_motor(cal, root / "motor.png")
    plot_latency(cal, root / "latency.png")
    plot_ir(cal, root / "ir.png")
    plot_tracks(cal, root / "tracks.png")
    plot_table(cal.envelope, cal.notes, root / "envelope.png")
    still_names = []
    for rec, tr in zip(cal.recordings, cal.tracks, strict=True):
        for k, img in enumerate(stills(rec, tr, 2)):
            name = f"still-{rec.path.name}-{k}.jpg"
            cv2.imwrite(str(root / name), img)
            still_names.append(name)
    env = cal.envelope
    rows = "".join(
        f"<tr><td>{html.escape(n)}</td><td>{iv.estimate:.4g}</td><td>{iv.low:.4g}</td><td>{iv.high:.4g}</td>"
        f"<td>{'prior' if _from_prior(n, cal.notes) else 'fitted'}</td></tr>"
        for n, iv in envelope_rows(env)
    )
    resp = "".join(
        f"<tr><td>{r.distance_cm:.1f}</td><td>{r.estimate:.0f}</td><td>{r.low:.0f}</td><td>{r.high:.0f}</td></tr>"
        for r in env.ir_response
    )
    notes = "".join(f"<li>{html.escape(n)}</li>" for n in cal.notes)
    resid = "".join(
        f"<tr><td>{html.escape(a)}</td><td style='text-align:left'>{html.escape(f)}</td><td>{n}</td></tr>"
        for a, f, n in residuals(cal)
    )
    rejected = rejected_speeds(cal)
    rejected_html = (
        f"<p>Left off the motor plot as implausible (|speed| > {MAX_SPEED_CM_S:g} cm/s): "
        f"{html.escape('; '.join(rejected))}</p>" if rejected else ""
    )
    adequacy_part = adequacy_html(*adequacy) if adequacy is not None else ""
    track_rows = ""
    for rec, tr in zip(cal.recordings, cal.tracks, strict=True):
        for name, st in tr.stats["robots"].items():
            track_rows += (
                f"<tr><td>{html.escape(rec.path.name)}</td><td>{html.escape(name)}</td><td>{st['frames']}</td>"
                f"<td>{st['detected']}</td><td>{st['gated']}</td><td>{tr.camera_report['rms_px']:.3f}</td>"
                f"<td>{rec.issues['lost_telemetry_lines']}</td></tr>"
            )
    figs = "".join(
        f'<figure><img src="{f}" alt="{f}"><figcaption>{c}</figcaption></figure>'
        for f, c in (
            ("motor.png", "Wheel speed per command: steady segments and the fitted interval; residuals below."),
            ("latency.png", "Latency objectives: the chosen estimate (line) and interval (band)."),
            ("ir.png", "IR readings against ray-cast beam distance at the fitted latency, with the response band."),
            ("tracks.png", "Smoothed paths, and tracked vs predicted left-wheel speed."),
            ("envelope.png", "The envelope as a table."),
        )
    )
    figs += "".join(
        f'<figure><img src="{s}" alt="{s}"><figcaption>Overlay: {html.escape(s)}</figcaption></figure>'
        for s in still_names
    )
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>gapbench calibration report</title>
<style>{REPORT_STYLE}</style></head><body>
<h1>Calibration report</h1>
<p>Recordings: {html.escape(", ".join(str(r.path) for r in cal.recordings))};
margin {env.fit.get("margin") if env.fit else ""};
samples {html.escape(json.dumps(env.fit.get("samples") if env.fit else {}))}.</p>
<h2>Envelope</h2><table><tr><th>aspect</th><th>estimate</th><th>low</th><th>high</th><th>source</th></tr>{rows}</table>
<h3>IR response</h3><table><tr><th>distance cm</th><th>estimate</th><th>low</th><th>high</th></tr>{resp}</table>
<h2>Notes</h2><ul>{notes}</ul>
<h2>Residuals</h2><table><tr><th>aspect</th><th>residual</th><th>samples</th></tr>{resid}</table>
{rejected_html}
{adequacy_part}
<h2>Tracking</h2><table><tr><th>recording</th><th>robot</th><th>frames</th><th>detected</th><th>gated</th>
<th>camera RMS px</th><th>lost telemetry lines</th></tr>{track_rows}</table>
<h2>Fits</h2>{figs}
</body></html>
"""
    page_path = root / "report.html"
    write_atomic(page_path, page.encode())
    return page_path


__all__ = ["REPORT_STYLE", "adequacy_html", "envelope_rows", "pyplot", "rejected_speeds", "residuals", "write_report"]
