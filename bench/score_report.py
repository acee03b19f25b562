"""The reality-gap report of a scored trial (HTML + PNG)."""

from __future__ import annotations

import html
import json
from pathlib import Path

import numpy as np

from bench.score import Score
from calibration.report import REPORT_STYLE, envelope_rows, pyplot
from sim.files import write_atomic


def plot_fan(s: Score, path: Path) -> None:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 7))
    w, h = s.recording.arena_cm
    ax.plot([0, w, w, 0, 0], [0, 0, h, h, 0], color="k")
    colours = {"pred": "tab:red", "prey": "tab:blue"}
    for j, name in enumerate(("pred", "prey")):
        for k, c in enumerate(s.sims):
            ax.plot(
                c.poses[:, j, 0],
                c.poses[:, j, 1],
                color=colours[name],
                alpha=0.25,
                lw=0.8,
                label=f"{name} simulated" if k == 0 else None,
            )
        ax.plot(s.real.poses[:, j, 0], s.real.poses[:, j, 1], color=colours[name], lw=2.5, label=f"{name} on the bench")
        ax.plot(*s.real.poses[0, j, :2], "o", color=colours[name])
    ax.set_aspect("equal")
    ax.set_xlabel("x, cm")
    ax.set_ylabel("y, cm")
    ax.legend(fontsize=8, loc="upper right")
    ax.set_title(f"{len(s.sims)} simulated contests (thin) and the bench trial (bold) from the same start")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def plot_fitness(s: Score, path: Path) -> None:
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for ax, sp, real in zip(axes, ("predator", "prey"), (s.real.fitness.predator, s.real.fitness.prey), strict=True):
        vals = s.summary["sim"]["fitness"][sp]["all"]
        ax.hist(vals, bins=min(15, max(3, len(vals))), color="C0", alpha=0.7, label="simulated")
        ax.axvline(real, color="C3", lw=2, label="bench")
        ax.set_title(f"{sp}: bench {real:.2f}, sim mean {np.mean(vals):.2f}")
        ax.set_xlabel("fitness")
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def plot_divergence(s: Score, path: Path) -> None:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 3.2))
    for name, curve in s.summary["divergence_curve_cm"].items():
        y = np.array([np.nan if v is None else v for v in curve], dtype=float)
        ax.plot(s.real.t[: len(y)], y, label=name)
    ax.set_xlabel("time from start, s")
    ax.set_ylabel("mean distance bench - sim, cm")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def write_score_report(s: Score, out: str | Path) -> Path:
    root = Path(out)
    root.mkdir(parents=True, exist_ok=True)
    plot_fan(s, root / "trajectories.png")
    plot_fitness(s, root / "fitness.png")
    plot_divergence(s, root / "divergence.png")
    sm = s.summary
    write_atomic(root / "score.json", (json.dumps(sm, indent=2) + "\n").encode())
    ratio = sm["transfer_ratio"]
    rows = "".join(
        f"<tr><td>{sp}</td><td>{sm['real']['fitness'][sp]:.3f}</td><td>{sm['sim']['fitness'][sp]['mean']:.3f}</td>"
        f"<td>{sm['sim']['fitness'][sp]['sd']:.3f}</td><td>{'' if ratio[sp] is None else f'{ratio[sp]:.3f}'}</td></tr>"
        for sp in ("predator", "prey")
    )
    beh = "".join(
        f"<tr><td>{n}</td>"
        + "".join(f"<td>{d['real'][k]:.3g}</td><td>{d['sim'][k]:.3g}</td>" for k in d["real"])
        + "</tr>"
        for n, d in sm["behaviour"].items()
    )
    at_wall_head = ("<th>touching a wall (bench)</th><th>(sim)</th>"
                    if all("at_wall" in d["real"] for d in sm["behaviour"].values()) else "")
    div = "".join(
        f"<tr><td>{n}</td>" + "".join(f"<td>{'' if v is None else f'{v:.1f}'}</td>" for v in m.values()) + "</tr>"
        for n, m in sm["divergence_cm"].items()
    )
    env = "".join(
        f"<tr><td>{html.escape(n)}</td><td>{iv.estimate:.4g}</td><td>{iv.low:.4g}</td><td>{iv.high:.4g}</td></tr>"
        for n, iv in envelope_rows(s.envelope)
    )
    catch = sm["real"]["catch_time_s"]
    caught_text = f"caught after {catch:.1f} s" if catch is not None else "no catch"
    status = sm["real"].get("status", "complete")
    if status != "complete":
        caught_text += (f" (the trial ended early, status {html.escape(status)}: a run without a catch is "
                        "compared with simulations of the same span)")
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>gapbench reality-gap report</title>
<style>{REPORT_STYLE}</style>
</head><body>
<h1>Reality gap: {html.escape(s.recording.path.name)}</h1>
<p>Bench trial: {caught_text} in {sm["real"]["seconds"]:.1f} s.
Simulated: {sm["sim_trials"]} contests from the same start poses, catch rate {sm["sim"]["catch_rate"]:.2f}.</p>
<h2>Fitness</h2><table><tr><th>species</th><th>bench</th><th>sim mean</th><th>sim sd</th>
<th>transfer ratio (bench / sim)</th></tr>{rows}</table>
<img src="fitness.png" alt="fitness distributions">
<h2>Trajectories</h2><img src="trajectories.png" alt="trajectories">
<h2>Divergence</h2><table><tr><th>robot</th><th>5 s</th><th>10 s</th><th>30 s</th><th>60 s</th></tr>{div}</table>
<img src="divergence.png" alt="divergence over time">
<h2>Behaviour</h2><table><tr><th>robot</th><th>near wall (bench)</th><th>(sim)</th><th>speed cm/s (bench)</th>
<th>(sim)</th><th>turn deg/s (bench)</th><th>(sim)</th>{at_wall_head}</tr>{beh}</table>
<h2>Envelope used by the simulated contests</h2>
<table><tr><th>aspect</th><th>estimate</th><th>low</th><th>high</th></tr>{env}</table>
</body></html>
"""
    page_path = root / "report.html"
    write_atomic(page_path, page.encode())
    return page_path
