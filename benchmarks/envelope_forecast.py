"""Which envelope foretells a set of bench trials better: the same contest recordings scored against
each envelope, with the demo's seeds, and the set's figures side by side.

    .venv/bin/python benchmarks/envelope_forecast.py REC_DIR [REC_DIR ...] --envelope NAME=FILE [...]
        [--closest-lag] [--at-estimates] [--axis-beam] [--config EXP.toml] [--sim-trials 10] [--seed 2005]

Each REC_DIR is one contest recording of the same two controllers (a demo run's
`recordings/contest-fitted-K`, or a `world_ablation.py` variant's); trial K's simulated
contests are drawn from seed + 1000 K as the demo draws them, so a run's own envelope gives the
run's own scores. With `--closest-lag`, each envelope that holds an acceleration limit is also
scored with the first-order lag its calibration fitted beside the ramp (`fit.actuation_shapes`),
as envelopes held before the ramp extension: the lag's dead time (its interval shifted with it)
and time constant, and no limit. With `--at-estimates`, each envelope is also scored with every
interval at its estimate (NAME@estimates, `sim.envelope.at_estimates`): calibration's best values
without the width it adds for what it does not know. With `--axis-beam`, each envelope is also
scored with its IR beam the axis alone (NAME@axis: `ir.beam_half_angle_deg` 0, what calibration
writes for a sensor that reads along one ray), and without the field (NAME@cone, the set-up's
cone) where it has one. `--config` gives the simulator's contest set-up (a `[contest]` table, e.g.
a run's `drive_kv_turn` range; default the simulator's own). Per envelope it prints the bench
catches, the simulated catch rate, the Brier score with its 95 % interval and its p as
simulated, and the transfer ratios with theirs; then each trial's simulated catch rate under
each envelope. The last line is one JSON object with every figure.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import re
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench.errors import CliError  # noqa: E402
from bench.gap_stats import set_figures  # noqa: E402
from bench.score import score_recording  # noqa: E402
from calibration.errors import CalibrationPackageError  # noqa: E402
from calibration.recording import read_recording  # noqa: E402
from calibration.track import track_recording  # noqa: E402
from sim.config import ConfigError, read_config  # noqa: E402
from sim.envelope import Envelope, EnvelopeError, Interval, at_estimates, read_envelope  # noqa: E402


def closest_lag(env: Envelope, source: str) -> Envelope:
    """The envelope with its acceleration limit replaced by the lag its calibration fitted beside it."""
    try:
        lag = env.fit["actuation_shapes"]["lag"] if env.fit else None
        dead, tau = float(lag["latency_s"]), float(lag["parameter"])
    except (KeyError, TypeError, ValueError):
        raise CliError(f"{source}: field fit.actuation_shapes.lag is missing (--closest-lag needs a calibrated "
                       "envelope)") from None
    lat = env.actuation_latency_s
    shift = dead - lat.estimate
    return dataclasses.replace(
        env, actuation_accel_cm_s2=None,
        actuation_latency_s=Interval(dead, max(lat.low + shift, 0.0), lat.high + shift),
        actuation_time_constant_s=Interval(tau, 0.95 * tau, 1.05 * tau) if tau > 0 else None)


def trial_number(rec: Path, position: int) -> int:
    m = re.search(r"-(\d+)$", rec.name)
    return int(m.group(1)) if m else position


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("recordings", type=Path, nargs="+", metavar="REC_DIR")
    ap.add_argument("--envelope", action="append", required=True, metavar="NAME=FILE")
    ap.add_argument("--closest-lag", action="store_true")
    ap.add_argument("--at-estimates", action="store_true")
    ap.add_argument("--axis-beam", action="store_true")
    ap.add_argument("--config", type=Path, metavar="EXP.toml")
    ap.add_argument("--sim-trials", type=int, default=10)
    ap.add_argument("--seed", type=int, default=2005)
    args = ap.parse_args()
    if args.sim_trials < 2:
        raise CliError(f"--sim-trials {args.sim_trials}: must be at least 2 (the band needs one to stand in)")
    envelopes: dict[str, Envelope] = {}
    for text in args.envelope:
        name, sep, path = text.partition("=")
        if not sep or not name or not path:
            raise CliError(f"--envelope {text!r}: give NAME=FILE")
        try:
            envelopes[name] = read_envelope(path)
        except EnvelopeError as exc:
            raise CliError(str(exc)) from None
        if args.closest_lag and envelopes[name].actuation_accel_cm_s2 is not None:
            envelopes[f"{name}-lag"] = closest_lag(envelopes[name], path)
    if args.at_estimates:
        envelopes.update({f"{name}@estimates": at_estimates(env) for name, env in list(envelopes.items())})
    if args.axis_beam:
        for name, env in list(envelopes.items()):
            if env.ir_beam_half_angle_deg is not None:
                envelopes[f"{name}@cone"] = dataclasses.replace(env, ir_beam_half_angle_deg=None)
            if env.ir_beam_half_angle_deg != Interval.fixed(0.0):
                envelopes[f"{name}@axis"] = dataclasses.replace(env, ir_beam_half_angle_deg=Interval.fixed(0.0))
    try:
        config = read_config(args.config) if args.config else None
    except ConfigError as exc:
        raise CliError(str(exc)) from None
    per: dict[str, list[dict[str, Any]]] = {n: [] for n in envelopes}
    for i, rec in enumerate(args.recordings):
        k = trial_number(rec, i)
        try:
            tracks = track_recording(read_recording(rec))  # once: the same video for every envelope
            for name, env in envelopes.items():
                s = score_recording(rec, envelope=env, sim_trials=args.sim_trials, seed=args.seed + 1000 * k,
                                    tracks=tracks, config=config).summary
                per[name].append(s)
        except CalibrationPackageError as exc:
            raise CliError(str(exc)) from None
        print(f"{rec.name}: caught {int(per[name][-1]['real']['caught'])} on the bench; simulated rate "
              + ", ".join(f"{n} {per[n][-1]['sim']['catch_rate']:.1f}" for n in envelopes), flush=True)
    rows: dict[str, Any] = {}
    print(f"\n{len(args.recordings)} trials, {args.sim_trials} simulated contests each:")
    print(f"{'envelope':16s} {'catches':>8s} {'sim rate':>8s} {'Brier':>6s} {'95 %':>13s} {'p':>5s} "
          f"{'ratio pred (p)':>15s} {'prey (p)':>12s} {'total (p)':>12s}")
    for name, scores in per.items():
        f = set_figures(scores, seed=args.seed)
        null, ci, tr = f["sim_null"], f["ci95"], f["transfer_ratio"]
        rows[name] = {"bench_catches": f["bench_catches"], "trials": len(scores),
                      "sim_catch_rate": round(f["sim_catch_rate"], 3), "catch_brier": f["catch_brier"],
                      "brier_ci95": ci["catch_brier"], "brier_p": null["catch_brier"]["p"],
                      "transfer_ratio": tr, "transfer_ratio_total": f["transfer_ratio_total"],
                      "ratio_p": {sp: null["transfer_ratio"][sp]["p"] for sp in ("predator", "prey")},
                      "total_p": null["transfer_ratio_total"]["p"],
                      "per_trial_sim_rate": [s["sim"]["catch_rate"] for s in scores]}
        r = rows[name]
        lo, hi = r["brier_ci95"]
        print(f"{name:16s} {r['bench_catches']:>4d}/{r['trials']:<3d} {r['sim_catch_rate']:8.2f} "
              f"{r['catch_brier']:6.3f} {lo:6.3f}-{hi:<6.3f} {r['brier_p']:5.2f} "
              f"{tr['predator']:7.2f} ({r['ratio_p']['predator']:.2f}) {tr['prey']:5.2f} ({r['ratio_p']['prey']:.2f})"
              f" {r['transfer_ratio_total']:5.2f} ({r['total_p']:.2f})")
    print(json.dumps({"recordings": [str(r) for r in args.recordings], "sim_trials": args.sim_trials,
                      "seed": args.seed, "envelopes": rows}))
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except CliError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(1)
