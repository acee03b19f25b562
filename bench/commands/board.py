"""Board link commands: board serve (emulator), board monitor, upload, run, stop."""

from __future__ import annotations

import argparse
import contextlib
import sys
import time
from typing import Any

from bench.commands.common import input_file, int_in, nonneg_float, output_file, positive_float, positive_int
from bench.errors import CliError


def cmd_serve(args: argparse.Namespace) -> int:
    from firmware_cpl.board import Board, ScriptedSensors, StaticSensors
    from firmware_cpl.emulator import parse_faults, serve_pty, serve_tcp
    from firmware_cpl.errors import BoardError

    try:
        faults = parse_faults(args.faults)
    except BoardError as exc:  # the library names the spec's field; the flag is the CLI's
        raise CliError(f"--{exc}") from None
    from firmware_cpl.runtime import ProcessBoard, default_runtime

    runtime = args.runtime or default_runtime()
    board: Any
    if runtime == "emulator":
        sensors = ScriptedSensors(input_file(args.sensors)) if args.sensors else StaticSensors()
        board = Board(board_id=args.board_id, int_bits=args.int_bits, tick_ms=args.tick_ms, sensors=sensors,
                      step_cost_ms=args.step_cost_ms)
    else:
        cost = ("--step-cost-ms", f"{args.step_cost_ms:g}") if args.step_cost_ms else ()
        board = ProcessBoard(runtime, board_id=args.board_id, int_bits=args.int_bits, tick_ms=args.tick_ms,
                             sensors=input_file(args.sensors) if args.sensors else None, heap=args.heap,
                             extra_args=cost)
    import signal

    def stopped(signum: int, frame: object) -> None:
        raise SystemExit(128 + signum)  # as the signal would end it, but through the cleanup below

    signal.signal(signal.SIGTERM, stopped)
    try:
        if args.tcp:
            host, _, port = args.tcp.rpartition(":")
            try:
                port_no = int(port)
            except ValueError:
                raise CliError(f"--tcp {args.tcp}: expected HOST:PORT") from None
            if not 0 <= port_no <= 65535:
                raise CliError(f"--tcp {args.tcp}: port {port_no} is not in 0..65535")
            serve_tcp(board, host or "127.0.0.1", port_no, faults, args.seed, baud=args.baud)
        else:
            serve_pty(board, faults, args.seed, baud=args.baud)
    except OSError as exc:
        raise CliError(f"cannot serve: {exc.strerror or exc}") from None
    finally:
        if hasattr(board, "close"):  # a firmware process: stop it and remove its own flash
            board.close()
    return 0


def _link(args: argparse.Namespace, **kw):  # noqa: ANN003, ANN202 - BoardLink
    from firmware_cpl.host import BoardLink

    return BoardLink(args.port, baud=args.baud, timeout=args.timeout, retries=args.retries, **kw)


def cmd_upload(args: argparse.Namespace) -> int:
    program = input_file(args.program).read_bytes()
    with _link(args) as link:
        res = link.upload(program)
    reopened = f", port reopened {res.reopened} times" if res.reopened else ""
    print(f"uploaded {args.program} ({res.nbytes} bytes) to {args.port}: stored CRC-32 {res.crc32:08X} confirmed "
          f"in {res.seconds:.2f} s ({res.retries} retries{reopened})")
    return 0


def cmd_selftest(args: argparse.Namespace) -> int:
    from firmware_cpl import protocol as p

    with _link(args) as link:
        ans = link.request(p.SelfTest(), "SELFTEST", extension=True)
    if isinstance(ans, p.Err):
        why = "the board's firmware has no self-test" if ans.code == "REQUEST" else f"ERR {ans.code} {ans.detail}"
        raise CliError(f"{args.port}: {why}".rstrip())
    fields = dict(f.split("=", 1) for f in ans.fields if "=" in f)
    print(f"{args.port}: IR ranges {fields.get('ir')}, brushes {fields.get('brush')}, left wheel "
          f"{fields.get('left')}, right wheel {fields.get('right')}")
    return 0 if fields.get("left") == fields.get("right") == "moved" else 1


def cmd_run(args: argparse.Namespace) -> int:
    from firmware_cpl import protocol as p

    with _link(args) as link:
        link.ok(p.Run(), "RUN")
    print(f"{args.port}: running")
    return 0


def cmd_stop(args: argparse.Namespace) -> int:
    from firmware_cpl import protocol as p

    with _link(args) as link:
        link.ok(p.Stop(), "STOP")
    print(f"{args.port}: stopped")
    return 0


def cmd_monitor(args: argparse.Namespace) -> int:
    import csv

    from firmware_cpl import protocol as p

    out = output_file(args.out) if args.out else None
    writer = None
    fh = None
    if out is not None:
        fh = out.open("w", newline="")
        writer = csv.writer(fh)
        writer.writerow(["t", "robot", "board_ms", "seq", "ir1", "ir2", "ir3", "ir4", "b1", "b2", "b3", "b4",
                         "hall", "motor_left", "motor_right"])
    state: dict[str, int] = {"last": -1, "lost": 0, "lines": 0}
    t_end = time.monotonic() + args.duration if args.duration else None

    def show(line: p.BoardLine) -> None:
        if isinstance(line, p.ProgramError):
            print(f"\nprogram error at {line.board_ms} ms: {line.message}", file=sys.stderr)
            return
        if not isinstance(line, p.TelemetryLine):
            return
        if state["last"] >= 0 and line.seq > state["last"] + 1:
            state["lost"] += line.seq - state["last"] - 1
        state["last"] = line.seq
        state["lines"] += 1
        if writer is not None:
            writer.writerow([f"{time.monotonic():.6f}", args.robot, line.board_ms, line.seq, *line.ir, *line.brush,
                             line.hall, line.motor_left, line.motor_right])
        bars = " ".join(f"IR{i + 1} {'#' * (v * 10 // 256):<10}" for i, v in enumerate(line.ir))
        text = (f"\r{line.board_ms / 1000:8.2f} s  {bars}  brush {''.join(map(str, line.brush))} hall {line.hall}  "
                f"L {line.motor_left:<11} R {line.motor_right:<11} lost {state['lost']}")
        sys.stdout.write(text)
        sys.stdout.flush()

    from firmware_cpl.host import LinkDropped

    with _link(args, on_line=show) as link:
        link.ok(p.Telemetry(args.period_ms), "TELEMETRY")
        try:
            while t_end is None or time.monotonic() < t_end:
                try:
                    line = link.read_line(time.monotonic() + 0.5)
                except LinkDropped:  # reopened: a reset board has telemetry off again
                    print(f"\n{args.port}: the port dropped; reopened", file=sys.stderr)
                    link.ok(p.Telemetry(args.period_ms), "TELEMETRY")
                    continue
                if line is not None:
                    show(line)
        except KeyboardInterrupt:
            pass
        finally:
            with contextlib.suppress(Exception):  # best effort on the way out
                link.ok(p.Telemetry(None), "TELEMETRY")
            if fh is not None:
                fh.close()
    print(f"\n{state['lines']} telemetry lines, {state['lost']} lost" + (f"; wrote {out}" if out else ""))
    return 0


def _port_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("port", metavar="PORT_URL", help="/dev/ttyUSB0, a pty path or socket://host:port")
    p.add_argument("--baud", type=positive_int, default=115200)
    p.add_argument("--timeout", type=positive_float, default=1.0, help="seconds per answer")
    p.add_argument("--retries", type=int_in(0, 100), default=5)


def register(sub: argparse._SubParsersAction) -> None:
    board = sub.add_parser("board", help="the board emulator and the telemetry monitor")
    bsub = board.add_subparsers(dest="board_command", metavar="COMMAND", parser_class=type(board))
    bsub.required = True
    p = bsub.add_parser("serve", help="run a board emulator on a pseudo-terminal (default) or a TCP port")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--pty", action="store_true", help="serve on a new pseudo-terminal (prints its path)")
    g.add_argument("--tcp", metavar="HOST:PORT", help="serve on a TCP port (prints socket://HOST:PORT)")
    p.add_argument("--board-id", default="emu-1")
    p.add_argument("--int-bits", type=int_in(8, 64), default=32)
    p.add_argument("--tick-ms", type=positive_int, default=10)
    p.add_argument("--runtime", choices=("micropython", "cpython", "emulator"), default=None,
                   help="the board: the firmware (firmware_cpl/firmware) on the MicroPython unix port "
                   "(the default where it is installed) or on CPython, or the Python emulator")
    p.add_argument("--heap", metavar="SIZE", help="MicroPython heap for the firmware, e.g. 64k (default: its own)")
    p.add_argument("--step-cost-ms", type=nonneg_float, default=0.0, metavar="MS",
                   help="compute time of one program step: its motor words act this late and the next "
                   "step starts this much later (a slow board; default 0)")
    p.add_argument("--sensors", metavar="FILE.csv", help="scripted readings t_ms,ir1..ir4,b1..b4,hall")
    p.add_argument("--faults", metavar="SPEC",
                   help="e.g. corrupt=0.01,drop=0.05,latency=0.02,disconnect=4000,reset=0.01")
    p.add_argument("--seed", type=int_in(0), default=0, help="seed of the fault draws")
    p.add_argument("--baud", type=positive_int, help="pace the line like a serial link at this speed (8N1)")
    p.set_defaults(func=cmd_serve, cmd_label="board serve")
    p = bsub.add_parser("monitor", help="live telemetry; --out writes telemetry.csv columns")
    _port_options(p)
    p.add_argument("--out", metavar="telemetry.csv")
    p.add_argument("--robot", default="pred", help="robot name in the CSV (default pred)")
    p.add_argument("--period-ms", type=positive_int, default=100)
    p.add_argument("--duration", type=positive_float, help="stop after this many seconds")
    p.set_defaults(func=cmd_monitor, cmd_label="board monitor")
    p = bsub.add_parser("selftest", help="ask an idle board to read its sensors and run each wheel (the robot moves)")
    _port_options(p)
    p.set_defaults(func=cmd_selftest, cmd_label="board selftest", timeout=5.0, retries=1)
    p = sub.add_parser("upload", help="upload a CPL program and confirm the board stored it")
    _port_options(p)
    p.add_argument("program", metavar="PROGRAM.cpl")
    p.set_defaults(func=cmd_upload, cmd_label="upload")
    p = sub.add_parser("run", help="start the board's stored program")
    _port_options(p)
    p.set_defaults(func=cmd_run, cmd_label="run")
    p = sub.add_parser("stop", help="stop the board's program (motors stop)")
    _port_options(p)
    p.set_defaults(func=cmd_stop, cmd_label="stop")
