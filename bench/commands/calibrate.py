"""Calibration commands: track (video -> tracks.csv), calibrate (recordings -> envelope.json),
synth-recording (a synthetic recording with known truth)."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from typing import TYPE_CHECKING

from bench.commands.common import (
    ACCEPT_HELP,
    contest_config,
    input_file,
    nonneg_int,
    output_dir,
    output_file,
    poor_timing_hint,
    positive_float,
    positive_int,
    recording_dir,
    report_dir,
)
from bench.errors import CliError
from bench.progress import Bar

if TYPE_CHECKING:
    from sim.config import ContestConfig
    from sim.envelope import Envelope


def cmd_track(args: argparse.Namespace) -> int:
    from calibration.recording import read_recording
    from calibration.track import track_recording, write_tracks

    rec = read_recording(recording_dir(args.recording))
    out = output_file(args.out)
    overlay = output_file(args.overlay) if args.overlay else None
    tracks = track_recording(rec, progress=None if args.quiet else Bar("track"))
    write_tracks(tracks, out)
    if overlay is not None:
        from calibration.overlay import write_overlay

        write_overlay(rec, tracks, overlay, None if args.quiet else Bar("overlay"))
    summary = {
        "tracks": str(out),
        "camera_rms_px": tracks.camera_report["rms_px"],
        "frames": len(tracks.frames),
        "robots": tracks.stats["robots"],
        "issues": rec.issues,
    }
    print(json.dumps(summary))
    return 0


def cmd_calibrate(args: argparse.Namespace) -> int:
    from calibration.calibrate import calibrate
    from sim.envelope import read_envelope, write_envelope

    recs = [str(recording_dir(p)) for p in args.recordings]
    out = output_file(args.out)
    if args.margin < 0:
        raise CliError(f"--margin: must be >= 0, got {args.margin}")
    prior = read_envelope(input_file(args.prior)) if args.prior else None
    report_dir(args.report)
    bars: dict[str, Bar] = {}

    def progress(name: str, k: int, n: int) -> None:
        if name not in bars:
            bars[name] = Bar(f"track {name}")
        bars[name](k, n)

    with poor_timing_hint():
        cal = calibrate(recs, prior=prior, margin=args.margin, robot=args.robot,
                        progress=None if args.quiet else progress, accept_poor_timing=args.accept_poor_timing,
                        allow_prior=args.allow_prior)
    write_envelope(cal.envelope, out)
    if args.report:
        from bench.adequacy import briefly, replay, verdicts
        from calibration.report import write_report

        divergence = replay(cal)
        said = verdicts(divergence)
        page = write_report(cal, args.report, ([d.row() for d in divergence], said))
        print(f"report: {page}")
        for line in briefly(said, divergence, cal):
            print(f"warning: {line}", file=sys.stderr)
    env = cal.envelope
    print(
        json.dumps(
            {
                "envelope": str(out),
                "actuation_latency_s": env.actuation_latency_s.estimate,
                "ir_latency_s": env.ir_latency_s.estimate,
                "ir_max_range_cm": env.ir_max_range_cm.estimate,
                "brush_latency_s": env.brush_latency_s.estimate,
                "samples": env.fit["samples"] if env.fit else {},
                "notes": len(cal.notes),
            }
        )
    )
    return 0


def cmd_synth(args: argparse.Namespace) -> int:
    from calibration.synth import SynthCamera, protocol_scene, write_synthetic
    from sim.envelope import read_envelope

    out = output_dir(args.out, "recording directory")
    if out.exists() and any(out.iterdir()):
        raise CliError(f"{out}: directory exists and is not empty")
    if not out.parent.exists():
        raise CliError(f"{out}: directory {out.parent} does not exist")
    reality = read_envelope(input_file(args.reality)) if args.reality else _default_reality()
    try:
        w, h = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        raise CliError(f"--size: expected WIDTHxHEIGHT, got {args.size!r}") from None
    if not (160 <= w <= 4096 and 120 <= h <= 4096):
        raise CliError(f"--size: {args.size} is outside 160x120 .. 4096x4096")
    robots = tuple(r for r in args.robots.split(",") if r)
    if not robots or len(set(robots)) != len(robots):
        raise CliError(f"--robots: expected distinct comma-separated names, got {args.robots!r}")
    cam = SynthCamera(width=w, height=h, focal_px=700.0 * w / 1280)
    scene = protocol_scene(reality, args.protocol, robots=robots, seed=args.seed, camera=cam)
    if args.seconds is not None:
        scene = dataclasses.replace(scene, duration_s=min(args.seconds, scene.length_s))
    write_synthetic(scene, out, None if args.quiet else Bar("render"))
    print(json.dumps({"recording": str(out), "protocol": args.protocol, "seconds": scene.length_s}))
    return 0


def _default_reality() -> Envelope:
    from bench.realities import read_reality

    return read_reality("thesis-like")


def cmd_refine(args: argparse.Namespace) -> int:
    """Recalibrate from every recording so far with the run's envelope as the prior, and say how
    far the envelope moved and how to evolve on from the run's last population."""
    from bench.refine import envelope_change, last_population, run_envelope
    from calibration.calibrate import calibrate
    from sim.envelope import write_envelope
    from sim.evolve.store import STORE_NAME

    run = output_dir(args.run, "run directory")
    if not (run / STORE_NAME).exists():
        raise CliError(f"{run}: no run store ({STORE_NAME}) here: give the RUN_DIR of `gapbench evolve`")
    old = run_envelope(run)
    gen, _ = last_population(run)
    recs = [str(recording_dir(p)) for p in args.recordings]
    out = output_file(args.out)
    report_dir(args.report)
    with poor_timing_hint():
        cal = calibrate(recs, prior=old, margin=args.margin, accept_poor_timing=args.accept_poor_timing,
                        allow_prior=args.allow_prior)
    change = envelope_change(old, cal.envelope)
    write_envelope(cal.envelope, out)
    if args.report:
        from bench.adequacy import briefly, replay, verdicts
        from calibration.report import write_report

        divergence = replay(cal)
        said = verdicts(divergence)
        page = write_report(cal, args.report, ([d.row() for d in divergence], said))
        print(f"report: {page}")
        for line in briefly(said, divergence, cal):
            print(f"warning: {line}", file=sys.stderr)
    if args.json:
        from sim.files import write_atomic

        doc = {"run": str(run), "last_generation": gen, "recordings": recs, "envelope": str(out), "change": change}
        write_atomic(output_file(args.json), (json.dumps(doc, indent=1) + "\n").encode())
    big = f", most in {change['largest']} ({change['max']:.2f})" if change["largest"] else ""
    print(f"{out}: recalibrated from {len(recs)} recordings; the envelope moved {change['mean']} on average "
          f"(in interval widths){big}")
    print(f"evolve on from generation {gen} of {run}: gapbench evolve --from {run} --envelope {out} --out NEXT_RUN_DIR")
    return 0


def _gains(text: str) -> tuple[float, ...]:
    try:
        gains = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise CliError(f"--gains {text}: expected comma-separated numbers, e.g. 2,4,8,16,40") from None
    if not gains or not all(math.isfinite(g) and g > 0 for g in gains):
        raise CliError(f"--gains {text}: every gain must be a positive number")
    return tuple(sorted(set(gains)))


def _frictions(text: str | None, config: ContestConfig) -> tuple[float, ...]:
    """--wall-frictions: the set-up's friction first, then the others given, each one the contest
    set-up itself accepts (`sim.config.check_config`)."""
    configured = float(config.wall_friction)
    if text is None:
        return (configured,)
    from sim.config import WALL_FRICTION_MIN, ConfigError, check_config

    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise CliError(f"--wall-frictions {text}: expected comma-separated numbers, e.g. 0.4,0.1,0") from None
    for v in values:
        try:
            check_config(dataclasses.replace(config, wall_friction=v), "--wall-frictions")
        except ConfigError:
            raise CliError(f"--wall-frictions {text}: every friction must be 0 or between {WALL_FRICTION_MIN:g} "
                           "and 2 (sim.config's wall_friction)") from None
    return (configured, *sorted(set(values) - {configured}, reverse=True))


def cmd_walls(args: argparse.Namespace) -> int:
    from bench.walls import bench_samples, fit_gain, grid_verdict, simulated_samples, slide_verdict, verdict, wall_grid
    from calibration.fit_walls import WallTurn, wall_turn
    from calibration.recording import read_recording
    from calibration.timing import check_timing
    from calibration.track import track_recording
    from sim.config import ContestConfig
    from sim.envelope import read_envelope

    env = read_envelope(input_file(args.envelope))
    config = contest_config(args.config) if args.config else ContestConfig()
    gains = _gains(args.gains)
    frictions = _frictions(args.wall_frictions, config)
    out = output_file(args.json) if args.json else None
    recs = []
    for path in args.recordings:
        rec = read_recording(recording_dir(path))
        where = rec.path / "recording.json"
        if rec.protocol != "contest":
            raise CliError(f"{where}: field protocol: {rec.protocol!r}: a contest recording is needed (its contest "
                           "is simulated)")
        for n in ("pred", "prey"):
            if n not in rec.robots or not rec.robots[n].genotype:
                raise CliError(f"{where}: field robots.{n}.genotype is missing (the contest is simulated with "
                               "the recorded genomes)")
        with poor_timing_hint():
            check_timing(rec.meta, str(rec.path), args.accept_poor_timing, rec.grab_t)
        recs.append(rec)
    bar = None if args.quiet else Bar("track", unit="recordings")
    tracks = []
    for k, rec in enumerate(recs):
        tracks.append(track_recording(rec))
        if bar is not None:
            bar(k + 1, len(recs))
    bench = wall_turn([s for rec, tr in zip(recs, tracks, strict=True) for s in bench_samples(rec, tr, env)],
                      seed=args.seed)
    bench_slide = wall_turn([s for rec, tr in zip(recs, tracks, strict=True)
                             for s in bench_samples(rec, tr, env, "slide")], seed=args.seed)
    turns: dict[float, dict[float, WallTurn]] = {mu: {} for mu in frictions}
    slides: dict[float, dict[float, WallTurn]] = {mu: {} for mu in frictions}
    k = 0
    for mu in frictions:
        cfg = dataclasses.replace(config, wall_friction=mu)
        for g in gains:
            both = simulated_samples(recs, tracks, env, cfg, g, args.sim_trials, args.seed, kinds=("turn", "slide"))
            turns[mu][g] = wall_turn(both["turn"], seed=args.seed)
            slides[mu][g] = wall_turn(both["slide"], seed=args.seed)
            k += 1
            if not args.quiet:
                r, sl = turns[mu][g].ratio, slides[mu][g].ratio
                print(f"[walls] wall_friction {mu:g}, drive_kv_turn {g:g}: simulated ratio "
                      f"{'-' if r is None else f'{r:.3f}'} over {turns[mu][g].n_wall} stretches at walls, slide "
                      f"{'-' if sl is None else f'{sl:.3f}'} over {slides[mu][g].n_wall} "
                      f"({k}/{len(gains) * len(frictions)})", file=sys.stderr)
    sims = turns[frictions[0]]
    fit = fit_gain(bench, sims)
    configured = config.drive_kv_turn
    line = verdict(fit, tuple(configured) if isinstance(configured, (tuple, list)) else float(configured))
    slide_line = slide_verdict(bench_slide, slides[frictions[0]])
    grid = wall_grid(bench, bench_slide, turns, slides)
    lines = [line, slide_line] + ([grid_verdict(grid)] if len(frictions) > 1 else [])
    doc = {"recordings": [str(r.path) for r in recs], "configured_kv_turn": configured,
           "wall_friction": frictions[0], **fit.to_dict(), "verdict": line,
           "slide": {"bench": bench_slide.to_dict(),
                     "sim": {f"{g:g}": w.to_dict() for g, w in sorted(slides[frictions[0]].items())},
                     "verdict": slide_line},
           "grid": grid}
    if len(frictions) > 1:
        doc["grid_verdict"] = lines[-1]
    if out is not None:
        from sim.files import write_atomic

        write_atomic(out, (json.dumps(doc, indent=1) + "\n").encode())
    for text in lines:
        print(text, file=sys.stderr)
    print(json.dumps(doc))
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    from calibration.protocols import PROTOCOLS

    p = sub.add_parser(
        "track",
        help="track the robots of a recording's video",
        description="ArUco tracking + unicycle Kalman/RTS smoothing of a recording.",
    )
    p.add_argument("recording", metavar="REC_DIR")
    p.add_argument("--out", required=True, metavar="TRACKS.csv")
    p.add_argument("--overlay", metavar="OUT.mp4", help="also write the video annotated")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_track)

    p = sub.add_parser(
        "calibrate",
        help="fit a noise envelope from recordings",
        description="Track recordings and fit motor speeds, latencies, IR response/range, brush errors.",
    )
    p.add_argument("recordings", nargs="+", metavar="REC_DIR")
    p.add_argument("--out", required=True, metavar="ENVELOPE.json")
    p.add_argument("--prior", metavar="FILE", help="envelope for unfitted aspects (default: thesis preset)")
    p.add_argument(
        "--margin",
        type=float,
        default=0.05,
        help="widen each fitted interval by this fraction of its estimate (default 0.05)",
    )
    p.add_argument("--robot", help="fit this robot's data only (default: all robots pooled)")
    p.add_argument("--report", metavar="DIR", help="write report.html with its figures here")
    p.add_argument("--accept-poor-timing", action="store_true", help=ACCEPT_HELP)
    p.add_argument("--allow-prior", action="store_true",
                   help="take an aspect that fails the sanity checks (impossible value, too few samples) from the "
                        "prior, with a note, instead of refusing")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_calibrate)

    p = sub.add_parser(
        "refine", help="recalibrate from all recordings so far for the next round of evolution from a run"
    )
    p.add_argument("run", metavar="RUN_DIR", help="the run evolved with the current envelope")
    p.add_argument("recordings", nargs="+", metavar="REC_DIR", help="every recording so far (scripts and contests)")
    p.add_argument("--out", required=True, metavar="ENVELOPE.json")
    p.add_argument("--margin", type=float, default=0.05)
    p.add_argument("--report", metavar="DIR", help="write the calibration report here")
    p.add_argument("--json", metavar="FILE", help="the envelope's change per aspect, as JSON")
    p.add_argument("--accept-poor-timing", action="store_true", help=ACCEPT_HELP)
    p.add_argument("--allow-prior", action="store_true", help="take aspects that fail the sanity checks from the run's "
                   "envelope instead of refusing")
    p.set_defaults(func=cmd_refine, cmd_label="refine")

    p = sub.add_parser(
        "walls",
        help="fit the simulator's yaw-servo gain at walls from contest recordings",
        description="Measure how much of their wheels' turn the robots keep while pressed against walls, and "
                    "simulate the recorded contests at several drive_kv_turn gains to find the one that keeps as much.",
    )
    p.add_argument("recordings", nargs="+", metavar="REC_DIR", help="contest recordings (robots pred and prey)")
    p.add_argument("--envelope", required=True, metavar="FILE", help="the fitted envelope (speeds and latency)")
    p.add_argument("--config", metavar="FILE|PRESET|RUN_DIR", help="the contest set-up to simulate (default: the "
                   "simulator's defaults); its drive_kv_turn is the one judged")
    p.add_argument("--gains", default="2,4,8,16,40,100", help="drive_kv_turn values to simulate (default: %(default)s)")
    p.add_argument("--wall-frictions", metavar="LIST", help="also simulate at these wall_friction values (e.g. "
                   "0.4,0.1,0), each with every gain, to find the walls that keep both the bench's turn and its slide "
                   "(default: the set-up's friction only)")
    p.add_argument("--sim-trials", type=positive_int, default=3, help="simulated contests per recording and gain")
    p.add_argument("--seed", type=nonneg_int, default=0)
    p.add_argument("--json", metavar="FILE", help="also write the figures here")
    p.add_argument("--accept-poor-timing", action="store_true", help=ACCEPT_HELP)
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_walls)

    p = sub.add_parser(
        "synth-recording",
        help="write a synthetic calibration recording with known truth",
        description="Scripted robots filmed by a synthetic overhead camera (for trying the pipeline).",
    )
    p.add_argument("out", metavar="REC_DIR")
    p.add_argument("--protocol", choices=sorted(PROTOCOLS), default="motor-steps")
    p.add_argument("--reality", metavar="FILE", help="reality profile (envelope JSON; default: thesis-like)")
    p.add_argument("--robots", default="pred", help="comma-separated robot names (default pred)")
    p.add_argument("--size", default="1280x720", help="video size WIDTHxHEIGHT")
    p.add_argument("--seconds", type=positive_float, help="stop after this long (default: the whole protocol)")
    p.add_argument("--seed", type=nonneg_int, default=0)
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_synth)
