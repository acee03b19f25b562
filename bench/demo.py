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
    stages = "random genomes -> validate -> mirror -> build guide -> compile CPL -> dry run"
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
    summary["stages"] = ["random", "validate", "mirror", "guide", "compile", "dry-run"]
    summary["elapsed_s"] = round(time.monotonic() - t0, 2)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    _say(f"done in {summary['elapsed_s']} s; summary in {out / 'summary.json'}")
    return 0
