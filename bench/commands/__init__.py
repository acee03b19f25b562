"""Sub-command modules; each has `register(subparsers)`."""

from __future__ import annotations

import argparse
import importlib

MODULES = ("genome", "cpl", "sim", "contest", "evolve", "board", "firmware", "calibrate", "bench", "camera", "gap",
           "demo")


def register_all(sub: argparse._SubParsersAction) -> None:
    """Register every available command module's sub-commands."""
    for name in MODULES:
        try:
            mod = importlib.import_module(f"bench.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"bench.commands.{name}":
                continue
            raise
        mod.register(sub)
