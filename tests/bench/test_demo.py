"""`gapbench demo --quick`: the main job on the virtual bench, end to end, with its report and summary."""

from __future__ import annotations

import csv
import json
import subprocess
from pathlib import Path

import pytest

from calibration.recording import read_recording
from sim.envelope import read_envelope

from ..conftest import gapbench_cmd, render_in_chromium, skip_if_refused_for_timing


def word_changes(recordings: list[Path]) -> list[int]:
    """Per recording and robot, how often the motor words changed between telemetry lines
    (read with the csv module, not the calibration's reader). A quick trial (12 s) is one of the
    loop fit's windows."""
    counts = []
    for rec in recordings:
        with open(rec / "telemetry.csv", newline="") as f:
            rows = list(csv.DictReader(f))
        for robot in sorted({r["robot"] for r in rows}):
            words = [(r["motor_left"], r["motor_right"]) for r in rows if r["robot"] == robot]
            counts.append(sum(a != b for a, b in zip(words, words[1:])))
    return counts


def _run_demo(tmp_path: Path, rounds: int) -> tuple[Path, str]:
    out = tmp_path / "demo"
    r = subprocess.run(gapbench_cmd() + ["demo", "--out", str(out), "--quick", "--rounds", str(rounds)],
                       capture_output=True, text=True, timeout=900)
    if r.returncode != 0:
        skip_if_refused_for_timing(r.stderr)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "[demo] calibration trial ir-approach" in r.stdout and "gen 15/15" in r.stdout + r.stderr
    return out, r.stdout


def _check_round_one(out: Path, rounds: int, tmp_path: Path) -> tuple[dict, str]:
    """Calibration, the two controller sets, champions, cross-play and the report: every figure
    against the trials' own score files. Returns the summary and the report's text."""
    summary = json.loads((out / "summary.json").read_text())
    # the fitted envelope is near the thesis-like reality behind the twin (through serial, camera, tracking)
    fitted, real = summary["fitted_envelope"], summary["reality_profile"]
    assert abs(fitted["actuation_latency_s"] - real["actuation_latency_s"]) <= 0.04
    assert abs(fitted["ir_latency_s"] - real["ir_latency_s"]) <= 0.04  # the mean age: delay + half the refresh
    assert abs(fitted["ir_max_range_cm"] - real["ir_max_range_cm"]) <= 0.1 * real["ir_max_range_cm"]
    for w in ("left", "right"):
        want = real["motor_fastforward_cm_s"][w]
        assert abs(fitted["motor_fastforward_cm_s"][w] - want) <= 0.05 * want
    env = read_envelope(out / "envelope.json")
    assert env.fit and len(env.fit["recordings"]) == 4 * rounds  # the last round's: scripts and contests
    # the refresh is resolved, so the fitted envelope carries the sample-and-hold model for the simulator
    # (summary.json gives the reality's truths for the extensions, typed in the profile)
    assert real["ir_delay_s"] == 0.15 and real["ir_refresh_s"] == 0.1 and real["ir_latency_s"] == 0.2
    assert env.sample_and_hold and abs(fitted["ir_delay_s"] - real["ir_delay_s"]) <= 0.04
    assert abs(fitted["ir_refresh_s"] - real["ir_refresh_s"]) <= 0.02
    assert abs(fitted["actuation_time_constant_s"] - real["actuation_time_constant_s"]) <= 0.03
    assert set(summary["controllers"]) == {"fitted", "perfect"}
    for ctl in summary["controllers"].values():
        assert set(ctl["transfer_ratio"]) == {"predator", "prey"}
        for t in ctl["trials"]:
            assert (out / t).exists()
        scores = [json.loads((out / t).with_name("score.json").read_text()) for t in ctl["trials"]]
        brier = sum((sc["sim"]["catch_rate"] - float(sc["real"]["caught"])) ** 2 for sc in scores) / len(scores)
        assert abs(ctl["catch_brier"] - brier) < 1e-3
        assert ctl["bench_catches"] == sum(sc["real"]["caught"] for sc in scores)
        assert len(ctl["per_trial"]) == len(scores) and "transfer_ratio_total" in ctl["ci95"]
        for sc in scores:  # each contest's catch, for the simulation's own band of the Brier score
            assert len(sc["sim"]["caught"]) == sc["sim_trials"]
            assert sum(sc["sim"]["caught"]) / sc["sim_trials"] == sc["sim"]["catch_rate"]
        null = ctl["sim_null"]
        assert null["catch_brier"] is not None and 0 <= null["transfer_ratio_total"]["p"] <= 1
        assert 0 <= null["catch_brier"]["goal"]["exact_share"] <= 1
        # the share of time touching a wall, from the trials' own behaviour descriptors
        walls = ctl["behaviour"]["pred"]["at_wall"]
        bench_walls = [sc["behaviour"]["pred"]["real"]["at_wall"] for sc in scores]
        assert abs(walls["bench"] - sum(bench_walls) / len(scores)) < 1e-3
        assert 0.0 <= walls["sim"] <= 1.0
    # the perfect world is deterministic: its own band is a point, at 1 for the ratios and 0 for the Brier score
    null = summary["controllers"]["perfect"]["sim_null"]
    assert null["transfer_ratio_total"]["band95"] == [1.0, 1.0] and null["catch_brier"]["band95"] == [0.0, 0.0]
    # champions by master tournament: each set's pair is its selection's best, stored beside it
    from sim.evolve.store import genome_hash
    from sim.genome.xmlio import read_genome

    assert set(summary["champions"]) == {"fitted", "perfect"} | ({"fitted-round2", "perfect-round2"} if rounds == 2
                                                                 else set())
    for name, per in summary["champions"].items():
        doc = json.loads((out / "champions" / f"{name}.json").read_text())
        assert doc["format"] == "gapbench.champions/1"
        for sp in ("predator", "prey"):
            sel = doc["species"][sp]
            assert sel["champion"]["mean"] == max(c["mean"] for c in sel["candidates"])
            assert abs(sel["champion"]["mean"] - per[sp]["mean"]) < 1e-4
            assert genome_hash((out / "champions" / f"{name}-{sp}.xml").read_bytes()) == sel["champion"]["hash"]
            read_genome(out / "champions" / f"{name}-{sp}.xml")
    page = out / "report.html"
    text = page.read_text()
    # cross-play: each species' champions against the same opponents, from the trials' own scores
    play = summary["cross_play"]
    own = {k: summary["controllers"][k]["per_trial"] for k in ("fitted", "perfect")}
    cross = {k: v["per_trial"] for k, v in summary["cross_sets"].items()}
    pairs = {("fitted", "fitted"): own["fitted"], ("perfect", "perfect"): own["perfect"],
             ("fitted", "perfect"): cross["cross_fitted_predator"],
             ("perfect", "fitted"): cross["cross_perfect_predator"]}
    for sp in ("predator", "prey"):
        for champ in ("fitted", "perfect"):
            mine = [t["bench"][sp] for opp in ("fitted", "perfect")
                    for t in pairs[(champ, opp) if sp == "predator" else (opp, champ)]]
            assert abs(play[sp][champ]["mean"] - sum(mine) / len(mine)) < 1e-3
            assert len(play[sp][champ]["ci95"]) == 2
    assert "Cross-play on the bench" in text and "master tournament" in text and "Touching the walls" in text
    _check_forecast(out, summary)
    assert "fitted simulation" in text
    for rec in (out / "recordings").iterdir():
        read_recording(rec)
    assert "Controllers: simulation vs bench" in text and "calibration/report.html" in text
    assert "as simulated: 95 % band" in text
    assert "Brier score" in text and f"{summary['controllers']['fitted']['catch_brier']:.3f}" in text
    assert (out / "transfer.png").exists() and (out / "calibration" / "report.html").exists()
    assert not render_in_chromium(page, tmp_path / "shot.png", 1800)
    return summary, text


def _check_forecast(out: Path, summary: dict) -> None:
    """Cross-play as the fitted envelope forecasts it (`cross_play_sim`): the fitted set's and the
    cross sets' simulated sides are their trials' own; the perfect set's trials are simulated again
    with the fitted envelope. The truth for that is `score_recording` called here with the run's
    envelope file, seeds and set-up (consistency of the plumbing: the same code scores both). The
    kept forecast is reused while what it was made from holds, and made again when it does not."""
    import bench.score
    from bench.demo import DemoPlan, fitted_forecasts, sim_config

    plan = DemoPlan(**json.loads((out / "demo-plan.json").read_text())["plan"])
    seed = summary["seed"]
    suffix = "" if plan.rounds == 1 else f"-round{plan.rounds}"
    env = read_envelope(out / "envelope.json")
    sim = summary["cross_play_sim"]
    own = {k: summary["controllers"][k]["per_trial"] for k in ("fitted", "perfect")}
    cross = {k: v["per_trial"] for k, v in summary["cross_sets"].items()}
    again = []
    for k in range(plan.trials):
        s = bench.score.score_recording(out / "recordings" / f"contest-perfect{suffix}-{k}", envelope=env,
                                        sim_trials=plan.sim_trials, seed=seed + 1000 * k, config=sim_config(plan))
        again.append({sp: s.summary["sim"]["fitness"][sp]["mean"] for sp in ("predator", "prey")})
    pairs = {("fitted", "fitted"): [t["sim"] for t in own["fitted"]], ("perfect", "perfect"): again,
             ("fitted", "perfect"): [t["sim"] for t in cross["cross_fitted_predator"]],
             ("perfect", "fitted"): [t["sim"] for t in cross["cross_perfect_predator"]]}
    for sp in ("predator", "prey"):
        for champ in ("fitted", "perfect"):
            mine = [t[sp] for opp in ("fitted", "perfect")
                    for t in pairs[(champ, opp) if sp == "predator" else (opp, champ)]]
            assert abs(sim[sp][champ]["mean"] - sum(mine) / len(mine)) < 1e-3, (sp, champ)
    assert summary["rounds"][-1]["cross_play_sim"]["prey"]["fitted"] == sim["prey"]["fitted"]["mean"]
    for sp in ("predator", "prey"):  # the band's bench figure is cross-play's own difference
        assert sim[sp]["bench_band"]["bench"] == pytest.approx(summary["cross_play"][sp]["difference"]["mean"],
                                                               abs=1e-3)
        assert summary["rounds"][-1]["cross_play_sim"][sp]["bench_p"] == sim[sp]["bench_band"]["p"]

    def refuse(*a, **k):
        raise AssertionError("simulated again although nothing changed")

    real_score = bench.score.score_recording
    bench.score.score_recording = refuse
    try:
        kept = fitted_forecasts(out, "perfect" + suffix, env, plan, seed)
    finally:
        bench.score.score_recording = real_score
    for t, want in zip(kept, again, strict=True):
        assert t["sim"] == pytest.approx(want) and len(t["sim_all"]["prey"]) == plan.sim_trials
    calls = []

    def counting(*a, **k):
        calls.append(k["envelope"])
        return real_score(*a, **k)

    from sim.envelope import thesis_preset

    bench.score.score_recording = counting
    try:
        fitted_forecasts(out, "perfect" + suffix, thesis_preset(), plan, seed)  # another envelope: made again
    finally:
        bench.score.score_recording = real_score
    assert len(calls) == plan.trials


def test_quick_demo_calibrates_evolves_runs_scores_and_reports(tmp_path):
    """One round of the loop (`demo --quick`): calibration through serial, camera and tracking,
    both controller sets evolved, run and scored, cross-play and the report; every figure is
    checked against the trials' own score files. The two-round run is the slow test below."""
    out, _ = _run_demo(tmp_path, 1)
    summary, text = _check_round_one(out, 1, tmp_path)
    rounds = summary["rounds"]
    assert [x["round"] for x in rounds] == [1] and [x["recordings"] for x in rounds] == [4]
    assert rounds[0]["envelope_change"] is None
    assert rounds[0]["catch_brier"]["fitted"] == summary["controllers"]["fitted"]["catch_brier"]
    assert "control_loop" not in read_envelope(out / "envelope.json").fit  # the scripts hold each command


@pytest.mark.slow
def test_quick_demo_with_two_rounds_recalibrates_from_its_contests(tmp_path):
    """Two rounds of the loop (`demo --quick --rounds 2`, the 5-minute goal): the second
    recalibrates from the scripts and every contest trial of the first and evolves on; the one-round
    checks hold for its last round, and the rounds' figures are checked against their envelopes."""
    out, stdout = _run_demo(tmp_path, 2)
    assert "[demo] round 2: recalibrating from all 8 recordings so far" in stdout
    summary, text = _check_round_one(out, 2, tmp_path)
    # the refinement rounds: round 2 calibrated from the 4 scripts and round 1's 4 contest trials
    rounds = summary["rounds"]
    assert [x["round"] for x in rounds] == [1, 2] and [x["recordings"] for x in rounds] == [4, 8]
    assert rounds[0]["envelope_change"] is None and rounds[1]["envelope_change"]["mean"] is not None
    env2 = read_envelope(out / "rounds" / "envelope-2.json")
    assert len(env2.fit["recordings"]) == 8 and any("contest-" in p for p in env2.fit["recordings"])
    from bench.refine import envelope_change

    env1 = read_envelope(out / "rounds" / "envelope-1.json")
    # the contests fed the fits: more motor segments and IR samples, and the control loop, which
    # only controllers' recordings show (the scripts hold each command for seconds)
    assert env2.fit["samples"]["motor"] > env1.fit["samples"]["motor"]
    assert env2.fit["samples"]["ir"] > env1.fit["samples"]["ir"]
    assert "control_loop" not in env1.fit
    # The loop shows only where the champions change their motor words often enough (the fit asks
    # for MIN_WINDOW_CHANGES in a window and MIN_CHANGES in all), which depends on what evolution
    # made of this run's calibration. The changes are counted here from the telemetry files.
    from calibration.fit_loop import MIN_CHANGES, MIN_WINDOW_CHANGES

    counts = word_changes([Path(p) for p in env2.fit["recordings"] if "contest-" in Path(p).name])
    if sum(n for n in counts if n >= MIN_WINDOW_CHANGES) >= MIN_CHANGES:
        assert "control_loop" in env2.fit, (counts, env2.fit["notes"])
        assert abs(env2.control_period_s.estimate - 0.1) < 0.01  # the genomes' 100 ms loop
    else:  # too few changes: the prior's period, and a note that says so
        assert "control_loop" not in env2.fit
        assert any(n.startswith("control_period_s: the motor-word changes show no loop") for n in env2.fit["notes"])
    want = envelope_change(env1, env2)
    assert abs(rounds[1]["envelope_change"]["mean"] - want["mean"]) < 1e-3
    assert rounds[1]["catch_brier"]["fitted"] == summary["controllers"]["fitted"]["catch_brier"]
    # the Brier score's change between the rounds, and its null, from the rounds' own score files
    from bench.gap_stats import brier_change

    assert rounds[0]["catch_brier_change"] is None
    for name in ("fitted", "perfect"):
        move = rounds[1]["catch_brier_change"][name]
        assert abs(move["observed"] - (rounds[1]["catch_brier"][name] - rounds[0]["catch_brier"][name])) < 2e-4
        files = [[json.loads((out / "scores" / f"{name}{sfx}-{k}" / "score.json").read_text())
                  for k in range(len(summary["controllers"][name]["trials"]))] for sfx in ("", "-round2")]
        assert move == brier_change(*files, seed=summary["seed"])
    assert "fitted Brier change" in text
    assert "Refinement rounds" in text
