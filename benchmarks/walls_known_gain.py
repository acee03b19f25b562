"""Does `gapbench walls` find the yaw gain a world was made with?

    .venv/bin/python benchmarks/walls_known_gain.py [--pair PRED.xml PREY.xml ...] [--gains 4 40]
        [--trials 16] [--out DIR] [--sim-trials 3]

An engine world on the twin (`--reality-model engine`, the simulator's own contacts and servos)
with its yaw-servo gain set by the profile (`unmodelled.drive_kv_turn`, docs/bench.md) is a
reality whose wall behaviour is known. For each gain in `--gains` this runs contest trials on
such a twin (the thesis-like profile with that gain), in real time, through its ptys and camera,
as the demo's trials run; then it measures them as a lab would (`bench.walls`, the command
`gapbench walls`), with the profile itself as the envelope. The trials play the `--pair`s in
turn (a pair given twice plays twice as often; default: the standard predator and prey of
tests/data, whose prey drives along the walls), from the demo's contest starts. The measure
needs turning stretches both at walls and in open space: champions evolved on another world
may give none at walls here (those of the independent-world runs did not, in 16 trials).
Printed per world: the bench's ratio and interval, the simulated ratios, the
gain read off, and whether the world's own gain is among the consistent ones. Last line: JSON.

The measure shares the simulator's physics with this world, so this shows that the chain
(trials, tracking, telemetry clocks, the measure and the read-off) returns a gain put in; what
the right gain is for real robots only their recordings say.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench.errors import CliError  # noqa: E402


def _trials(out: Path, reality: Path, pairs: list[tuple[Path, Path]], trials: int) -> list[Path]:
    from bench.demo import ARENA_CM, contest_starts
    from bench.lab import read_lab
    from bench.trial import TrialRobot, genome_program, run_trial
    from bench.twin.client import TwinProcess
    from sim.genome.xmlio import read_genome

    recs = []
    for k in range(trials):
        files = dict(zip(("pred", "prey"), pairs[k % len(pairs)], strict=True))
        rec = out / f"contest-{k}"
        recs.append(rec)
        if (rec / "recording.json").exists():
            continue
        with TwinProcess(reality=str(reality), robots=files, lab_out=out / "lab.toml", seed=k,
                         extra_args=("--reality-model", "engine")) as twin:
            twin.place(contest_starts(k))
            robots = [TrialRobot(n, twin.ports[n], read_genome(p), p, genome_program(read_genome(p)))
                      for n, p in files.items()]
            res = run_trial(robots, lab=read_lab(twin.lab), camera=twin.camera, arena_cm=ARENA_CM, duration_s=60.0,
                            out=rec, say=lambda s: None)
        if not res.ok:
            raise CliError(f"{rec}: the trial failed: {'; '.join(res.notes)}")
        print(f"  {rec.name}: {files['pred'].name} against {files['prey'].name}", file=sys.stderr, flush=True)
    return recs


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pair", nargs=2, type=Path, action="append", metavar=("PRED.xml", "PREY.xml"),
                    help="a line-up to play (repeatable; default the standard pair of tests/data)")
    ap.add_argument("--gains", nargs="+", type=float, default=[4.0, 40.0])
    ap.add_argument("--trials", type=int, default=12)
    ap.add_argument("--sim-trials", type=int, default=3)
    ap.add_argument("--try-gains", default="2,4,8,16,40,100")
    ap.add_argument("--out", type=Path, default=Path("walls-known-gain"))
    args = ap.parse_args()
    from bench.realities import read_reality, reality_path
    from bench.walls import bench_samples, fit_gain, simulated_samples
    from calibration.fit_walls import wall_turn
    from calibration.recording import read_recording
    from calibration.track import track_recording
    from sim.config import ContestConfig
    from sim.envelope import write_envelope

    data = ROOT / "tests" / "data"
    pairs = [tuple(p) for p in args.pair] if args.pair else [(data / "standard-predator-20.xml",
                                                              data / "standard-prey-20.xml")]
    for f in (f for pair in pairs for f in pair):
        if not f.is_file():
            raise CliError(f"--pair: {f}: no such file")
    try_gains = tuple(float(g) for g in args.try_gains.split(","))
    rows = []
    for gain in args.gains:
        t0 = time.monotonic()
        out = args.out / f"gain-{gain:g}"
        out.mkdir(parents=True, exist_ok=True)
        doc = json.loads(reality_path("thesis-like").read_text())
        doc["unmodelled"]["drive_kv_turn"] = gain
        reality = out / "reality.json"
        reality.write_text(json.dumps(doc, indent=1))
        env = read_reality(str(reality))
        write_envelope(env, out / "envelope.json")
        print(f"world with drive_kv_turn {gain:g}: {args.trials} trials -> {out}", file=sys.stderr, flush=True)
        paths = _trials(out, reality, pairs, args.trials)  # type: ignore[arg-type]
        recs = [read_recording(p) for p in paths]
        tracks = [track_recording(r) for r in recs]
        bench = wall_turn([s for r, t in zip(recs, tracks, strict=True) for s in bench_samples(r, t, env)])
        sims = {g: wall_turn(simulated_samples(recs, tracks, env, ContestConfig(), g, args.sim_trials)["turn"])
                for g in try_gains}
        fit = fit_gain(bench, sims)
        row = {"world_gain": gain, "seconds": round(time.monotonic() - t0, 1), **fit.to_dict(),
               "world_gain_consistent": gain in fit.consistent}
        rows.append(row)
        b = fit.bench
        sim_txt = ", ".join(f"{g:g}: {'-' if w.ratio is None else f'{w.ratio:.2f}'}" for g, w in fit.sim.items())
        est = ("-" if fit.estimate is None else f"{fit.estimate:.3g}") + (f" ({fit.bound})" if fit.bound else "")
        ratio = "-" if b.ratio is None else f"{b.ratio:.2f} ({b.ci95[0]:.2f}-{b.ci95[1]:.2f})" if b.ci95 else "-"
        print(f"world gain {gain:g}: bench ratio {ratio} over {b.n_wall} stretches at walls; simulated {sim_txt}; "
              f"read off {est}; consistent {list(fit.consistent)}", flush=True)
    print(json.dumps(rows))
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except CliError as exc:
        print(f"walls_known_gain: error: {exc}", file=sys.stderr)
        sys.exit(2)
