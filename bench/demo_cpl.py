"""Demo stage: compile each genome to CPL, check it, and dry-run it on the interpreter."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from firmware_cpl.compiler import compile_genome
from firmware_cpl.devices import StaticDevices
from firmware_cpl.interpreter import Machine, check_program
from sim.controller import COMMAND_WORDS, commands_for
from sim.genome.model import Genome


def cpl_stage(genomes: dict[str, Genome], out: Path, say: Callable[[str], None]) -> dict[str, object]:
    """Compile, check and dry-run; returns per-species figures for summary.json."""
    figures: dict[str, object] = {}
    rng = np.random.default_rng(0)
    for species, g in genomes.items():
        text = compile_genome(g, source=f"{species}.xml")
        path = out / f"{species}.cpl"
        path.write_text(text, encoding="utf-8")
        check_program(text)
        raw = rng.integers(0, 256, (200, 9))
        raw[:, 4:] = rng.integers(0, 2, (200, 5))
        expected = commands_for(g.controller, raw)
        d = StaticDevices()
        m = Machine(text, d)
        agree = 0
        for r, (left, right) in zip(raw.tolist(), expected.tolist()):
            d.set(r[:4], r[4:8], r[8])
            m.run_until_pause()
            agree += d.motors == (COMMAND_WORDS[left], COMMAND_WORDS[right])
        say(f"{species}: compiled {path} ({len(text)} bytes), checked it, dry-ran 200 loop iterations "
            f"with random readings: {agree}/200 agree with the simulator's controller")
        figures[species] = {"program": path.name, "bytes": len(text), "dry_run_agreement": agree / 200}
    return figures
