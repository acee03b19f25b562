"""The demo pipeline: each stage prints what it does and writes into the output directory."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from bench.errors import CliError


def _say(msg: str) -> None:
    print(f"[demo] {msg}", flush=True)


def run_demo(*, out: Path, seed: int, quick: bool) -> int:
    """Run every stage that exists so far; returns the exit status."""
    from bench.guide import write_guide
    from sim.genome import mirror, parse_genome, random_genome, write_genome

    if out.exists() and not out.is_dir():
        raise CliError(f"{out}: exists and is not a directory")
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    summary: dict[str, object] = {"seed": seed, "stages": []}
    from bench.demo_cpl import cpl_stage
    stages = ("random genomes -> validate -> mirror -> build guide -> compile CPL -> dry run -> contest -> evolve"
              " -> board upload")
    _say(f"the virtual bench is not built yet: running the stages that exist ({stages})")
    rng = np.random.default_rng(seed)
    genomes = {}
    for species in ("predator", "prey"):
        g = random_genome(rng, species, name=f"demo-{species}")
        path = out / f"{species}.xml"
        write_genome(g, path)
        parse_genome(path.read_bytes(), str(path))
        write_genome(mirror(g), out / f"{species}-mirrored.xml")
        files = write_guide(g, out / f"guide-{species}", source=path.name)
        _say(f"{species}: wrote {path}, validated it, mirrored it, build guide with {len(files)} files "
             f"in {out / f'guide-{species}'}")
        genomes[species] = g
    summary["cpl"] = cpl_stage(genomes, out, _say)
    summary["contest"] = _contest_stage(genomes, out, seed, quick)
    summary["evolve"] = _evolve_stage(out, seed, quick)
    summary["board"] = _board_stage(out)
    summary["stages"] = ["random", "validate", "mirror", "guide", "compile", "dry-run", "contest", "evolve", "board"]
    summary["elapsed_s"] = round(time.monotonic() - t0, 2)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    _say(f"done in {summary['elapsed_s']} s; summary in {out / 'summary.json'}")
    return 0


def _contest_stage(genomes: dict, out: Path, seed: int, quick: bool) -> dict[str, object]:
    """A simulated contest of the two genomes with the thesis envelope; trajectory and (unless quick) video."""
    import dataclasses

    from sim.config import ContestConfig
    from sim.envelope import thesis_preset
    from sim.phenotype import phenotype
    from sim.world.engine import run_contest

    cfg = ContestConfig()
    if quick:
        cfg = dataclasses.replace(cfg, steps=100)
    env = thesis_preset()
    result = run_contest(genomes["predator"], genomes["prey"], cfg, (env, env), seed)
    result.write_trajectory(str(out / "contest-trajectory.csv"))
    info = result.summary()
    outcome = f"caught at {result.catch_time_s:.1f} s" if result.caught else "not caught"
    _say(f"contest (thesis envelope, seed {seed}): {outcome}, fitness predator {result.fitness.predator:g}, "
         f"prey {result.fitness.prey:g}; trajectory in {out / 'contest-trajectory.csv'}")
    if not quick:
        from sim.world.render import RenderError, render_contest

        try:
            frames = render_contest(result, (phenotype(genomes["predator"]), phenotype(genomes["prey"])), cfg,
                                    out / "contest.mp4", stride=2)
            _say(f"contest replay: {out / 'contest.mp4'} ({frames} frames)")
            info["video"] = "contest.mp4"
        except RenderError as exc:
            _say(f"no replay video: {exc}")
    return info


def _evolve_stage(out: Path, seed: int, quick: bool) -> dict[str, object]:
    """A short co-evolution run (thesis experiment 2's GA, small population) into out/run."""
    import dataclasses
    import shutil

    from sim.envelope import thesis_preset
    from sim.evolve.config import read_evolve_config
    from sim.evolve.run import evolve

    base = read_evolve_config("thesis-exp2")
    cfg = dataclasses.replace(base, population=6 if quick else 10, generations=3 if quick else 10, seed=seed,
                              contest=dataclasses.replace(base.contest, steps=100 if quick else 600))
    run_dir = out / "run"
    if run_dir.exists():
        shutil.rmtree(run_dir)
    env = thesis_preset()
    last: dict[str, object] = {}
    info = evolve(cfg, run_dir, (env, env), workers=1, progress=lambda p: last.update(p))
    _say(f"evolution: {cfg.generations} generations of {cfg.population} + {cfg.population} in "
         f"{info.seconds:.1f} s; last generation best fitness predator {last['best']['predator']:g}, "  # type: ignore[index]
         f"prey {last['best']['prey']:g}; run store {run_dir / 'run.sqlite'} "  # type: ignore[index]
         f"(gapbench runs show {run_dir})")
    return {"generations": cfg.generations, "population": cfg.population, "run": "run", "contests": info.contests}


def _board_stage(out: Path) -> dict[str, object]:
    """Upload the predator's program to a board emulator (its own process, on a pty), run it, read telemetry."""
    import subprocess
    import sys

    from firmware_cpl import protocol as p
    from firmware_cpl.host import BoardLink

    proc = subprocess.Popen([sys.executable, "-m", "bench.cli", "board", "serve", "--pty"], stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, text=True)
    try:
        url = proc.stdout.readline().strip()  # type: ignore[union-attr]
        lines: list[p.BoardLine] = []
        with BoardLink(url, on_line=lines.append) as link:
            res = link.upload((out / "predator.cpl").read_bytes())
            link.ok(p.Run(), "RUN")
            link.ok(p.Telemetry(100), "TELEMETRY")
            t_end = time.monotonic() + 1.0
            while time.monotonic() < t_end:
                line = link.read_line(t_end)
                if line is not None:
                    lines.append(line)
            link.ok(p.Stop(), "STOP")
        tel = [x for x in lines if isinstance(x, p.TelemetryLine)]
        _say(f"board: uploaded predator.cpl to an emulator on {url} (CRC-32 {res.crc32:08X} confirmed in "
             f"{res.seconds:.2f} s), ran it 1 s: {len(tel)} telemetry lines, motors "
             f"{tel[-1].motor_left}/{tel[-1].motor_right}" if tel else "board: no telemetry")
        return {"port": url, "crc32": f"{res.crc32:08X}", "telemetry_lines": len(tel)}
    finally:
        proc.kill()
        proc.wait()
