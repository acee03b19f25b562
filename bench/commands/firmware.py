"""Firmware commands: bundle (the files a board holds) and install (copy them onto a board)."""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from bench.commands.common import output_dir


def cmd_bundle(args: argparse.Namespace) -> int:
    from firmware_cpl.bundle import bundle

    out = output_dir(args.out, "bundle directory")
    files = bundle(args.board, out, precompile=not args.source)
    print(f"{out}: {len(files)} files for {args.board} ({', '.join(f.name for f in files)})")
    return 0


def cmd_install(args: argparse.Namespace) -> int:
    from firmware_cpl.bundle import install

    with tempfile.TemporaryDirectory(prefix="gapbench-bundle-") as d:
        copied = install(args.board, args.port, Path(d))
    print(f"{args.port}: installed the {args.board} firmware ({len(copied)} files); it runs at the next boot")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    fw = sub.add_parser("firmware", help="bundle the board firmware or install it onto a board")
    fsub = fw.add_subparsers(dest="firmware_command", metavar="COMMAND", parser_class=type(fw))
    fsub.required = True
    b = fsub.add_parser("bundle", help="write the files a board holds (MicroPython modules precompiled)")
    b.add_argument("--board", required=True, choices=("rp2040", "esp32", "ev3dev"))
    b.add_argument("--out", required=True, metavar="DIR")
    b.add_argument("--source", action="store_true", help="copy the .py sources instead of precompiling with mpy-cross")
    b.set_defaults(func=cmd_bundle, cmd_label="firmware bundle")
    i = fsub.add_parser("install", help="copy the firmware onto a board: mpremote for rp2040/esp32, files for ev3dev")
    i.add_argument("port", metavar="PORT_OR_DEST", help="serial port (/dev/ttyACM0) or, for ev3dev, a directory "
                   "or user@host:path")
    i.add_argument("--board", required=True, choices=("rp2040", "esp32", "ev3dev"))
    i.set_defaults(func=cmd_install, cmd_label="firmware install")
