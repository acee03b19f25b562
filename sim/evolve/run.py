"""A co-evolution run: initialise or resume from the store, evaluate, breed, commit, repeat."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sim.envelope import Envelope, parse_envelope
from sim.evolve.config import EvolveConfig, evolve_config_from_dict
from sim.evolve.executors import envelopes_json, make_executor
from sim.evolve.ga import SPECIES, Pairing, Ref, best_index, breed, contest_seed, fitness_of, pairings
from sim.evolve.store import STORE_NAME, ContestRow, RunStore, StoreError, genome_hash
from sim.files import write_atomic
from sim.genome.generate import random_genome
from sim.genome.model import Genome
from sim.genome.xmlio import genome_to_xml, parse_genome

Progress = Callable[[dict[str, Any]], None]


@dataclass(frozen=True)
class RunInfo:
    """What a finished (or stopped) run did."""

    run_dir: Path
    first_generation: int
    last_generation: int
    contests: int
    seconds: float


def stored_config(store: RunStore) -> tuple[EvolveConfig, tuple[Envelope, Envelope]]:
    """The configuration and envelopes a run was started with."""
    doc = store.meta("config")
    envs = store.meta("envelopes")
    if doc is None or envs is None:
        raise StoreError(f"{store.path}: the run was never initialised (no config stored)")
    ev = {k: v for k, v in doc.items() if k not in ("mutation", "contest")}
    cfg = evolve_config_from_dict({"evolve": ev, "mutation": doc["mutation"], "contest": doc["contest"]},
                                  str(store.path))
    return cfg, (parse_envelope(json.dumps(envs[0]), f"{store.path} (predator envelope)"),
                 parse_envelope(json.dumps(envs[1]), f"{store.path} (prey envelope)"))


def _export_best(run_dir: Path, gen: int, species: str, xml: bytes, tagged: bool) -> None:
    best = run_dir / "best"
    best.mkdir(exist_ok=True)
    write_atomic(best / f"{species}.xml", xml)
    if tagged:
        write_atomic(best / f"{species}-gen{gen:05d}.xml", xml)


def evolve(cfg: EvolveConfig | None, run_dir: str | Path, envelopes: tuple[Envelope, Envelope] | None = None, *,
           resume: bool = False, generations: int | None = None, executor: str = "local",
           workers: int | None = None, address: str | None = None, progress: Progress | None = None,
           initial: dict[str, list[Genome]] | None = None) -> RunInfo:
    """Start a run in run_dir (which must not hold one) or resume the one there.

    A resumed run uses its stored configuration and envelopes; `generations` may extend it.
    Every contest's seed derives from (run seed, generation, contest), and the GA's random
    state is committed with each generation, so a resumed run ends bit-identical to an
    uninterrupted one, whatever the executor or the number of workers. `initial` replaces the
    random generation 0 of a new run (each species' list must have `population` genomes).
    """
    run_dir = Path(run_dir)
    if resume:
        store = RunStore(run_dir)
        last = store.last_generation()
        if last is None:
            store.close()
            raise StoreError(f"{store.path}: the run was stopped before its first commit; there is nothing "
                             "to resume (start it again)")
        cfg, envelopes = stored_config(store)
    else:
        if cfg is None or envelopes is None:
            raise ValueError("a new run needs a config and envelopes")
        if (run_dir / STORE_NAME).exists():
            old = RunStore(run_dir)
            started = old.last_generation() is not None
            old.close()
            if started:
                raise StoreError(f"{run_dir / STORE_NAME}: a run exists here (resume it, or start in another "
                                 "directory)")
            for suffix in ("", "-wal", "-shm"):  # killed before its first commit: nothing to keep
                (run_dir / (STORE_NAME + suffix)).unlink(missing_ok=True)
        run_dir.mkdir(parents=True, exist_ok=True)
        store = RunStore(run_dir, create=True)
        rng = np.random.default_rng(cfg.seed)
        if initial is not None:
            if any(len(initial.get(s, [])) != cfg.population for s in SPECIES):
                raise ValueError(f"initial populations need {cfg.population} genomes per species")
            pop0 = {s: [genome_to_xml(g) for g in initial[s]] for s in SPECIES}
        else:
            pop0 = {s: [genome_to_xml(random_genome(rng, s, n_hidden=cfg.hidden, hall=cfg.hall))
                        for _ in range(cfg.population)] for s in SPECIES}
        store.initialise({"config": cfg.to_dict(), "envelopes": [envelopes[0].to_json(), envelopes[1].to_json()],
                          "seed": cfg.seed}, pop0, rng.bit_generator.state)
        last = -1
    total = generations if generations is not None else cfg.generations
    ex = make_executor(executor, cfg.contest, envelopes_json(envelopes), workers, address)
    t_start = time.monotonic()
    first, contests_run = last + 1, 0
    try:
        rng = np.random.default_rng()
        rng.bit_generator.state = store.rng_state(last)
        pop: dict[str, list[Genome]] = {s: [parse_genome(x) for _, x, _ in store.population(last + 1, s)]
                                        for s in SPECIES}
        xml_of: dict[str, list[bytes]] = {s: [x for _, x, _ in store.population(last + 1, s)] for s in SPECIES}
        hof: list[tuple[Ref, Ref]] = []
        for g, summary, _ in store.summaries():
            hof.append((Ref(g, "predator", summary["best_idx"]["predator"]),
                        Ref(g, "prey", summary["best_idx"]["prey"])))
        for gen in range(last + 1, total):
            t0 = time.monotonic()
            elite = (hof[-1][0].idx, hof[-1][1].idx) if hof else None
            pairs = pairings(cfg, gen, rng, elite, hof)

            tasks = [(_genome(p.pred, gen, pop, store), _genome(p.prey, gen, pop, store),
                      contest_seed(cfg.seed, gen, p.k)) for p in pairs]
            t_eval = time.monotonic()
            outcomes = ex.run(tasks)
            t_eval = time.monotonic() - t_eval
            fit = fitness_of(pairs, [(o[3], o[4]) for o in outcomes], gen, cfg.population)
            nxt = {s: breed(pop[s], fit[s], cfg, rng) for s in SPECIES}
            nxt_xml = {s: [genome_to_xml(g) for g in nxt[s]] for s in SPECIES}
            best = {s: best_index(fit[s]) for s in SPECIES}
            summary = _summary(pairs, outcomes, fit, best, xml_of)
            rows = [ContestRow(gen, p.k, (p.pred.gen, p.pred.idx), (p.prey.gen, p.prey.idx), p.counts_for, t[2],
                               bool(o[0]), o[1], int(o[2]), float(o[3]), float(o[4]))
                    for p, t, o in zip(pairs, tasks, outcomes)]
            store.finish_generation(gen, rows, {s: list(fit[s]) for s in SPECIES}, nxt_xml,
                                    rng.bit_generator.state, summary)
            contests_run += len(tasks)
            last_gen = gen == total - 1
            for s in SPECIES:
                if last_gen or (cfg.export_every and (gen + 1) % cfg.export_every == 0):
                    _export_best(run_dir, gen, s, xml_of[s][best[s]], tagged=not last_gen or bool(cfg.export_every))
            hof.append((Ref(gen, "predator", best["predator"]), Ref(gen, "prey", best["prey"])))
            pop, xml_of = nxt, nxt_xml
            if progress is not None:
                progress({"gen": gen, "generations": total, "contests": len(tasks), "seconds": time.monotonic() - t0,
                          "evaluate_s": t_eval, "chunk_s": list(getattr(ex, "chunk_seconds", [])),
                          "elapsed_s": time.monotonic() - t_start, "done": gen - first + 1,
                          "todo": total - first, **summary})
    finally:
        ex.close()
        store.close()
    return RunInfo(run_dir, first, total - 1, contests_run, time.monotonic() - t_start)


def _genome(ref: Ref, gen: int, current: dict[str, list[Genome]], store: RunStore) -> Genome:
    """An individual: this generation's from memory, earlier ones from the store."""
    if ref.gen == gen:
        return current[ref.species][ref.idx]
    return parse_genome(store.genome_xml(ref.gen, ref.species, ref.idx))


def _summary(pairs: list[Pairing], outcomes: list, fit: dict[str, np.ndarray], best: dict[str, int],
             xml_of: dict[str, list[bytes]]) -> dict[str, Any]:
    return {
        "best": {s: float(fit[s][best[s]]) for s in SPECIES},
        "mean": {s: float(np.mean(fit[s])) for s in SPECIES},
        "best_idx": best,
        "catches": int(sum(1 for o in outcomes if o[0])),
        "contests": len(pairs),
        "hashes": {s: [genome_hash(x) for x in xml_of[s]] for s in SPECIES},
    }
