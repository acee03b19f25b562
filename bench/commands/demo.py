"""`gapbench demo`: the main job on the virtual bench, end to end."""

from __future__ import annotations

import argparse
from pathlib import Path

from bench.commands.common import nonneg_int


def cmd_demo(args: argparse.Namespace) -> int:
    from bench.demo import run_demo

    return run_demo(out=Path(args.out), seed=args.seed, quick=args.quick, reality=args.reality)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="run the main job end to end and write a report")
    p.add_argument("--out", default="demo-output", metavar="DIR", help="output directory (default demo-output)")
    p.add_argument("--seed", type=nonneg_int, default=2005)
    p.add_argument("--quick", action="store_true", help="a shorter run (about 3 minutes)")
    p.add_argument("--reality", default="thesis-like", metavar="NAME|FILE",
                   help="the twin's reality profile: thesis-like (default), benign or a file")
    p.set_defaults(func=cmd_demo)
