"""Simulator-side commands available so far: envelope show / preset."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from bench.commands.common import input_file, output_file

if TYPE_CHECKING:
    from sim.envelope import Interval


def _iv(iv: Interval) -> str:
    return f"{iv.estimate:g}" if iv.low == iv.high else f"{iv.estimate:g}  [{iv.low:g}, {iv.high:g}]"


def cmd_show(args: argparse.Namespace) -> int:
    from sim.envelope import COMMANDS, read_envelope

    env = read_envelope(input_file(args.file))
    print(f"envelope {args.file} (robot: {env.robot or 'any'})")
    print(f"  control period (s)       {_iv(env.control_period_s)}")
    print(f"  actuation latency (s)    {_iv(env.actuation_latency_s)}")
    if env.actuation_time_constant_s is not None:
        print(f"  actuation lag tau (s)    {_iv(env.actuation_time_constant_s)}")
    if env.actuation_accel_cm_s2 is not None:
        print(f"  wheel accel (cm/s^2)     {_iv(env.actuation_accel_cm_s2)}  (acceleration limit)")
    if env.motor_speed_scale is not None:
        who = ("one per trial, the robots' drawn together" if env.motor_speed_scale_shared
               else "one per robot and trial")
        print(f"  wheel speed factor       {_iv(env.motor_speed_scale)}  ({who}, on every speed)")
    print("  wheel speed (cm/s)       left                  right")
    for c in COMMANDS:
        left, right = env.motor_speed_cm_s["left"][c], env.motor_speed_cm_s["right"][c]
        print(f"    {c:<22} {_iv(left):<21} {_iv(right)}")
    print(f"  IR latency (s)           {_iv(env.ir_latency_s)}")
    if env.ir_delay_s is not None and env.ir_refresh_s is not None:
        print(f"  IR delay (s)             {_iv(env.ir_delay_s)}  (sample-and-hold)")
        print(f"  IR refresh (s)           {_iv(env.ir_refresh_s)}")
    print(f"  IR max range (cm)        {_iv(env.ir_max_range_cm)}")
    print("  IR response              distance (cm)  raw reading [low, high]")
    for r in env.ir_response:
        print(f"    {'':<22} {r.distance_cm:>8g}       {r.estimate:g}  [{r.low:g}, {r.high:g}]")
    if env.ir_incidence_exponent is not None:
        print(f"  IR incidence exponent    {_iv(env.ir_incidence_exponent)}  (a wall at theta reads cos(theta)^this)")
    if env.ir_beam_half_angle_deg is not None:
        print(f"  IR beam half-angle (deg) {_iv(env.ir_beam_half_angle_deg)}  (the cone's rays; 0: the axis alone)")
    if env.ir_robot_factor is not None:
        print(f"  IR robot factor          {_iv(env.ir_robot_factor)}  (the other robot over the walls' response)")
    if env.ir_robot_response is not None and env.ir_robot_max_range_cm is not None:
        print(f"  IR robot max range (cm)  {_iv(env.ir_robot_max_range_cm)}")
        print("  IR robot response        distance (cm)  raw reading [low, high]  (the other robot's own)")
        for r in env.ir_robot_response:
            print(f"    {'':<22} {r.distance_cm:>8g}       {r.estimate:g}  [{r.low:g}, {r.high:g}]")
    print(f"  brush latency (s)        {_iv(env.brush_latency_s)}")
    print(f"  brush p_miss             {_iv(env.brush_p_miss)}")
    print(f"  brush p_false            {_iv(env.brush_p_false)}")
    if env.unmodelled:
        print(f"  unmodelled               {env.unmodelled}")
    for note in (env.fit or {}).get("notes", []):
        print(f"  note: {note}")
    return 0


def cmd_preset(args: argparse.Namespace) -> int:
    from sim.envelope import PRESETS, write_envelope

    out = output_file(args.out)
    write_envelope(PRESETS[args.name](), out)
    print(f"wrote {out} ({args.name} preset)")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    from sim.envelope import PRESETS

    env = sub.add_parser("envelope", help="show noise envelopes or write a preset")
    esub = env.add_subparsers(dest="envelope_command", metavar="COMMAND", parser_class=type(env))
    esub.required = True
    p = esub.add_parser("show", help="print an envelope as a table")
    p.add_argument("file", metavar="FILE")
    p.set_defaults(func=cmd_show, cmd_label="envelope show")
    p = esub.add_parser("preset", help="write a preset envelope (thesis: legacy hand-set noise; perfect)")
    p.add_argument("name", choices=sorted(PRESETS))
    p.add_argument("--out", required=True, metavar="FILE")
    p.set_defaults(func=cmd_preset, cmd_label="envelope preset")
