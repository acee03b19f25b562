"""The demo's report: controllers evolved with the fitted envelope vs in a perfect world, in simulation
and on the bench, and the fitted envelope against the reality profile."""

from __future__ import annotations

import html
from pathlib import Path
from typing import Any

import numpy as np

from calibration.report import REPORT_STYLE, envelope_rows, pyplot
from sim.envelope import Envelope
from sim.files import write_atomic


def _plot(out: Path, summary: dict[str, Any]) -> None:
    plt = pyplot()
    ctl = summary["controllers"]
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    names = list(ctl)
    for ax, sp in zip(axes, ("predator", "prey"), strict=True):
        x = np.arange(len(names))
        ax.bar(x - 0.2, [ctl[n]["sim_fitness"][sp] for n in names], 0.4, label="simulation")
        ax.bar(x + 0.2, [ctl[n]["bench_fitness"][sp] for n in names], 0.4, label="bench (twin)")
        ax.set_xticks(x)
        ax.set_xticklabels([f"{n}\nratio {ctl[n]['transfer_ratio'][sp]}" for n in names])
        ax.set_title(f"{sp} fitness")
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "transfer.png", dpi=80)
    plt.close(fig)


def _span(iv: list[float] | None) -> str:
    return "-" if iv is None else f"{iv[0]:.2f} - {iv[1]:.2f}"


def _null(entry: dict[str, Any] | None) -> str:
    """A figure's band and p-value if the bench had gone as simulated (gap_stats.sim_null)."""
    if entry is None or entry["band95"] is None:
        return "<td>-</td><td>-</td>"
    return f"<td>{_span(entry['band95'])}</td><td>{entry['p']:.3f}</td>"


def _expected(entry: dict[str, Any] | None) -> str:
    """The Brier score an exactly right simulation expects (gap_stats.sim_null; older summaries lack it)."""
    return "-" if entry is None or entry.get("expected") is None else f"{entry['expected']:.3f}"


def _goal_share(entry: dict[str, Any] | None) -> str:
    """How often an exactly right simulation meets the Brier goal (gap_stats.sim_null; older summaries lack it)."""
    goal = None if entry is None else entry.get("goal")
    return "-" if goal is None else f"{goal['exact_share']:.2f}"


WALLS_WARN = 0.1  # a set's bench and simulated share of time at walls this far apart is worth a warning


def _rounds_html(rounds: list[dict[str, Any]]) -> str:
    """The refinement rounds: prediction quality, bench fitness and how far the envelope moved."""
    if len(rounds) < 2:
        return ""

    def p(v: Any) -> str:
        return "-" if v is None else f"{v:.3f}"

    def moved(r: dict[str, Any]) -> str:  # the fitted Brier score's change (older summaries lack it)
        m = (r.get("catch_brier_change") or {}).get("fitted")
        if m is None:
            return "<td>-</td><td>-</td><td>-</td>"
        return (f"<td>{m['observed']:+.3f}</td><td>{m['expected']:+.3f} ({_span(m['band95'])})</td>"
                f"<td>{m['p']:.3f}</td>")

    rows = "".join(
        f"<tr><td>{r['round']}</td><td>{r['recordings']}</td>"
        f"<td>{'-' if r['envelope_change'] is None else r['envelope_change']['mean']}</td>"
        f"<td>{'-' if r['envelope_change'] is None else html.escape(str(r['envelope_change']['largest']))}</td>"
        f"<td>{r['catch_brier']['fitted']:.3f}</td><td>{r['catch_brier']['perfect']:.3f}</td>"
        f"{moved(r)}"
        f"<td>{p(r['band_p']['fitted']['transfer_ratio_total'])}</td>"
        f"<td>{sum(r['bench_fitness']['fitted'].values()):.3f}</td>"
        f"<td>{r['cross_play']['predator']['fitted']:.3f} / {r['cross_play']['predator']['perfect']:.3f}</td>"
        f"<td>{r['cross_play']['prey']['fitted']:.3f} / {r['cross_play']['prey']['perfect']:.3f}</td></tr>"
        for r in rounds
    )
    return f"""<h2>Refinement rounds</h2>
<p>Each round after the first recalibrates from every recording so far (the calibration scripts and all contest
trials) and evolves both sets on from their last populations. The envelope's change is the mean, over the aspects,
of how far each estimate moved in units of the previous interval's width. The fitted Brier score's change from the
round before is set against the change an exactly right simulation would show with the same trials (its mean and
95 % band): the rounds trial different champions, and an exact forecast scores worse on closer contests. A small
p is a rise that chance does not explain.</p>
<table><tr><th>round</th><th>recordings calibrated</th><th>envelope change</th><th>moved most</th>
<th>Brier fitted</th><th>Brier perfect</th><th>fitted Brier change</th><th>as an exact simulation (95 %)</th>
<th>p of the rise</th><th>fitted total ratio p as simulated</th><th>fitted bench fitness
(both)</th><th>cross-play predator fitted / perfect</th><th>cross-play prey fitted / perfect</th></tr>
{rows}</table>"""


def walls_warnings(name: str, figures: dict[str, Any], least: float = WALLS_WARN) -> list[str]:
    """Lines for robots of a set that touch the walls for a share of the time on the bench that
    differs from their simulation's by at least `least`, with an interval clear of 0: the simulation
    does not reproduce where the controller spends its time, so its forecast of the set is suspect."""
    out = []
    for robot, d in (figures.get("behaviour") or {}).items():
        w = d.get("at_wall")
        iv = None if w is None else w["difference"]["ci95"]
        if iv is None or abs(w["difference"]["mean"]) < least or iv[0] <= 0.0 <= iv[1]:
            continue
        out.append(f"'{name}' {robot} touches a wall {w['bench']:.2f} of the time on the bench and {w['sim']:.2f} "
                   f"in its simulation (difference {w['difference']['mean']:+.2f}, 95 % {iv[0]:+.2f} to "
                   f"{iv[1]:+.2f}): the simulation does not reproduce how long it stays at the walls "
                   "(the walls' contact, or what makes it leave them: its sensing, its wheels)")
    return out


def _walls_html(summary: dict[str, Any]) -> str:
    """Each set's share of the time touching a wall, bench and simulated (older summaries lack it)."""
    sets = {**summary["controllers"], **summary.get("cross_sets", {})}
    rows = "".join(
        f"<tr><td>{html.escape(name)}</td><td>{robot}</td><td>{d['at_wall']['bench']:.2f}</td>"
        f"<td>{d['at_wall']['sim']:.2f}</td><td>{d['at_wall']['difference']['mean']:+.2f} "
        f"({_span(d['at_wall']['difference']['ci95'])})</td></tr>"
        for name, r in sets.items() for robot, d in (r.get("behaviour") or {}).items() if "at_wall" in d)
    if not rows:
        return ""
    return f"""<h2>Touching the walls</h2>
<p>The share of each trial a robot's outline is within 2 cm of a wall, on the bench and in the trial's simulated
contests (mean over trials; the difference with a 95 % bootstrap interval). How long a robot stays at a wall
depends on the simulator's contact model, which calibration does not fit, and on what makes the controller leave
(its sensing, its wheels). A set that spends a different share of its time there on the bench than in
simulation is one whose forecast the simulation does not back.</p>
<table><tr><th>trials</th><th>robot</th><th>bench</th><th>simulated</th><th>bench - simulated</th></tr>
{rows}</table>"""


def write_demo_report(out: Path, summary: dict[str, Any], fitted: Envelope, reality: Envelope) -> Path:
    _plot(out, summary)
    ctl = summary["controllers"]
    rows = ""
    for name, r in ctl.items():
        ci = r["ci95"]
        null = r.get("sim_null") or {}
        for sp in ("predator", "prey"):
            rows += (
                f"<tr><td>{name}</td><td>{sp}</td><td>{r['sim_fitness'][sp]:.3f}</td>"
                f"<td>{r['bench_fitness'][sp]:.3f}</td><td>{r['transfer_ratio'][sp]}</td>"
                f"<td>{_span(ci['transfer_ratio'][sp])}</td>{_null(null.get('transfer_ratio', {}).get(sp))}</tr>"
            )
        rows += (f"<tr><td>{name}</td><td>both (total)</td><td>{sum(r['sim_fitness'].values()):.3f}</td>"
                 f"<td>{sum(r['bench_fitness'].values()):.3f}</td><td>{r['transfer_ratio_total']}</td>"
                 f"<td>{_span(ci['transfer_ratio_total'])}</td>{_null(null.get('transfer_ratio_total'))}</tr>")
    catch_rows = "".join(
        f"<tr><td>{name}</td><td>{r['bench_catches']} of {len(r['trials'])}</td><td>{r['sim_catch_rate']:.2f}</td>"
        f"<td>{r['catch_brier']:.3f}</td><td>{_span(r['ci95']['catch_brier'])}</td>"
        f"{_null((r.get('sim_null') or {}).get('catch_brier'))}"
        f"<td>{_expected((r.get('sim_null') or {}).get('catch_brier'))}</td>"
        f"<td>{_goal_share((r.get('sim_null') or {}).get('catch_brier'))}</td></tr>"
        for name, r in ctl.items()
    )
    real_rows = {n: f"{iv.estimate:.4g}" for n, iv in envelope_rows(reality)}
    truth = summary["reality_profile"]  # with the extensions' truths (demo.reality_key_values)
    for name, key in (("ir.delay_s", "ir_delay_s"), ("ir.refresh_s", "ir_refresh_s"),
                      ("actuation_time_constant_s", "actuation_time_constant_s"),
                      ("actuation_accel_cm_s2", "actuation_accel_cm_s2")):
        if truth.get(key) is not None:
            real_rows.setdefault(name, f"{truth[key]:.4g}")
    env_rows = "".join(
        f"<tr><td>{html.escape(n)}</td><td>{iv.estimate:.4g}</td><td>{iv.low:.4g}</td><td>{iv.high:.4g}</td>"
        f"<td>{real_rows.get(n, '-')}</td></tr>"
        for n, iv in envelope_rows(fitted)
    )
    unmod = html.escape(", ".join(f"{k} = {v}" for k, v in reality.unmodelled.items())) or "none"
    links = "".join(f'<li><a href="{t}">{t}</a></li>' for r in ctl.values() for t in r["trials"])
    links += "".join(f'<li><a href="{t}">{t}</a></li>' for r in summary.get("cross_sets", {}).values()
                     for t in r["trials"])
    cross: dict[str, Any] = summary.get("cross_play") or {}
    forecast: dict[str, Any] = summary.get("cross_play_sim") or {}  # older summaries lack it
    cross_rows = ""
    for sp in ("predator", "prey") if cross else ():
        for where, doc in (("bench", cross), ("fitted simulation", forecast)):
            if not doc:
                continue
            c = doc[sp]
            vs = c["by_opponent"]
            cross_rows += (f"<tr><td>{sp}</td><td>{where}</td>"
                           f"<td>{c['fitted']['mean']:.3f} ({_span(c['fitted']['ci95'])})</td>"
                           f"<td>{c['perfect']['mean']:.3f} ({_span(c['perfect']['ci95'])})</td>"
                           f"<td>{c['difference']['mean']:+.3f} ({_span(c['difference']['ci95'])})</td>"
                           f"<td>{vs['fitted']['fitted']:.3f} / {vs['fitted']['perfect']:.3f}</td>"
                           f"<td>{vs['perfect']['fitted']:.3f} / {vs['perfect']['perfect']:.3f}</td>"
                           f"{_null(c.get('bench_band')) if where != 'bench' else '<td></td><td></td>'}</tr>")
    cross_html = "" if not cross else f"""<h2>Cross-play on the bench</h2>
<p>Each species' fitted and perfect champion against the same opponents (the other species' fitted and perfect
champions), from the same starts: {cross["trials_per_pairing"]} trial(s) per pairing. Fitness, mean with a
95 % bootstrap interval over starts; the difference is paired start by start. The "bench" rows are the trials;
the "fitted simulation" rows are the same pairings as the fitted envelope forecasts them (each trial's simulated
contests, the perfect set's simulated again with the fitted envelope). A difference the bench shows and the
forecast does not is a reality gap; one the forecast shows too was chosen by evolution in its own world. The last
two columns give the range of the bench's difference if every bench trial had gone as one of its simulated
contests, and the p of the bench's difference in it (two-sided).</p>
<table><tr><th>species</th><th>from</th><th>fitted champion</th><th>perfect champion</th><th>fitted - perfect</th>
<th>vs fitted opponent (fitted / perfect)</th><th>vs perfect opponent (fitted / perfect)</th>
<th>bench difference as forecast: 95 % band</th><th>p</th></tr>
{cross_rows}</table>"""
    chosen: dict[str, Any] = summary.get("champions") or {}
    champ_rows = "".join(
        f"<tr><td>{html.escape(name)}</td><td>{sp}</td><td>{c['generation']} #{c['index']}</td>"
        f"<td>{c['mean']:.3f} &plusmn; {c['se']:.3f}</td><td>{c['one_contest_best_mean']:.3f}</td>"
        f'<td><a href="{html.escape(c["selection"])}">{html.escape(c["selection"])}</a></td></tr>'
        for name, per in chosen.items() for sp, c in per.items())
    champ_html = "" if not chosen else f"""<h2>Champions</h2>
<p>Each set's champions were chosen by a master tournament in the set's own envelope: the last generation and the
bests of the generations just before it, each against the other species' last generation and its bests over the
run. The last column gives the tournament mean of the generation's stored best, the best of one contest, which
is mostly luck under noise.</p>
<table><tr><th>set</th><th>species</th><th>generation #index</th><th>tournament mean</th>
<th>one-contest best's mean</th><th>selection</th></tr>
{champ_rows}</table>"""
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>gapbench demo report</title>
<style>{REPORT_STYLE}</style>
</head><body>
<h1>Reality gap on the virtual bench (reality: {html.escape(summary["reality"])})</h1>
<p>Calibrated the envelope from the calibration scripts' recordings of the twin, evolved one population pair
with it and one in a perfect world (no noise, no latency), ran each pair's champions on the twin and scored
the trials with the simulator's fitness. Transfer ratio = bench fitness / simulated fitness (same genomes,
same start poses, each set's own envelope).
{"Quick run: short protocols and evolution, one trial per set." if summary["quick"] else ""}
Elapsed {summary["elapsed_s"]} s.</p>
<h2>Controllers: simulation vs bench</h2>
<table><tr><th>evolved with</th><th>species</th><th>sim fitness</th><th>bench fitness</th><th>transfer ratio</th>
<th>95 % interval</th><th>as simulated: 95 % band</th><th>p</th></tr>
{rows}</table>
<img src="transfer.png" alt="fitness in simulation and on the bench">
<p>Catches: a predator's bench fitness rises when its prey fails and the other way round, so the contest
outcome is shown too. Brier score = mean over trials of (simulated catch rate - bench outcome)<sup>2</sup>:
how well the simulation foretells each trial, 0 exactly, 0.25 no better than a coin toss.</p>
<p>The intervals are percentile bootstraps over the set's trials (whole trials resampled with replacement).
"As simulated" is the range a figure would take, with these trials and starts, if each bench trial had gone as
one more simulated contest (one of its contests stands in for the bench run, the others predict it); p is the
share of such stand-ins at least as far out as the bench figure (two-sided for ratios, one-sided for the Brier
score). A figure inside its band is no evidence of a reality gap at this number of trials; a deterministic
simulation (the perfect world) has a point band. "Expected" is the Brier score an exactly right simulation
scores on average with these trials: with catch rates near one half no forecast can score much below it. The last
column is the share of the band's draws at or below the goal of 0.15: how often an exactly right simulation would
meet it with these trials.</p>
<table><tr><th>evolved with</th><th>bench catches</th><th>simulated catch rate</th><th>Brier score</th>
<th>95 % interval</th><th>as simulated: 95 % band</th><th>p</th><th>as simulated: expected</th>
<th>an exact simulation meets Brier &le; 0.15</th></tr>
{catch_rows}</table>
{_walls_html(summary)}
{champ_html}
{cross_html}
{_rounds_html(summary.get("rounds") or [])}
<p>Trial reports:</p><ul>{links}</ul>
<h2>Fitted envelope vs the reality profile</h2>
<p>Calibration report: <a href="calibration/report.html">calibration/report.html</a>. The reality's unmodelled
effects (not in its envelope): {unmod}. A sample-and-hold IR sensor's readings are on average half a refresh
older than its delay, so the fitted IR latency is expected near delay + refresh / 2; when the refresh is
resolved the fitted envelope also gives the delay and the refresh themselves (ir.delay_s, ir.refresh_s), and the
simulator then samples and holds each IR sensor.</p>
<table><tr><th>aspect</th><th>fitted estimate</th><th>fitted low</th><th>fitted high</th><th>reality</th></tr>
{env_rows}</table>
</body></html>
"""
    path = out / "report.html"
    write_atomic(path, page.encode())
    return path
