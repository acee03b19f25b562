"""Lab setup commands: the calibration board, camera intrinsics, printed markers, camera latency,
and the live lab check."""

from __future__ import annotations

import argparse
from pathlib import Path

from bench.commands.common import int_in, output_file, positive_float
from bench.errors import CliError
from sim.files import write_atomic


def _spec(args: argparse.Namespace):  # -> BoardSpec
    from bench.printables import BoardSpec, parse_squares

    spec = BoardSpec(squares=parse_squares(args.squares), square_mm=args.square_mm, marker_mm=args.marker_mm,
                     dictionary=args.dictionary)
    spec.check()
    return spec


def cmd_board(args: argparse.Namespace) -> int:
    from bench.printables import board_pdf

    out = output_file(args.out)
    data, paper = board_pdf(_spec(args))
    write_atomic(out, data)
    w, h = _spec(args).size_mm
    print(f"{out}: ChArUco board {w:g} x {h:g} mm on {paper}; print at 100 % and check the scale bar")
    return 0


def cmd_calibrate(args: argparse.Namespace) -> int:
    from bench.camcal import calibrate_source, camera_toml
    from bench.lab import read_lab, update_camera

    if args.out is None and args.lab is None:
        raise CliError("give --out CAMERA.toml, --lab LAB.toml, or both")
    out = output_file(args.out) if args.out else None
    lab_path = Path(args.lab) if args.lab else None
    if lab_path is not None:
        read_lab(lab_path)  # refuse a broken lab file before the work
    cam = calibrate_source(args.source, _spec(args), max_frames=args.max_frames)
    text = camera_toml(cam)
    if out is not None:
        write_atomic(out, text.encode())
    if lab_path is not None:
        update_camera(lab_path, {ln.split(" = ", 1)[0]: ln.split(" = ", 1)[1].split("  #")[0]
                                 for ln in text.splitlines()[1:]})
    K = cam["K"]
    print(f"{out or lab_path}: fx {K[0][0]:.1f} fy {K[1][1]:.1f} cx {K[0][2]:.1f} cy {K[1][2]:.1f} px, "
          f"k1 {cam['dist'][0]:+.4f}, rms {cam['rms_px']:.3f} px over {cam['views']} views "
          f"({cam['views_dropped']} dropped), coverage {cam['coverage']:.0%}")
    return 0


def cmd_markers(args: argparse.Namespace) -> int:
    from bench.lab import read_lab
    from bench.printables import markers_pdf

    out = output_file(args.out)
    lab = read_lab(args.lab)
    data, pages = markers_pdf(lab, args.paper, args.lab)
    write_atomic(out, data)
    n = len(lab.arena_markers) + len(lab.robots)
    print(f"{out}: {n} markers on {pages} {args.paper} pages (the last is the arena layout); print at 100 %")
    return 0


def cmd_latency(args: argparse.Namespace) -> int:
    import json

    from bench.lab import read_lab, update_camera
    from bench.latency import measure

    lab_path = Path(args.lab)
    read_lab(lab_path)  # a broken lab file is refused before the robot moves
    out = output_file(args.json) if args.json else None
    say = (lambda _m: None) if args.quiet else print
    plot_out = output_file(args.plot) if args.plot else None
    res, series = measure(args.camera, args.port, seconds=args.seconds, light=args.light, say=say)
    if plot_out is not None:
        from bench.latency import plot

        plot(series, res, plot_out)
    if out is not None:
        write_atomic(out, (json.dumps(res, indent=1) + "\n").encode())
    if not args.dry_run:
        update_camera(lab_path, {"latency_s": f"{res['latency_s']:.5f}", "latency_sd_s": f"{res['latency_sd_s']:.5f}"})
    lo, hi = res["ci95_s"]
    where = "(not written) " if args.dry_run else f"{lab_path}: "
    print(f"{where}camera latency {1000 * res['latency_s']:.1f} ms "
          f"(95 % {1000 * lo:.1f}-{1000 * hi:.1f}), spread {1000 * res['latency_sd_s']:.1f} ms, from "
          f"{res['changes']} light changes over {res['frames']} frames")
    return 0


def cmd_lab_check(args: argparse.Namespace) -> int:
    from bench.commands.common import output_dir
    from bench.lab import read_lab, tomllib
    from bench.labcheck import grab, picture, run_checks, verdict, write_report

    lab = read_lab(args.lab)
    report = output_dir(args.report, "report directory") if args.report else None
    try:
        w, h = (float(v) for v in args.arena.split(","))
    except ValueError:
        raise CliError(f"--arena = {args.arena!r}: must be W,H in cm") from None
    if not (w > 0 and h > 0):
        raise CliError(f"--arena = {args.arena!r}: must be W,H in cm")
    live = not Path(args.camera).is_file()
    g = grab(args.camera, args.seconds, lab.dictionary)
    doc = tomllib.loads(Path(args.lab).read_text(encoding="utf-8"))
    checks, fig = run_checks(lab, g, (w, h), live, doc, args.camera)
    line = verdict(checks)
    for c in checks:
        print(f"{c.status:4}  {c.name}: {c.text}")
    if report is not None:
        page = write_report(report, checks, fig, picture(lab, g, fig, (w, h)), line)
        print(f"report: {page}")
    print(line)
    return 1 if line.startswith("NOT READY") else 0


def add_board_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--squares", default="7x5", metavar="COLSxROWS", help="squares across x down (default 7x5)")
    p.add_argument("--square-mm", type=positive_float, default=40.0, help="side of a square (mm, default 40)")
    p.add_argument("--marker-mm", type=positive_float, default=30.0, help="side of a marker (mm, default 30)")
    p.add_argument("--dictionary", default="DICT_5X5_100", help="ArUco dictionary (default DICT_5X5_100)")


def register(sub: argparse._SubParsersAction) -> None:
    cam = sub.add_parser("camera", help="set up the overhead camera: board, intrinsics, latency")
    csub = cam.add_subparsers(dest="camera_command", metavar="COMMAND", parser_class=type(cam))
    csub.required = True
    b = csub.add_parser("board", help="write a printable ChArUco calibration board (PDF, true scale)")
    add_board_args(b)
    b.add_argument("--out", required=True, metavar="BOARD.pdf")
    b.set_defaults(func=cmd_board, cmd_label="camera board")
    c = csub.add_parser("calibrate", help="camera intrinsics (K, dist) from footage of the ChArUco board")
    c.add_argument("source", metavar="SOURCE", help="video file, device index, URL, or folder of images")
    add_board_args(c)
    c.add_argument("--out", metavar="CAMERA.toml", help="write the [camera] table here")
    c.add_argument("--lab", metavar="LAB.toml", help="update this lab file's [camera] in place (the rest is kept)")
    c.add_argument("--max-frames", type=int, default=None, help="frames to read from a live source (default 900)")
    c.set_defaults(func=cmd_calibrate, cmd_label="camera calibrate")
    lt = csub.add_parser("latency", help="measure the camera's latency from a robot's blinking light")
    lt.add_argument("--camera", required=True, metavar="SOURCE", help="the overhead camera (device, URL)")
    lt.add_argument("--lab", required=True, metavar="LAB.toml", help="its [camera] latency_s, latency_sd_s are set")
    lt.add_argument("--port", required=True, metavar="PORT_URL", help="the board of a robot in view")
    lt.add_argument("--light", type=int_in(1, 8), default=1, help="which light blinks (default 1)")
    lt.add_argument("--seconds", type=positive_float, default=20.0, help="how long to record (default 20)")
    lt.add_argument("--json", metavar="FILE", help="also write every figure as JSON")
    lt.add_argument("--plot", metavar="FILE.png", help="a picture of the lamp's brightness against the board's "
                    "reports")
    lt.add_argument("--dry-run", action="store_true", help="measure only; leave the lab file as it is")
    lt.add_argument("--quiet", action="store_true")
    lt.set_defaults(func=cmd_latency, cmd_label="camera latency")
    lab = sub.add_parser("lab", help="check the lab before trials")
    lsub = lab.add_subparsers(dest="lab_command", metavar="COMMAND", parser_class=type(lab))
    lsub.required = True
    lc = lsub.add_parser("check", help="live check of camera, markers, arena coverage and timing")
    lc.add_argument("--camera", required=True, metavar="SOURCE", help="the overhead camera (device, URL, or a file)")
    lc.add_argument("--lab", required=True, metavar="LAB.toml")
    lc.add_argument("--seconds", type=positive_float, default=5.0, help="how long to watch (default 5)")
    lc.add_argument("--arena", default="325,280", metavar="W,H", help="inner arena size in cm (default 325,280)")
    lc.add_argument("--report", metavar="DIR", help="write report.html and a picture of the arena coverage here")
    lc.set_defaults(func=cmd_lab_check, cmd_label="lab check")
    m = sub.add_parser("markers", help="print every floor and robot marker of a lab file at true size (PDF)")
    m.add_argument("--lab", required=True, metavar="LAB.toml")
    m.add_argument("--out", required=True, metavar="MARKERS.pdf")
    m.add_argument("--paper", choices=("a4", "letter"), default="a4")
    m.set_defaults(func=cmd_markers, cmd_label="markers")
