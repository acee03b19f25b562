"""A robot driven into a wall: the engine's contact against the independent world's, open loop.

    .venv/bin/python benchmarks/wall_contact.py [--seconds 3] [--kv-turn 4 40] [--wall-friction 0.4 0]

Evolved predators spend much of a contest at walls, and what a robot does there (stall, turn
away, slide along) decides where it is when the prey comes into view. The two models of motion
agree in open space (`benchmarks/pulse_kinematics.py`); here the standard predator starts 30 cm
from the east wall of a large arena, at an angle of incidence INC to the wall's normal, and runs
a script of motor words:
- "ff": both wheels fast forward for the whole time (the thesis-like profile's right wheel is
  the faster, so the robot also turns to the left);
- "ff, spin": fast forward for 1.5 s, then spins on the spot (ff, sr) for the rest.

It runs in the independent world (`bench.twin.independent`: a 2-D hull pushed out of the wall
the shortest way, wheels that never stall) and in the simulator's engine (`sim.world.engine`:
MuJoCo contacts, velocity servos on the robot's forward, sideways and yaw motion) at each
`--kv-turn` (the yaw servo's gain, `ContestConfig.drive_kv_turn`; the default is 4) and each
`--wall-friction` (`ContestConfig.wall_friction`; the default 0.4, every geom's). Both at
the thesis-like speeds with an acceleration limit of 150 cm/s^2, no slip, castor or droop.
Printed per row: the heading turned and the distance travelled along the wall (y) by the end, in
each model. Last line: one JSON object with the rows.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench.errors import CliError  # noqa: E402
from sim.config import GEOM_FRICTION  # noqa: E402

INCIDENCE_DEG = (0, 15, 30, 45, 60)
GAP_CM = 30.0  # from the robot's origin to the wall at the start


def scripts(n: int) -> dict[str, list[tuple[str, str]]]:
    from pulse_kinematics import FF, SR

    half = 15
    return {"ff": [(FF, FF)] * n, "ff, spin": [(FF, FF)] * half + [(FF, SR)] * (n - half)}


def main() -> int:
    from pulse_kinematics import ARENA, engine_path, thesis_like_pair, world_path

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--kv-turn", type=float, nargs="+", default=[4.0], metavar="KV",
                    help="the engine's yaw servo gains to try (N m per rad/s)")
    ap.add_argument("--wall-friction", type=float, nargs="+", default=[GEOM_FRICTION], metavar="MU",
                    help="the engine's wall friction coefficients to try (0 to 2)")
    args = ap.parse_args()
    if not all(0 <= mu <= 2 for mu in args.wall_friction):
        raise CliError(f"--wall-friction {args.wall_friction}: each must lie within [0, 2]")
    if not 1.6 <= args.seconds <= 20:
        raise CliError(f"--seconds {args.seconds:g}: must lie within [1.6, 20]")
    bad = [k for k in args.kv_turn if not 0.1 <= k <= 1000]
    if bad:
        raise CliError(f"--kv-turn {bad[0]:g}: must lie within [0.1, 1000]")
    reality, env, genomes = thesis_like_pair(150.0)
    n = int(round(args.seconds / 0.1)) + 2
    rows: list[dict[str, Any]] = []
    engines = [(kv, mu) for mu in args.wall_friction for kv in args.kv_turn]
    head = " ".join(f"{'kv ' + format(k, 'g') + (' mu ' + format(m, 'g') if m != GEOM_FRICTION else ''):>15s}"
                    for k, m in engines)
    print(f"{'script':9s} {'inc':>4s} {'world':>15s} {head}    (heading turned deg / along the wall cm)")
    for name, script in scripts(n).items():
        for inc in INCIDENCE_DEG:
            start = (ARENA[0] - GAP_CM, ARENA[1] / 2, float(inc))
            paths = {"world": world_path(reality, genomes[0], script, args.seconds, 150.0, start)}
            for kv, mu in engines:
                key = f"engine_kv{kv:g}" + ("" if mu == GEOM_FRICTION else f"_mu{mu:g}")
                paths[key] = engine_path(env, genomes, script, args.seconds, 0.02, start, drive_kv_turn=kv,
                                         wall_friction=mu)
            row = {"script": name, "incidence_deg": inc,
                   **{k: {"turn_deg": round(float(p[-1, 2] - p[0, 2]), 2),
                          "along_cm": round(float(p[-1, 1] - p[0, 1]), 2),
                          "x_cm": round(float(p[-1, 0]), 2)} for k, p in paths.items()}}
            rows.append(row)
            cells = " ".join(f"{row[k]['turn_deg']:7.1f} /{row[k]['along_cm']:6.1f}" for k in paths)
            print(f"{name:9s} {inc:4d} {cells}", flush=True)
    print(json.dumps({"seconds": args.seconds, "kv_turn": args.kv_turn, "wall_friction": args.wall_friction,
                      "rows": rows}))
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except CliError as exc:
        print(f"wall_contact: {exc}", file=sys.stderr)
        sys.exit(2)
