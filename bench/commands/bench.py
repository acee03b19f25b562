"""Bench commands: twin (the virtual bench), trial (run and record robots), score (the reality gap)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from bench.commands.common import (
    ACCEPT_HELP,
    contest_config,
    input_file,
    nonneg_float,
    nonneg_int,
    output_dir,
    output_file,
    poor_timing_hint,
    positive_float,
    positive_int,
    recording_dir,
    report_dir,
    size_pair,
)
from bench.errors import CliError


def parse_pose(text: str, what: str) -> tuple[float, float, float]:
    try:
        x, y, yaw = (float(v) for v in text.split(","))
    except ValueError:
        raise CliError(f"{what}: expected x,y,yaw (cm, cm, degrees), got {text!r}") from None
    return x, y, yaw


def _genome_for(name: str, path: str) -> Any:
    from sim.genome.xmlio import read_genome

    g = read_genome(input_file(path))
    want = {"pred": "predator", "prey": "prey"}.get(name)
    if want and g.species != want:
        raise CliError(f"{path}: species is {g.species}, but robot {name} is the {want}")
    return g


def cmd_twin_up(args: argparse.Namespace) -> int:
    from bench.realities import read_reality
    from bench.twin.lens import LensSpec
    from bench.twin.run import run_until_stopped, start_twin
    from calibration.synth import SynthCamera

    reality = read_reality(args.reality)
    genomes: dict[str, Any] = {}
    for spec in args.robot or ["pred", "prey"]:
        name, _, path = spec.partition("=")
        if not name or name in genomes:
            raise CliError(f"--robot: expected distinct NAME[=GENOME.xml], got {spec!r}")
        genomes[name] = _genome_for(name, path) if path else None
    starts = {}
    for spec in args.start or []:
        name, _, pose = spec.partition("=")
        if name not in genomes:
            raise CliError(f"--start: no robot named {name!r}")
        starts[name] = parse_pose(pose, "--start")
    w, h = size_pair(args.arena, "--arena")
    lab_out = output_file(args.lab_out) if args.lab_out else None
    from bench.twin.run import default_starts
    from firmware_cpl.runtime import default_runtime

    poses = default_starts(list(genomes), (w, h))
    poses.update(starts)

    def say(line: str) -> None:
        print(line, flush=True)

    twin = start_twin(
        reality,
        genomes,
        arena_cm=(w, h),
        starts=poses,
        camera=SynthCamera(fps=args.fps, latency_s=args.camera_latency),
        port=args.port,
        seed=args.seed,
        announce=say,
        stamp_frames=args.stamp_frames,
        lens=LensSpec() if args.camera_model == "lens" else None,
        reality_model=args.reality_model,
        board_runtime=args.board_runtime or default_runtime(),
    )
    return run_until_stopped(twin, lab_out, say)


def _robot_arg(spec: str) -> tuple[str, str, str | None]:
    name, eq, rest = spec.partition("=")
    if not name or not eq or not rest:
        raise CliError(f"--robot: expected NAME=PORT_URL[:GENOME.xml], got {spec!r}")
    if rest.endswith(".xml") and ":" in rest:
        port, _, genome = rest.rpartition(":")
        return name, port, genome
    return name, rest, None


def cmd_trial(args: argparse.Namespace) -> int:
    from bench.lab import read_lab
    from bench.progress import Bar
    from bench.trial import TrialRobot, genome_program, run_trial, script_program

    lab = read_lab(input_file(args.lab))
    w, h = size_pair(args.arena, "--arena")
    out = output_dir(args.out, "trial directory")
    if out.exists() and any(out.iterdir()):
        raise CliError(f"{out}: exists and is not an empty directory (--out)")
    if not out.parent.is_dir():
        raise CliError(f"{out}: directory {out.parent} does not exist")
    robots = []
    seen = set()
    for spec in args.robot:
        name, port, gpath = _robot_arg(spec)
        if name in seen:
            raise CliError(f"--robot: {name} given twice")
        seen.add(name)
        genome = _genome_for(name, gpath) if gpath else None
        robots.append(TrialRobot(name, port, genome, Path(gpath) if gpath else None))
    kind, protocol, duration = "contest", "contest", args.duration
    if args.script:
        from calibration.protocols import PROTOCOLS
        from calibration.protocols import duration as sched_len

        schedule = PROTOCOLS[args.script]()
        kind, protocol = "calibration", args.script
        duration = args.duration if args.duration_given else sched_len(schedule) + 0.5
        for r in robots:
            r.program = script_program(schedule, args.script)
    else:
        for r in robots:
            if r.genome is not None:
                r.program = genome_program(r.genome)
    bar = None if args.quiet else Bar("trial", unit="s")
    say = (lambda m: print(m, file=sys.stderr)) if not args.quiet else (lambda m: None)
    res = run_trial(
        robots,
        lab=lab,
        camera=args.camera,
        arena_cm=(w, h),
        duration_s=duration,
        out=out,
        kind=kind,
        protocol=protocol,
        say=say,
        **({} if args.watchdog is None else {"watchdog_s": args.watchdog}),
    )
    if bar:
        bar(1, 1)
    import json

    print(
        json.dumps(
            {
                "recording": str(out),
                "frames": res.frames,
                "telemetry": res.telemetry,
                "complete": res.ok,
                "notes": res.notes,
                "timing_problems": res.warnings or [],
            }
        )
    )
    if not res.ok:
        raise CliError(
            f"{out}: trial ended early: {res.notes[-1] if res.notes else 'unknown error'} "
            "(the recording holds what was captured)"
        )
    return 0


def cmd_score(args: argparse.Namespace) -> int:
    import json

    from bench.score import score_recording
    from sim.envelope import read_envelope

    env = read_envelope(input_file(args.envelope)) if args.envelope else None
    config = contest_config(args.config) if args.config else None
    report_dir(args.report)
    rec = recording_dir(args.recording)
    with poor_timing_hint():
        s = score_recording(rec, envelope=env, sim_trials=args.sim_trials, seed=args.seed,
                            catch_shape=args.catch_shape, accept_poor_timing=args.accept_poor_timing,
                            config=config)
    if args.report:
        from bench.score_report import write_score_report

        print(f"report: {write_score_report(s, args.report)}", file=sys.stderr)
    status = s.summary["real"]["status"]
    if status != "complete":
        span = s.summary["real"]["seconds"]
        print(f"{rec}: note: the trial ended early (status {status}); scored over the {span:.1f} s it recorded",
              file=sys.stderr)
    sm = {k: v for k, v in s.summary.items() if k != "divergence_curve_cm"}
    print(json.dumps(sm))
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    from bench.twin import CAMERA_LATENCY_S
    from calibration.protocols import PROTOCOLS

    sc = sub.add_parser("score", help="score a contest recording against simulated contests (the reality gap)")
    sc.add_argument("recording", metavar="REC_DIR")
    sc.add_argument("--envelope", metavar="FILE", help="envelope for the simulated contests (default: thesis preset)")
    sc.add_argument("--config", metavar="FILE|PRESET|RUN_DIR",
                    help="the simulator's contest set-up: an experiment file's [contest] table, a preset, or the "
                         "configuration an evolution run was run with (default: the simulator's defaults)")
    sc.add_argument("--sim-trials", type=positive_int, default=10)
    sc.add_argument("--seed", type=nonneg_int, default=0)
    sc.add_argument("--report", metavar="DIR")
    sc.add_argument("--catch", choices=("sim", "outline"), default="sim", dest="catch_shape",
                    help="what must touch for a catch: the simulator's collision solids (default) or the outlines")
    sc.add_argument("--accept-poor-timing", action="store_true", help=ACCEPT_HELP)
    sc.set_defaults(func=cmd_score)

    t = sub.add_parser(
        "trial",
        help="run robots (or the twin) and record camera + telemetry",
        description="Upload, start telemetry and camera, run, stop, and write a recording.",
    )
    t.add_argument("--robot", action="append", required=True, metavar="NAME=PORT_URL[:GENOME.xml]")
    t.add_argument("--camera", required=True, metavar="SOURCE", help="OpenCV device index, video URL or file")
    t.add_argument("--arena", default="325,280", metavar="W,H", help="inner arena size in cm")
    t.add_argument("--duration", type=positive_float, default=None, help="seconds (default 60; a script's length)")
    t.add_argument("--lab", required=True, metavar="LAB.toml")
    t.add_argument("--script", choices=sorted(PROTOCOLS), help="run a calibration script instead of the genomes")
    t.add_argument("--out", required=True, metavar="REC_DIR")
    t.add_argument("--watchdog", type=nonneg_float, default=None, metavar="SECONDS",
                   help="boards stop their programs after this long without a host line, e.g. when the host "
                        "dies (default 2; 0: off)")
    t.add_argument("--quiet", action="store_true")
    t.set_defaults(func=_trial_entry, cmd_label="trial")

    p = sub.add_parser("twin", help="the virtual bench: a reality twin with board emulators and a camera")
    tsub = p.add_subparsers(dest="twin_command", metavar="SUBCOMMAND")
    tsub.required = True
    up = tsub.add_parser("up", help="start the reality twin; prints ports, camera URL and lab.toml; runs until stopped")
    up.add_argument("--reality", default="thesis-like", help="thesis-like, benign, or a reality profile file")
    up.add_argument(
        "--robot",
        action="append",
        metavar="NAME[=GENOME.xml]",
        help="a robot (repeat; default pred and prey with bare chassis)",
    )
    up.add_argument("--start", action="append", metavar="NAME=x,y,yaw", help="start pose (cm, cm, degrees)")
    up.add_argument("--arena", default="325,280", metavar="W,H")
    up.add_argument("--fps", type=positive_float, default=30.0)
    up.add_argument("--camera-latency", type=nonneg_float, default=CAMERA_LATENCY_S, metavar="SECONDS",
                    help=f"the camera's pipeline latency, exposure to publish (default {CAMERA_LATENCY_S:g}; "
                         "the lab.toml it writes states it)")
    up.add_argument("--port", type=nonneg_int, default=0, help="HTTP port of the camera (default: any free one)")
    up.add_argument("--lab-out", metavar="LAB.toml", help="write the lab configuration here")
    up.add_argument("--camera-model", choices=("synth", "lens"), default="synth",
                    help="synth: the synthetic renderer (pinhole, no distortion); lens: an independent camera with "
                         "lens distortion, exposure blur and uneven light (bench/twin/lens.py)")
    up.add_argument("--board-runtime", choices=("emulator", "micropython", "cpython"), default=None,
                    help="the twin's boards: the board firmware a user flashes, fed each robot's readings, on the "
                    "MicroPython unix port (the default where it is installed) or on CPython (the default "
                    "elsewhere); or the Python emulator")
    up.add_argument("--reality-model", choices=("engine", "independent"), default="engine",
                    help="engine: robots move in the simulator's MuJoCo model and sense by its beams; independent: "
                         "a world sharing no code with the simulator or the fits (bench/twin/independent.py)")
    up.add_argument("--stamp-frames", action="store_true",
                    help="draw each frame's counter into its top-left corner (for timing benchmarks)")
    up.add_argument("--seed", type=nonneg_int, default=0)
    up.set_defaults(func=cmd_twin_up, cmd_label="twin up")


def _trial_entry(args: argparse.Namespace) -> int:
    args.duration_given = args.duration is not None
    if args.duration is None:
        args.duration = 60.0
    return cmd_trial(args)
