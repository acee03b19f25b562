"""Evolution commands: evolve (start or resume a run) and runs show / plot / best / champions / replay."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from bench.commands.common import input_file, int_in, output_dir, output_file, positive_int
from bench.errors import CliError


class ProgressBar:
    """One line on stderr: generation, contests/s, best and mean fitness per species, ETA."""

    def __init__(self, stream: Any = None):
        self.stream = stream or sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.t0 = time.monotonic()
        self.contests = 0

    def __call__(self, p: dict[str, Any]) -> None:
        self.contests += p["contests"]
        elapsed = p["elapsed_s"]
        rate = self.contests / elapsed if elapsed > 0 else 0.0
        eta = elapsed / p["done"] * (p["todo"] - p["done"])
        width = 20
        filled = int(width * p["done"] / max(p["todo"], 1))
        bar = "#" * filled + "." * (width - filled)
        line = (f"gen {p['gen'] + 1}/{p['generations']} [{bar}] {rate:5.1f} contests/s | "
                f"predator best {p['best']['predator']:.2f} mean {p['mean']['predator']:.2f} | "
                f"prey best {p['best']['prey']:.2f} mean {p['mean']['prey']:.2f} | "
                f"catches {p['catches']}/{p['contests']} | ETA {_duration(eta)}")
        if self.tty:
            end = "\n" if p["done"] == p["todo"] else ""
            self.stream.write("\r\033[K" + line + end)
        else:
            every = max(1, p["todo"] // 50)
            if p["done"] % every == 0 or p["done"] == p["todo"]:
                self.stream.write(line + "\n")
        self.stream.flush()


def _duration(s: float) -> str:
    s = int(round(s))
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


def _differs(a: object, b: object, path: str) -> str | None:
    """The first field (dotted path) where two JSON-like values differ, or None."""
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            d = _differs(a.get(k), b.get(k), f"{path}.{k}" if path else str(k))
            if d is not None:
                return d
        return None
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        if len(a) != len(b):
            return path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            d = _differs(x, y, f"{path}[{i}]")
            if d is not None:
                return d
        return None
    return None if a == b else path


def _check_resume(args: argparse.Namespace, out: object) -> None:
    """`--resume` with the original options: each one given must equal what the run stored
    (`--generations` may extend the run); otherwise refuse, naming the first field that differs."""
    import dataclasses

    from sim.envelope import read_envelope
    from sim.evolve.config import read_evolve_config
    from sim.evolve.run import stored_config
    from sim.evolve.store import RunStore

    if all(getattr(args, n) is None for n in ("config", "envelope", "seed", "population")):
        return
    store = RunStore(str(out))
    try:
        cfg, envs = stored_config(store)
    finally:
        store.close()
    stored = cfg.to_dict()
    for flag in ("seed", "population"):
        given = getattr(args, flag)
        if given is not None and given != getattr(cfg, flag):
            raise CliError(f"--resume: --{flag} {given} differs from the run's stored {flag} = {getattr(cfg, flag)}")
    if args.config is not None:
        want = read_evolve_config(args.config)
        changes = {k: getattr(args, k) for k in ("seed", "population") if getattr(args, k) is not None}
        want = dataclasses.replace(want, **changes, generations=cfg.generations)
        field = _differs(json.loads(json.dumps(want.to_dict())), json.loads(json.dumps(stored)), "")
        if field is not None:
            raise CliError(f"--resume: --config {args.config} differs from the run's stored configuration "
                           f"in field {field}")
    if args.envelope is not None:
        env = read_envelope(input_file(args.envelope))
        for role, have in zip(("predator", "prey"), envs, strict=True):
            field = _differs(json.loads(json.dumps(env.to_json())), json.loads(json.dumps(have.to_json())), "")
            if field is not None:
                raise CliError(f"--resume: --envelope {args.envelope} differs from the run's stored {role} "
                               f"envelope in field {field}")


def cmd_evolve(args: argparse.Namespace) -> int:
    import dataclasses

    from sim.envelope import read_envelope, thesis_preset
    from sim.evolve.config import read_evolve_config
    from sim.evolve.run import evolve

    out = output_dir(args.out, "run directory")
    initial = None
    if args.resume:
        if args.from_run:
            raise CliError("--from starts a new run; --resume continues one: give one of them")
        _check_resume(args, out)
        cfg, envs = None, None
    else:
        if args.from_run:  # the next round: another run's last population, by default its configuration
            from bench.refine import last_population
            from sim.evolve.run import stored_config
            from sim.evolve.store import STORE_NAME, RunStore

            src = Path(args.from_run)
            if not (src / STORE_NAME).is_file():
                raise CliError(f"--from {src}: no run store ({STORE_NAME}) there")
            _, initial = last_population(src)
            if args.config is None:
                store = RunStore(src)
                try:
                    base, _ = stored_config(store)
                finally:
                    store.close()
            n = len(initial["predator"])
            if args.population is not None and args.population != n:
                raise CliError(f"--population {args.population}: the population --from {src} has {n} per species")
            args.population = n
        elif args.config is None:
            raise CliError("--config FILE|PRESET is required for a new run (presets: thesis-exp1, thesis-exp2)")
        cfg = base if args.config is None else read_evolve_config(args.config)
        changes = {k: getattr(args, k) for k in ("seed", "population", "generations") if getattr(args, k) is not None}
        if changes:
            cfg = dataclasses.replace(cfg, **changes)
            if cfg.elitism >= cfg.population:
                raise CliError(f"--population {cfg.population}: must exceed the config's elitism ({cfg.elitism})")
        env = read_envelope(input_file(args.envelope)) if args.envelope else thesis_preset()
        envs = (env, env)
        if out.exists() and not out.is_dir():
            raise CliError(f"{out}: exists and is not a directory")
    bar = None if args.quiet else ProgressBar()
    info = evolve(cfg, out, envs, resume=args.resume, generations=args.generations if args.resume else None,
                  executor=args.executor, workers=args.workers, address=args.ray_address, progress=bar,
                  initial=initial)
    if info.first_generation > info.last_generation:
        print(f"{out}: all {info.last_generation + 1} generations were already done")
    else:
        print(f"{out}: generations {info.first_generation}..{info.last_generation} done, {info.contests} contests "
              f"in {_duration(info.seconds)}; best genomes in {out / 'best'}")
    return 0


def _store(path: str):  # noqa: ANN202 - RunStore
    from sim.evolve.store import RunStore

    return RunStore(path)


def cmd_show(args: argparse.Namespace) -> int:
    from sim.evolve.run import stored_config

    store = _store(args.run)
    try:
        cfg, _ = stored_config(store)
        rows = store.summaries()
        times = [t for _, _, t in rows]
    finally:
        store.close()
    if args.json:
        doc = {"run": str(args.run), "config": cfg.to_dict(),
               "generations": [{"gen": g, "best": s["best"], "mean": s["mean"], "catches": s["catches"],
                                "contests": s["contests"], "best_idx": s["best_idx"], "hashes": s["hashes"]}
                               for g, s, _ in rows],
               "timing": {"finished_at": times}}
        print(json.dumps(doc))
        return 0
    print(f"run {args.run}: population {cfg.population}, {len(rows)}/{cfg.generations} generations, "
          f"pairing {cfg.pairing}, seed {cfg.seed}")
    print(f"{'gen':>5}  {'pred best':>9} {'pred mean':>9}  {'prey best':>9} {'prey mean':>9}  catches")
    step = max(1, len(rows) // 40) if not args.all else 1
    for n, (g, s, _) in enumerate(rows):
        if n % step == 0 or n == len(rows) - 1:
            print(f"{g:>5}  {s['best']['predator']:>9.2f} {s['mean']['predator']:>9.2f}  "
                  f"{s['best']['prey']:>9.2f} {s['mean']['prey']:>9.2f}  {s['catches']}/{s['contests']}")
    return 0


def cmd_best(args: argparse.Namespace) -> int:
    from sim.files import write_atomic

    store = _store(args.run)
    try:
        rows = store.summaries()
        if not rows:
            raise CliError(f"{args.run}: no finished generation yet")
        if args.generation is not None:
            match = [r for r in rows if r[0] == args.generation]
            if not match:
                raise CliError(f"--generation {args.generation}: not a finished generation (0..{rows[-1][0]})")
            g, s, _ = match[0]
        else:  # the best ever; the latest among equals
            g, s, _ = max(rows, key=lambda r: (r[1]["best"][args.species], r[0]))
        idx = s["best_idx"][args.species]
        xml = store.genome_xml(g, args.species, idx)
    finally:
        store.close()
    out = output_file(args.out)
    write_atomic(out, xml)
    print(f"wrote {out}: {args.species} {idx} of generation {g}, fitness {s['best'][args.species]:g}")
    return 0


def cmd_replay(args: argparse.Namespace) -> int:
    from sim.evolve.run import stored_config
    from sim.genome.xmlio import parse_genome
    from sim.phenotype import phenotype
    from sim.world.engine import run_contest

    video = output_file(args.video) if args.video else None
    store = _store(args.run)
    try:
        cfg, envs = stored_config(store)
        rows = {c.k: c for c in store.contests(args.generation)}
        if not rows:
            raise CliError(f"--generation {args.generation}: no stored contests")
        if args.pair not in rows:
            raise CliError(f"--pair {args.pair}: generation {args.generation} has contests 0..{max(rows)}")
        c = rows[args.pair]
        pred = parse_genome(store.genome_xml(c.pred[0], "predator", c.pred[1]))
        prey = parse_genome(store.genome_xml(c.prey[0], "prey", c.prey[1]))
    finally:
        store.close()
    result = run_contest(pred, prey, cfg.contest, envs, c.seed)
    same = (result.caught == c.caught and result.steps == c.steps and result.fitness.predator == c.fit_pred
            and result.fitness.prey == c.fit_prey and result.catch_time_s == c.catch_time_s)
    if video is not None:
        from sim.world.render import RenderError, render_contest

        try:
            render_contest(result, (phenotype(pred), phenotype(prey)), cfg.contest, video)
        except RenderError as exc:
            raise CliError(str(exc)) from None
    info = {"generation": args.generation, "pair": args.pair, "seed": c.seed, "identical": same,
            **result.summary()}
    if args.json:
        print(json.dumps(info))
    else:
        outcome = f"caught at {result.catch_time_s:.2f} s" if result.caught else "not caught"
        print(f"generation {args.generation} contest {args.pair} (predator {c.pred}, prey {c.prey}, seed {c.seed}): "
              f"{outcome}, fitness predator {result.fitness.predator:g}, prey {result.fitness.prey:g}; "
              f"{'identical to' if same else 'DIFFERS from'} the stored contest")
        if video is not None:
            print(f"wrote {video}")
    return 0 if same else 1


def cmd_champions(args: argparse.Namespace) -> int:
    from sim.envelope import read_envelope
    from sim.evolve.champions import select_champions, write_selection
    from sim.files import write_atomic

    out = output_dir(args.out, "champions directory")
    env = read_envelope(input_file(args.envelope)) if args.envelope else None
    sel = select_champions(args.run, repeats=args.repeats, hall=args.hall, history=args.history,
                           workers=args.workers, envelope=env,
                           say=lambda m: print(f"playing {m} on {args.workers} worker(s)", file=sys.stderr))
    out.mkdir(parents=True, exist_ok=True)
    for s in ("predator", "prey"):
        write_atomic(out / f"{s}.xml", sel.champions[s].candidate.xml)
    write_selection(sel, out / "champions.json")
    for s in ("predator", "prey"):
        c, o = sel.champions[s], sel.one_contest[s]
        print(f"{s}: generation {c.candidate.gen} #{c.candidate.idx}, mean fitness {c.mean:.2f} +- {c.se:.2f} "
              f"over {c.contests} contests (catch rate {c.catch_rate:.2f}); the last generation's one-contest best "
              f"#{o.candidate.idx}: {o.mean:.2f} +- {o.se:.2f}")
    print(f"wrote {out / 'predator.xml'}, {out / 'prey.xml'} and {out / 'champions.json'}")
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    from bench.runplots import write_plots

    out = output_dir(args.out if args.out else args.run, "plot directory")
    out.mkdir(parents=True, exist_ok=True)
    files = write_plots(Path(args.run), out, points=args.points, workers=args.workers,
                        tournament=not args.no_tournament)
    for f in files:
        print(f"wrote {f}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    from sim.evolve.config import presets

    p = sub.add_parser("evolve", help="co-evolve predators and prey (start or resume a run)")
    p.add_argument("--config", metavar="FILE|PRESET", help=f"experiment TOML or a preset ({', '.join(presets())})")
    p.add_argument("--out", required=True, metavar="RUN_DIR")
    p.add_argument("--envelope", metavar="FILE", help="noise envelope (default: the thesis preset)")
    p.add_argument("--seed", type=int_in(0), help="run seed (overrides the config)")
    p.add_argument("--population", type=int_in(2), help="individuals per species")
    p.add_argument("--generations", type=positive_int, help="generations (with --resume: extend the run)")
    p.add_argument("--workers", type=positive_int, help="worker processes (default: the CPU count)")
    p.add_argument("--executor", choices=("local", "ray"), default="local")
    p.add_argument("--ray-address", metavar="ADDR", help="an existing Ray cluster (default: a local instance)")
    p.add_argument("--resume", action="store_true", help="continue the run in RUN_DIR from its last generation")
    p.add_argument("--from", dest="from_run", metavar="RUN_DIR", help="start from that run's last population (the "
                   "next round of `gapbench refine`; its configuration unless --config is given)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_evolve, cmd_label="evolve")

    runs = sub.add_parser("runs", help="inspect evolution runs")
    rsub = runs.add_subparsers(dest="runs_command", metavar="COMMAND", parser_class=type(runs))
    rsub.required = True
    p = rsub.add_parser("show", help="fitness per generation")
    p.add_argument("run", metavar="RUN_DIR")
    p.add_argument("--json", action="store_true", help="one JSON object (wall-clock figures under 'timing')")
    p.add_argument("--all", action="store_true", help="every generation (default: about 40 rows)")
    p.set_defaults(func=cmd_show, cmd_label="runs show")
    p = rsub.add_parser("best", help="export the best genome of a species")
    p.add_argument("run", metavar="RUN_DIR")
    p.add_argument("--species", choices=("predator", "prey"), required=True)
    p.add_argument("--generation", type=int_in(0), help="the best of this generation (default: the best ever)")
    p.add_argument("--out", required=True, metavar="FILE")
    p.set_defaults(func=cmd_best, cmd_label="runs best")
    p = rsub.add_parser("replay", help="re-run a stored contest (bit-identical), optionally as a video")
    p.add_argument("run", metavar="RUN_DIR")
    p.add_argument("--generation", type=int_in(0), required=True)
    p.add_argument("--pair", type=int_in(0), required=True, metavar="P", help="the contest's index in its generation")
    p.add_argument("--video", metavar="OUT.mp4")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_replay, cmd_label="runs replay")
    p = rsub.add_parser("champions", help="choose a run's champions by a master tournament (what the demo trials)")
    p.add_argument("run", metavar="RUN_DIR")
    p.add_argument("--out", required=True, metavar="DIR", help="writes predator.xml, prey.xml and champions.json")
    p.add_argument("--repeats", type=int_in(1, 100), default=2, help="contests per pair (default 2)")
    p.add_argument("--hall", type=int_in(0), default=10,
                   help="the bests of this many generations before the last are candidates too (default 10)")
    p.add_argument("--history", type=int_in(0), default=10,
                   help="the bests of this many generations spread over the run are opponents too (default 10)")
    p.add_argument("--envelope", metavar="FILE", help="play in this envelope (default: the run's own)")
    p.add_argument("--workers", type=positive_int, default=1)
    p.set_defaults(func=cmd_champions, cmd_label="runs champions")
    p = rsub.add_parser("plot", help="fitness curves, CIAO plot and master tournament (PNG)")
    p.add_argument("run", metavar="RUN_DIR")
    p.add_argument("--out", metavar="DIR", help="where to write the PNGs (default: RUN_DIR)")
    p.add_argument("--points", type=int_in(2, 200), default=20,
                   help="generations sampled for the tournament (contests: points^2)")
    p.add_argument("--workers", type=positive_int)
    p.add_argument("--no-tournament", action="store_true", help="fitness curves only")
    p.set_defaults(func=cmd_plot, cmd_label="runs plot")
