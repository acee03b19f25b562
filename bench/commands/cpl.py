"""CPL commands: compile a genome, check a program, run one loop iteration."""

from __future__ import annotations

import argparse

from bench.commands.common import input_file, int_in, output_file, positive_float
from bench.errors import CliError
from firmware_cpl.errors import CplError
from sim.controller import IR_MAPPINGS
from sim.files import write_atomic


def _read_text(path: str) -> str:
    p = input_file(path)
    try:
        return p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise CliError(f"{p}: not UTF-8 text (byte {exc.start})") from None


int_bits = int_in(8, 64)


def cmd_compile(args: argparse.Namespace) -> int:
    from firmware_cpl.compiler import CompileOptions, compile_genome
    from sim.genome import read_genome

    genome = read_genome(input_file(args.file))
    out = output_file(args.out)
    opts = CompileOptions(int_bits=args.int_bits, tick_ms=args.tick_ms, period_s=args.period_s, ir=args.ir)
    try:
        text = compile_genome(genome, opts, source=args.file)
    except CplError as exc:
        raise CliError(f"{args.file}: {exc}") from None
    write_atomic(out, text.encode("utf-8"))
    print(f"wrote {out} ({len(text.encode())} bytes, {opts.int_bits}-bit, pause {opts.pause_ticks} ticks "
          f"of {opts.tick_ms:g} ms, IR {opts.ir})")
    return 0


def cmd_check(args: argparse.Namespace) -> int:
    from firmware_cpl.interpreter import check_program

    text = _read_text(args.program)
    try:
        prog = check_program(text, int_bits=args.int_bits)
    except CplError as exc:
        raise CliError(str(exc.with_source(args.program))) from None
    print(f"{args.program}: ok (team {prog.team}, {len(prog.locals)} variables, {len(prog.facts)} constants)")
    return 0


def _ints(text: str, n: int, lo: int, hi: int, what: str) -> tuple[int, ...]:
    parts = text.split(",")
    if len(parts) != n:
        raise CliError(f"--{what} needs {n} comma-separated values, got {text!r}")
    try:
        vals = tuple(int(p) for p in parts)
    except ValueError:
        raise CliError(f"--{what}: not integers: {text!r}") from None
    for v in vals:
        if not lo <= v <= hi:
            raise CliError(f"--{what}: value {v} outside {lo}..{hi}")
    return vals


def cmd_run(args: argparse.Namespace) -> int:
    from firmware_cpl.devices import StaticDevices
    from firmware_cpl.interpreter import Machine
    from firmware_cpl.syntax import parse

    ir = _ints(args.ir, 4, 0, 255, "ir")
    brush = _ints(args.brush, 4, 0, 1, "brush")
    hall = _ints(str(args.hall), 1, 0, 1, "hall")[0]
    text = _read_text(args.program)
    devices = StaticDevices(ir, brush, hall)
    try:
        machine = Machine(parse(text), devices, int_bits=args.int_bits)
        ticks = machine.run_until_pause()
    except CplError as exc:
        raise CliError(str(exc.with_source(args.program))) from None
    left, right = devices.motors
    print(f"left={left} right={right}")
    if args.verbose:
        print(f"pause={ticks} ticks" if ticks is not None else "program ended without a pause")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("compile", help="translate a genome's controller to a CPL program")
    p.add_argument("file", metavar="FILE", help="genotype or phenotype XML")
    p.add_argument("--out", required=True, metavar="PROGRAM.cpl")
    p.add_argument("--int-bits", type=int_bits, default=32, help="board integer width (default 32)")
    p.add_argument("--tick-ms", type=positive_float, default=10.0, help="board tick in ms (default 10)")
    p.add_argument("--period-s", type=positive_float, default=0.1, help="control period in s (default 0.1)")
    p.add_argument("--ir", choices=IR_MAPPINGS, default="linear", help="IR input mapping (default linear)")
    p.set_defaults(func=cmd_compile)

    cpl = sub.add_parser("cpl", help="check or run CPL programs")
    csub = cpl.add_subparsers(dest="cpl_command", metavar="COMMAND", parser_class=type(cpl))
    csub.required = True
    p = csub.add_parser("check", help="parse and check a program; errors with line:col")
    p.add_argument("program", metavar="PROGRAM.cpl")
    p.add_argument("--int-bits", type=int_bits, default=32)
    p.set_defaults(func=cmd_check, cmd_label="cpl check")
    p = csub.add_parser("run", help="run one loop iteration with given raw readings")
    p.add_argument("program", metavar="PROGRAM.cpl")
    p.add_argument("--ir", default="0,0,0,0", help="raw IR1..IR4, 0..255 (default 0,0,0,0)")
    p.add_argument("--brush", default="0,0,0,0", help="Brush1..Brush4, 0/1 (default 0,0,0,0)")
    p.add_argument("--hall", default="0", help="Hall, 0/1 (default 0)")
    p.add_argument("--int-bits", type=int_bits, default=32)
    p.add_argument("-v", "--verbose", action="store_true", help="also print the pause")
    p.set_defaults(func=cmd_run, cmd_label="cpl run")
