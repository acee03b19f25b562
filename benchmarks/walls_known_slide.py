"""Does the walls' slide measure read the slide a world was made with?

    .venv/bin/python benchmarks/walls_known_slide.py [--reality thesis-like] [--slides 1 0.5 0]
        [--pair PRED.xml PREY.xml ...] [--contests 12] [--workers 2]

The independent world (`bench.twin.independent`) keeps, of the motion a pressed robot's wheels
drive along a wall, the share `unmodelled.independent.wall_slide` (docs/bench.md): a number put
into a model of the world that shares no code with the simulator or with the measure. For each
value in `--slides` this plays `--contests` contests of the `--pair`s in turn (default the
standard predator and prey of tests/data, whose prey drives along the walls) on that world in
virtual time (`bench.twin.virtual`: the boards' own program runner, the world's 100 Hz steps),
from the demo's contest starts, and takes the slide and the turn kept at walls
(`calibration.fit_walls`) from the world's poses and the boards' motor commands, with the
profile's speeds and latency. Camera and tracking are left out: this is the measure against
the world's definition, not the chain (benchmarks/walls_known_gain.py runs that).

Printed per world: the slide kept and its 95 % interval, the stretches it rests on, and the
turn kept. Last line: JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench.errors import CliError  # noqa: E402

DATA = ROOT / "tests" / "data"


def contest(args: tuple[str, tuple[str, str], int]) -> dict[str, list[Any]]:
    """One traced contest's samples: {"slide": [...], "turn": [...]}, each (place, seconds, asked, made)."""
    import numpy as np

    from bench.demo import contest_starts
    from bench.lab import LabRobot, robot_spec
    from bench.realities import read_reality
    from bench.twin.virtual import ROBOTS, virtual_contest
    from calibration.fit_motion import speed_table
    from calibration.fit_walls import SAMPLERS
    from sim.genome.xmlio import read_genome

    reality_file, files, k = args
    env = read_reality(reality_file)
    genomes = {n: read_genome(Path(f)) for n, f in zip(ROBOTS, files, strict=True)}
    arena = (325.0, 280.0)
    r = virtual_contest(env, genomes, contest_starts(k), seed=k, arena_cm=arena, trace=True)
    assert r.trace is not None
    tr = r.trace
    speeds = speed_table(env)
    out: dict[str, list[Any]] = {"slide": [], "turn": []}
    for j, n in enumerate(ROBOTS):
        spec = robot_spec(n, LabRobot(marker_id=10 + j), genomes[n])
        for kind in out:
            got = SAMPLERS[kind](tr["t"], tr["motors"][:, j, 0], tr["motors"][:, j, 1], tr["t"], tr["poses"][:, j],
                                 footprint=np.array(spec.footprint_cm, float), arena_cm=arena,
                                 wheel_base_cm=spec.wheel_base_cm, speeds=speeds,
                                 latency_s=env.actuation_latency_s.estimate, other_xy=tr["poses"][:, 1 - j, :2])
            out[kind] += [(s.place, s.seconds, s.asked, s.made) for s in got]
    return out


def main() -> int:
    from world_ablation import variant_reality

    from bench.realities import reality_path
    from calibration.fit_walls import TurnSample, wall_turn

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--reality", default="thesis-like", help="a reality profile (name or file)")
    ap.add_argument("--slides", nargs="+", type=float, default=[1.0, 0.5, 0.0])
    ap.add_argument("--pair", nargs=2, action="append", metavar=("PRED.xml", "PREY.xml"))
    ap.add_argument("--contests", type=int, default=12)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    try:
        if args.contests < 1 or args.workers < 1:
            raise CliError("--contests and --workers must be at least 1")
        if not all(0.0 <= v <= 1.0 for v in args.slides):
            raise CliError(f"--slides {args.slides}: each must be between 0 and 1")
        pairs = [tuple(p) for p in args.pair] if args.pair else [
            (str(DATA / "standard-predator-20.xml"), str(DATA / "standard-prey-20.xml"))]
        for p in pairs:
            for f in p:
                if not Path(f).is_file():
                    raise CliError(f"{f}: no such file")
        base = json.loads(Path(reality_path(args.reality)).read_text(encoding="utf-8"))
    except (CliError, OSError, ValueError) as exc:
        print(f"walls_known_slide: error: {exc}", file=sys.stderr)
        return 2
    rows = []
    with tempfile.TemporaryDirectory() as tmp, ProcessPoolExecutor(args.workers) as pool:
        for v in args.slides:
            t0 = time.monotonic()
            world = str(variant_reality(base, {"wall_slide": v}, Path(tmp) / f"slide-{v:g}.json"))
            jobs = [(world, pairs[k % len(pairs)], k) for k in range(args.contests)]
            got: dict[str, list[TurnSample]] = {"slide": [], "turn": []}
            for res in pool.map(contest, jobs):
                for kind, samples in res.items():
                    got[kind] += [TurnSample(*s) for s in samples]
            slide, turn = wall_turn(got["slide"]), wall_turn(got["turn"])
            row = {"wall_slide": v, "slide": slide.to_dict(), "turn": turn.to_dict(),
                   "seconds": round(time.monotonic() - t0, 1)}
            rows.append(row)
            ci = "-" if slide.ci95 is None else f"{slide.ci95[0]:.2f}-{slide.ci95[1]:.2f}"
            sr = "-" if slide.ratio is None else f"{slide.ratio:.2f}"
            tr = "-" if turn.ratio is None else f"{turn.ratio:.2f}"
            print(f"world wall_slide {v:g}: slide kept {sr} (95 % {ci}) over {slide.n_wall} stretches at walls and "
                  f"{slide.n_free} free; turn kept {tr} over {turn.n_wall} ({row['seconds']:.0f} s)", flush=True)
    print(json.dumps({"reality": args.reality, "contests": args.contests, "worlds": rows}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
