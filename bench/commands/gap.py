"""`gapbench gap`: a lab's reality-gap figures from its scored trials (what the demo's summary.json
holds): per set the transfer ratios, the catch's Brier score and their bands as simulated;
cross-play of the two sets' champions; and, given the round before's figures, the Brier score's
change against an exactly right simulation's."""

from __future__ import annotations

import argparse
import hashlib
import json
import math
from pathlib import Path
from typing import Any

from bench.commands.common import nonneg_int, output_file
from bench.errors import CliError
from bench.gap_stats import PAIRINGS, SPECIES, brier_change, cross_play, set_figures, trial_entry

GAP_FORMAT = "gapbench.gap/1"
# the pairings' trials, each an option (--cross-fitted-predator ...): the controller sets, then the cross sets
SET_OPTIONS = tuple(PAIRINGS.values())


def _field(doc: Any, dotted: str, path: Path) -> Any:
    v = doc
    for part in dotted.split("."):
        if not isinstance(v, dict) or part not in v:
            raise CliError(f"{path}: field {dotted} is missing (not a score.json of `gapbench score`)")
        v = v[part]
    return v


def _number(doc: Any, dotted: str, path: Path, lo: float | None = None, hi: float | None = None) -> float:
    v = _field(doc, dotted, path)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
            or (lo is not None and v < lo) or (hi is not None and v > hi):
        span = "" if lo is None else f" in [{lo:g}, {hi:g}]" if hi is not None else f" >= {lo:g}"
        raise CliError(f"{path}: field {dotted}: expected a number{span}, got {v!r}")
    return float(v)


def read_score(path_text: str) -> tuple[Path, dict[str, Any]]:
    """A score summary (`gapbench score`'s JSON, or the score.json in its --report folder), checked
    for the fields the figures use; a one-line error names the file and field."""
    p = Path(path_text)
    if p.is_dir():
        p = p / "score.json"
    if not p.is_file():
        raise CliError(f"{p}: no such file" + (" (a score report folder holds score.json)"
                                               if p.name == "score.json" else ""))
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise CliError(f"{p}: cannot be read ({exc})") from None
    except ValueError as exc:
        raise CliError(f"{p}: not JSON ({exc})") from None
    for sp in SPECIES:
        _number(doc, f"real.fitness.{sp}", p)
        _number(doc, f"sim.fitness.{sp}.mean", p)
        listed = doc["sim"]["fitness"][sp].get("all")
        if listed is not None and (not isinstance(listed, list) or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in listed)):
            raise CliError(f"{p}: field sim.fitness.{sp}.all: expected a list of numbers")
    if not isinstance(_field(doc, "real.caught", p), bool):
        raise CliError(f"{p}: field real.caught: expected true or false, got {doc['real']['caught']!r}")
    _number(doc, "sim.catch_rate", p, 0.0, 1.0)
    caught = doc["sim"].get("caught")
    if caught is not None and (not isinstance(caught, list) or not all(isinstance(c, bool) for c in caught)):
        raise CliError(f"{p}: field sim.caught: expected a list of true/false")
    return p, doc


def _digest(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def _read_before(path_text: str) -> dict[str, list[dict[str, Any]]]:
    """The round before's trials, per set, from its gap.json: the score files it lists, each checked
    against the digest it was read with (a changed or lost file is refused, naming it)."""
    p = Path(path_text)
    if not p.is_file():
        raise CliError(f"{p}: no such file")
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        raise CliError(f"{p}: not a gap.json document ({exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != GAP_FORMAT or not isinstance(doc.get("inputs"), dict):
        raise CliError(f"{p}: field format: expected {GAP_FORMAT!r} (a file written by `gapbench gap --json`)")
    out = {}
    for name, files in doc["inputs"].items():
        if not isinstance(files, list):
            raise CliError(f"{p}: field inputs.{name}: expected a list of score files")
        scores = []
        for i, f in enumerate(files):
            if not isinstance(f, dict) or not isinstance(f.get("path"), str) or not isinstance(f.get("sha256"), str):
                raise CliError(f"{p}: field inputs.{name}[{i}]: expected path and sha256")
            sp, score = read_score(f["path"])
            if _digest(sp) != f["sha256"]:
                raise CliError(f"{sp}: changed since {p} was written (its sha256 differs); the round before's "
                               "figures need the files they were computed from")
            scores.append(score)
        out[name] = scores
    return out


def cmd_gap(args: argparse.Namespace) -> int:

    out = output_file(args.json) if args.json else None
    given = {name: getattr(args, name) for name in SET_OPTIONS if getattr(args, name)}
    if not given:
        raise CliError("give the score files of at least one set (--fitted, --perfect, ...)", code=2)
    read = {name: [read_score(s) for s in files] for name, files in given.items()}
    forecast = [read_score(s) for s in args.perfect_forecast or []]
    before = _read_before(args.before) if args.before else {}
    crossing = {"cross_fitted_predator", "cross_perfect_predator"} & set(given)
    if crossing and len(crossing) < 2:
        missing = ({"cross_fitted_predator", "cross_perfect_predator"} - crossing).pop()
        raise CliError(f"--{missing.replace('_', '-')}: cross-play needs both cross pairings' trials")
    if crossing or forecast:
        need = ["fitted", "perfect", *sorted(crossing)]
        for name in need:
            if name not in given:
                raise CliError(f"--{name.replace('_', '-')}: cross-play needs the trials of all four pairings")
        n = len(read["fitted"])
        for name in need[1:]:
            if len(read[name]) != n:
                raise CliError(f"--{name.replace('_', '-')}: {len(read[name])} trials, where --fitted has {n}: "
                               "cross-play pairs trial k of every pairing (the same start)")
        if forecast and len(forecast) != n:
            raise CliError(f"--perfect-forecast: {len(forecast)} trials, where --perfect has {n}")
        if forecast and not crossing:
            raise CliError("--perfect-forecast: the forecast of cross-play needs --cross-fitted-predator and "
                           "--cross-perfect-predator too")

    figures = {name: set_figures([d for _, d in rs], seed=args.seed) for name, rs in read.items()}
    doc: dict[str, Any] = {"format": GAP_FORMAT, "seed": args.seed, "sets": figures}
    if crossing:
        per_trial = {name: figures[name]["per_trial"] for name in SET_OPTIONS}
        doc["cross_play"] = cross_play(per_trial, seed=args.seed)
        if forecast:
            doc["cross_play_sim"] = cross_play({**per_trial, "perfect": [trial_entry(d) for _, d in forecast]},
                                               seed=args.seed, side="sim")
    if before:
        doc["catch_brier_change"] = {name: brier_change(before[name], [d for _, d in read[name]], seed=args.seed)
                                     for name in ("fitted", "perfect") if name in before and name in read}
    doc["inputs"] = {name: [{"path": str(p.resolve()), "sha256": _digest(p)} for p, _ in rs]
                     for name, rs in read.items()}
    for line in _lines(doc):
        print(line)
    if out is not None:
        from sim.files import write_atomic

        write_atomic(out, (json.dumps(doc, indent=1) + "\n").encode())
    return 0


def _span(iv: list[float] | None) -> str:
    return "-" if iv is None else f"{iv[0]:.3f} to {iv[1]:.3f}"


def _lines(doc: dict[str, Any]) -> list[str]:
    """The figures as text, a set or a comparison a line."""
    lines = []
    for name, f in doc["sets"].items():
        null = f.get("sim_null") or {}
        b = null.get("catch_brier") or {}
        ratios = " / ".join("-" if f["transfer_ratio"][sp] is None else f"{f['transfer_ratio'][sp]:.2f}"
                            for sp in SPECIES)
        ps = [(null.get("transfer_ratio") or {}).get(sp, {}).get("p") for sp in SPECIES] + [
            (null.get("transfer_ratio_total") or {}).get("p")]
        lines.append(
            f"{name}: {len(f['per_trial'])} trials, {f['bench_catches']} caught on the bench, simulated rate "
            f"{f['sim_catch_rate']:.2f}; Brier {f['catch_brier']:.3f} ({_span(f['ci95']['catch_brier'])})"
            + ("" if not b else f", exact simulation expects {b['expected']:.3f}, p {b['p']:.3f}"
               + ("" if "goal" not in b else f", and meets <= {b['goal']['at_most']:g} in "
                  f"{b['goal']['exact_share']:.2f} of its draws"))
            + f"; transfer ratio predator / prey {ratios}, total "
            + ("-" if f["transfer_ratio_total"] is None else f"{f['transfer_ratio_total']:.2f}")
            + ("" if not null else " (p as simulated " + " / ".join("-" if v is None else f"{v:.2f}" for v in ps)
               + ")"))
        walls = {robot: d["at_wall"] for robot, d in (f.get("behaviour") or {}).items() if "at_wall" in d}
        if walls:
            lines.append(f"{name}: share of the time touching a wall, bench / sim: " + "; ".join(
                f"{robot} {w['bench']:.2f} / {w['sim']:.2f} (difference {w['difference']['mean']:+.2f}, "
                f"{_span(w['difference']['ci95'])})" for robot, w in walls.items()))
    for key, what in (("cross_play", "cross-play on the bench"), ("cross_play_sim", "cross-play as forecast")):
        for sp in SPECIES if key in doc else ():
            c = doc[key][sp]
            band = c.get("bench_band")
            lines.append(f"{what}, {sp}: fitted {c['fitted']['mean']:.3f}, perfect {c['perfect']['mean']:.3f}, "
                         f"difference {c['difference']['mean']:+.3f} ({_span(c['difference']['ci95'])})"
                         + ("" if not band else f"; the bench's {band['bench']:+.3f} has p {band['p']} in its band"))
    for name, m in (doc.get("catch_brier_change") or {}).items():
        lines.append(f"Brier change, {name}: " + ("- (a trial lists fewer than two simulated contests)" if m is None
                     else f"{m['observed']:+.3f}; an exactly right simulation {m['expected']:+.3f} "
                          f"({_span(m['band95'])}), p of the rise {m['p']:.3f}, it keeps from rising "
                          f"{m['exact_no_rise']:.2f} of the time"))
    return lines


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "gap", help="a round's reality-gap figures from scored trials: Brier, bands, cross-play, the change",
        description="Figures of the controller sets from their trials' score.json files (`gapbench score`): "
                    "transfer ratios and the catch's Brier score with bootstrap intervals and their bands as "
                    "simulated; cross-play of the fitted and perfect champions when all four pairings are given "
                    "(trial k of each from the same start, in the order given); with --before, the Brier score's "
                    "change from the round before against an exactly right simulation's.")
    for name in SET_OPTIONS:
        p.add_argument("--" + name.replace("_", "-"), dest=name, nargs="+", metavar="SCORE",
                       help="score.json files (or score report folders) of this pairing's trials, in start order")
    p.add_argument("--perfect-forecast", nargs="+", metavar="SCORE",
                   help="the perfect set's trials scored with the fitted envelope (`gapbench score --envelope`), "
                        "for the forecast of cross-play")
    p.add_argument("--before", metavar="GAP.json", help="the round before's figures (`gapbench gap --json`)")
    p.add_argument("--seed", type=nonneg_int, default=0, help="for the bootstrap resamples")
    p.add_argument("--json", metavar="FILE", help="write the figures here (the next round's --before)")
    p.set_defaults(func=cmd_gap)
