"""Champions chosen by a tournament, not by one contest.

A generation's stored fitness is each individual's score in the contest (or few) it played in
that generation, against an opponent drawn at random and from a start drawn at random. Under
a noisy envelope that score is mostly luck: the individual with the best one is seldom the
best against the other species in general. Here every candidate plays every opponent of the
other species' last generation, `repeats` times from different starts (and noise draws), and
the champion is the candidate with the highest mean. Candidates are the last generation and
the bests of the `hall` generations before it; opponents are the other species' last
generation and its bests of `history` generations spread evenly over the run (a master
tournament: a champion must do well against the opponents of the whole run, not only against
the last generation it co-adapted with). Genomes repeat in a population; each list holds a
genome once.

Contest seeds derive from the run seed, the repeat and the two genomes' hashes, so a pair
plays the same contests whichever list it is in, and a selection is reproducible.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sim.config import ContestConfig
from sim.envelope import Envelope
from sim.evolve.ga import SPECIES
from sim.genome.model import Genome

SELECTION_FORMAT = "gapbench.champions/1"


@dataclass(frozen=True)
class Candidate:
    """One individual put forward: where it comes from and its genome."""

    gen: int
    idx: int
    hash: str
    genome: Genome
    stored_fitness: float | None  # its fitness in its own generation (the one-contest figure)
    xml: bytes = b""  # the stored genome document (what a champion file holds)


@dataclass(frozen=True)
class Standing:
    """A candidate's result in the tournament."""

    candidate: Candidate
    mean: float
    se: float  # standard error of the mean over its contests
    catch_rate: float
    contests: int


def pair_seed(run_seed: int, repeat: int, pred_hash: str, prey_hash: str) -> int:
    """A contest seed that depends on the run seed, the repeat and the two genomes only."""
    digest = hashlib.sha256(f"{pred_hash}:{prey_hash}".encode()).digest()
    words = [int.from_bytes(digest[i:i + 4], "little") for i in range(0, 16, 4)]
    return int(np.random.SeedSequence([run_seed, 7_000_000 + repeat, *words]).generate_state(1, np.uint64)[0]
               >> np.uint64(1))


def tournament(candidates: Mapping[str, Sequence[Candidate]], opponents: Mapping[str, Sequence[Candidate]],
               cfg: ContestConfig, envelopes: tuple[Envelope, Envelope], *, repeats: int, run_seed: int,
               workers: int | None = 1) -> dict[str, list[Standing]]:
    """Each species' candidates against the other species' opponents, `repeats` contests a pair.

    `candidates["predator"]` play `opponents["prey"]` and `candidates["prey"]` play
    `opponents["predator"]`. A pair that appears for both species is played once.
    """
    from sim.evolve.executors import LocalExecutor, envelopes_json

    if repeats < 1:
        raise ValueError("repeats must be at least 1")
    pairs: dict[tuple[str, str], tuple[Genome, Genome]] = {}
    for c in candidates["predator"]:
        for o in opponents["prey"]:
            pairs.setdefault((c.hash, o.hash), (c.genome, o.genome))
    for c in candidates["prey"]:
        for o in opponents["predator"]:
            pairs.setdefault((o.hash, c.hash), (o.genome, c.genome))
    keys = list(pairs)
    tasks = [(pairs[k][0], pairs[k][1], pair_seed(run_seed, r, *k)) for r in range(repeats) for k in keys]
    ex = LocalExecutor(cfg, envelopes_json(envelopes), workers)
    try:
        outcomes = ex.run(tasks)
    finally:
        ex.close()
    result: dict[tuple[str, str], list[tuple[bool, float, float]]] = {k: [] for k in keys}
    for o, k in zip(outcomes, [k for _ in range(repeats) for k in keys], strict=True):
        result[k].append((bool(o[0]), float(o[3]), float(o[4])))

    def standing(c: Candidate, species: str) -> Standing:
        others = opponents["prey" if species == "predator" else "predator"]
        rows = [x for o in others for x in result[(c.hash, o.hash) if species == "predator" else (o.hash, c.hash)]]
        f = np.array([x[1] if species == "predator" else x[2] for x in rows])
        se = float(f.std(ddof=1) / np.sqrt(len(f))) if len(f) > 1 else 0.0
        return Standing(c, float(f.mean()), se, float(np.mean([x[0] for x in rows])), len(f))

    return {s: [standing(c, s) for c in candidates[s]] for s in SPECIES}


def best(standings: Sequence[Standing]) -> Standing:
    """The highest mean; among equals the first (the latest generation's lowest index comes first)."""
    return max(standings, key=lambda s: s.mean)  # max keeps the first of equals


def run_candidates(run_dir: str | Path, hall: int, history: int = 0) -> tuple[
        dict[str, list[Candidate]], dict[str, list[Candidate]], int]:
    """A run's candidates and opponents per species, and its last generation.

    Candidates: the last generation, then the bests of the `hall` generations before it, latest
    first. Opponents: the last generation, then the bests of `history` generations spread evenly
    from the first to the one before the last. Each list holds a genome once.
    """
    from sim.evolve.store import RunStore, StoreError
    from sim.genome.xmlio import parse_genome

    store = RunStore(run_dir)
    try:
        rows = store.summaries()
        if not rows:
            raise StoreError(f"{store.path}: no finished generation to choose champions from")
        last = rows[-1][0]

        def bests(picked: Sequence[tuple[int, dict[str, Any], float]], s: str, seen: set[str]) -> list[Candidate]:
            out = []
            for g, summary, _ in picked:
                i = summary["best_idx"][s]
                h, x, f = store.population(g, s)[i]
                if h not in seen:
                    seen.add(h)
                    out.append(Candidate(g, i, h, parse_genome(x, f"{store.path} generation {g} {s} {i}"), f, x))
            return out

        earlier = rows[:-1]
        spread = ([earlier[int(k)] for k in np.unique(np.linspace(0, len(earlier) - 1, history).round().astype(int))]
                  if history > 0 and earlier else [])
        candidates: dict[str, list[Candidate]] = {}
        opponents: dict[str, list[Candidate]] = {}
        for s in SPECIES:
            own: list[Candidate] = []
            seen: set[str] = set()
            for i, (h, x, f) in enumerate(store.population(last, s)):
                if h not in seen:
                    seen.add(h)
                    own.append(Candidate(last, i, h, parse_genome(x, f"{store.path} generation {last} {s} {i}"), f,
                                         x))
            candidates[s] = own + bests(list(reversed(earlier[max(0, len(earlier) - hall):])) if hall > 0 else [], s,
                                        set(seen))
            opponents[s] = own + bests(spread, s, set(seen))
    finally:
        store.close()
    return candidates, opponents, last


@dataclass(frozen=True)
class Selection:
    """The champions of a run and how they were chosen."""

    champions: dict[str, Standing]
    one_contest: dict[str, Standing]  # the last generation's best by its stored fitness, as it did here
    standings: dict[str, list[Standing]]
    generation: int
    repeats: int
    hall: int
    history: int
    opponents: dict[str, int]

    def to_json(self) -> dict[str, Any]:
        """The selection as a JSON document (`gapbench.champions/1`)."""

        def row(s: Standing) -> dict[str, Any]:
            c = s.candidate
            return {"generation": c.gen, "index": c.idx, "hash": c.hash, "stored_fitness": c.stored_fitness,
                    "mean": round(s.mean, 6), "se": round(s.se, 6), "catch_rate": round(s.catch_rate, 6),
                    "contests": s.contests}

        return {"format": SELECTION_FORMAT, "generation": self.generation, "repeats": self.repeats,
                "hall": self.hall, "history": self.history, "opponents": self.opponents,
                "species": {s: {"champion": row(self.champions[s]), "one_contest_best": row(self.one_contest[s]),
                                "candidates": [row(x) for x in self.standings[s]]} for s in SPECIES}}


def select_champions(run_dir: str | Path, *, repeats: int = 2, hall: int = 10, history: int = 10,
                     workers: int | None = 1, envelope: Envelope | None = None,
                     say: Callable[[str], None] | None = None) -> Selection:
    """Choose a run's champions by tournament (module docstring). `envelope`: play the contests
    in that envelope instead of the run's own (e.g. a newer calibration). `say` hears how many
    contests that is before they start."""
    from sim.evolve.run import stored_config
    from sim.evolve.store import RunStore

    store = RunStore(run_dir)
    try:
        cfg, envs = stored_config(store)
        rows = store.summaries()
    finally:
        store.close()
    if envelope is not None:
        envs = (envelope, envelope)
    candidates, opponents, last = run_candidates(run_dir, hall, history)
    if say is not None:
        pairs = {(c.hash, o.hash) for c in candidates["predator"] for o in opponents["prey"]}
        pairs |= {(o.hash, c.hash) for c in candidates["prey"] for o in opponents["predator"]}
        say(f"{len(pairs) * repeats} contests: {len(candidates['predator'])} + {len(candidates['prey'])} candidates "
            f"against {len(opponents['prey'])} + {len(opponents['predator'])} opponents, {repeats} a pair")
    standings = tournament(candidates, opponents, cfg.contest, envs, repeats=repeats, run_seed=cfg.seed,
                           workers=workers)
    chosen = {s: best(standings[s]) for s in SPECIES}
    stored_best = rows[-1][1]["best_idx"]
    one = {}
    for s in SPECIES:  # the stored best, or the earlier clone of its genome that stands for it
        store = RunStore(run_dir)
        try:
            h = store.population(last, s)[stored_best[s]][0]
        finally:
            store.close()
        one[s] = next(x for x in standings[s] if x.candidate.hash == h)
    return Selection(chosen, one, standings, last, repeats, hall, history, {s: len(opponents[s]) for s in SPECIES})


def write_selection(sel: Selection, path: Path) -> None:
    """The selection's JSON document, written atomically."""
    from sim.files import write_atomic

    write_atomic(path, (json.dumps(sel.to_json(), indent=1) + "\n").encode())
