"""Simulator commands: contest (one predator-prey contest), mjcf (write a MuJoCo model), view."""

from __future__ import annotations

import argparse
import json
import os
from typing import TYPE_CHECKING

from bench.commands.common import input_file, nonneg_int, output_file, positive_int
from bench.errors import CliError

if TYPE_CHECKING:
    from sim.config import ContestConfig
    from sim.envelope import Envelope
    from sim.genome.model import Genome


def _genome(path: str, species: str) -> Genome:
    from sim.genome.xmlio import read_genome

    g = read_genome(input_file(path))
    if g.species != species:
        raise CliError(f"{path}: species is {g.species}, expected {species}")
    return g


def _config(args: argparse.Namespace) -> ContestConfig:
    import dataclasses

    from sim.config import ContestConfig, read_config

    cfg = read_config(input_file(args.config)) if args.config else ContestConfig()
    changes = {}
    if args.steps is not None:
        changes["steps"] = args.steps
    if args.semantics is not None:
        changes["semantics"] = args.semantics
    return dataclasses.replace(cfg, **changes) if changes else cfg


def _envelopes(args: argparse.Namespace) -> tuple[Envelope, Envelope]:
    from sim.envelope import read_envelope, thesis_preset

    both = read_envelope(input_file(args.envelope)) if args.envelope else thesis_preset()
    prey = read_envelope(input_file(args.prey_envelope)) if args.prey_envelope else both
    return both, prey


def cmd_contest(args: argparse.Namespace) -> int:
    pred, prey = _genome(args.pred, "predator"), _genome(args.prey, "prey")
    cfg = _config(args)
    envs = _envelopes(args)
    video = output_file(args.video) if args.video else None
    traj = output_file(args.trajectory) if args.trajectory else None
    from sim.phenotype import phenotype
    from sim.world.engine import run_contest

    result = run_contest(pred, prey, cfg, envs, args.seed)
    if traj is not None:
        result.write_trajectory(str(traj))
    if video is not None:
        from sim.world.render import RenderError, render_contest

        try:
            render_contest(result, (phenotype(pred), phenotype(prey)), cfg, video)
        except RenderError as exc:
            raise CliError(str(exc)) from None
    if args.json:
        print(json.dumps(result.summary()))
    else:
        s = result.summary()
        outcome = f"caught at {s['catch_time_s']:.2f} s" if result.caught else "not caught"
        print(f"contest seed {args.seed}: {outcome} after {result.steps} steps "
              f"(arena {s['arena_cm'][0]:.0f} x {s['arena_cm'][1]:.0f} cm)")
        print(f"  fitness: predator {result.fitness.predator:g}, prey {result.fitness.prey:g}")
        print(f"  predator: stalking {result.fitness.stalking_seconds} s, moving "
              f"{result.fitness.predator_moving_seconds} s; prey: avoiding {result.fitness.avoiding_seconds} s, "
              f"moving {result.fitness.prey_moving_seconds} s")
        if traj is not None:
            print(f"  wrote {traj}")
        if video is not None:
            print(f"  wrote {video}")
    return 0


def cmd_mjcf(args: argparse.Namespace) -> int:
    from sim.config import ContestConfig
    from sim.genome.xmlio import read_genome
    from sim.phenotype import phenotype
    from sim.world.mjcf import robot_xml

    g = read_genome(input_file(args.genome))
    out = output_file(args.out)
    from sim.files import write_atomic
    from sim.world.mjcf import compiles

    text = robot_xml(phenotype(g), ContestConfig(), "pred" if g.species == "predator" else "prey")
    problem = compiles(text)
    if problem:  # a model we cannot compile must not be written
        raise CliError(f"{args.genome}: the generated model does not compile: {problem}")
    write_atomic(out, text.encode("utf-8"))
    print(f"wrote {out} (open it with: python -m mujoco.viewer --mjcf={out})")
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise CliError("no display (DISPLAY is not set); use 'gapbench contest ... --video OUT.mp4' instead")
    import numpy as np

    from sim.contest import draw_arena, draw_start_poses, robot_radius_cm
    from sim.phenotype import phenotype
    from sim.world.viewer import view_start

    pred, prey = _genome(args.pred, "predator"), _genome(args.prey, "prey")
    cfg = _config(args)
    ph = (phenotype(pred), phenotype(prey))
    rng = np.random.default_rng(args.seed)
    arena = draw_arena(cfg, rng)
    start = draw_start_poses(arena, (robot_radius_cm(ph[0]), robot_radius_cm(ph[1])), cfg.start_clearance_cm, rng)
    view_start(arena, ph, start, cfg)
    return 0


def _contest_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="FILE.toml", help="experiment file with a [contest] table")
    p.add_argument("--seed", type=nonneg_int, default=0, help="contest seed (default 0)")
    p.add_argument("--steps", type=positive_int, help="control steps (default 600)")
    p.add_argument("--semantics", choices=("cpl", "float"), help="controller arithmetic (default cpl)")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("contest", help="run one predator-prey contest in the simulator")
    p.add_argument("pred", metavar="PRED.xml")
    p.add_argument("prey", metavar="PREY.xml")
    p.add_argument("--envelope", metavar="FILE", help="noise envelope (default: the thesis preset)")
    p.add_argument("--prey-envelope", metavar="FILE", help="a separate envelope for the prey robot")
    _contest_options(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--video", metavar="OUT.mp4", help="render a top-down replay")
    p.add_argument("--trajectory", metavar="OUT.csv", help="write t_s,robot,x_cm,y_cm,yaw_deg per control step")
    p.set_defaults(func=cmd_contest, cmd_label="contest")
    p = sub.add_parser("mjcf", help="write a genome's robot as a MuJoCo model")
    p.add_argument("genome", metavar="GENOME.xml")
    p.add_argument("--out", required=True, metavar="MODEL.xml")
    p.set_defaults(func=cmd_mjcf, cmd_label="mjcf")
    p = sub.add_parser("view", help="open a contest's start in MuJoCo's interactive viewer (needs a display)")
    p.add_argument("pred", metavar="PRED.xml")
    p.add_argument("prey", metavar="PREY.xml")
    _contest_options(p)
    p.set_defaults(func=cmd_view, cmd_label="view")
