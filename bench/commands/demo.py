"""`gapbench demo`: the main job on the virtual bench, end to end."""

from __future__ import annotations

import argparse

from bench.commands.common import nonneg_int, output_dir, positive_int


def cmd_demo(args: argparse.Namespace) -> int:
    from bench.demo import run_demo
    from bench.errors import CliError
    from sim.config import ConfigError, ContestConfig

    kv = args.kv_turn
    if kv is not None:
        try:
            ContestConfig(drive_kv_turn=(kv[0], kv[1]))  # the config's own rule for a range
        except ConfigError:
            raise CliError(f"--kv-turn {kv[0]:g} {kv[1]:g}: needs 0 < LOW <= HIGH (N m per rad/s)") from None
    overrides = {"population": args.population, "generations": args.generations, "trials": args.trials,
                 "sim_trials": args.sim_trials, "workers": args.workers, "camera_model": args.camera_model,
                 "reality_model": args.reality_model, "rounds": args.rounds,
                 "kv_turn": None if kv is None else [float(kv[0]), float(kv[1])]}
    out = output_dir(args.out, "demo directory")
    return run_demo(out=out, seed=args.seed, quick=args.quick, reality=args.reality, overrides=overrides,
                    resume=args.resume)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="run the main job end to end and write a report")
    p.add_argument("--out", default="demo-output", metavar="DIR", help="output directory (default demo-output)")
    p.add_argument("--seed", type=nonneg_int, help="the run's seed (default 2005)")
    p.add_argument("--quick", action="store_true", help="a shorter run (about 3 minutes)")
    p.add_argument(
        "--reality",
        metavar="NAME|FILE",
        help="the twin's reality profile: thesis-like (default), benign or a file",
    )
    p.add_argument("--generations", type=positive_int, help="generations per evolution run (full: 120, quick: 15)")
    p.add_argument("--population", type=positive_int, help="individuals per species (full: 20, quick: 10)")
    p.add_argument("--trials", type=positive_int, help="contest trials on the bench per controller set (full: 2)")
    p.add_argument("--sim-trials", type=positive_int, help="simulated contests per bench trial (full: 10)")
    p.add_argument("--workers", type=positive_int, help="evolution worker processes (full: 2)")
    p.add_argument("--rounds", type=positive_int, help="refinement rounds (default 1): each recalibrates from every "
                   "recording so far and evolves on from the last population (docs/reality-gap.md)")
    p.add_argument("--camera-model", choices=("synth", "lens"), default=None,
                   help="the twin's camera: synth (default) or lens (distortion, blur, uneven light)")
    p.add_argument("--reality-model", choices=("engine", "independent"), default=None,
                   help="the twin's world: engine (default: the simulator's MuJoCo model) or independent (its own "
                        "motors, IR and brushes, sharing no code with the simulator or the fits)")
    p.add_argument("--kv-turn", type=float, nargs=2, metavar=("LOW", "HIGH"),
                   help="the simulator's yaw-servo gain, drawn log-uniformly per contest from [LOW, HIGH] "
                        "(default: 4 in every contest): how robots pressed against walls turn "
                        "(docs/simulator.md)")
    p.add_argument("--resume", action="store_true",
                   help="go on with the stopped run in --out, with the options it was started with: keeps its "
                        "recorded trials, continues its evolution runs")
    p.set_defaults(func=cmd_demo)
