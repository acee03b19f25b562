"""The run store: one SQLite file (WAL) per run directory; each generation is one transaction.

Tables: `meta` (format, config, envelopes, seed), `generations` (a row per finished
generation with the GA's random state for the next one and a summary; row -1 is the
initialisation), `individuals` (genome XML and hash, fitness once evaluated), `contests`
(pairing, seed, outcome, fitnesses). The individuals of generation g + 1 are written in the
same transaction that finishes generation g, so a run killed at any moment resumes from a
complete state and loses at most the generation in progress.
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sim.errors import SimError

STORE_FORMAT = "gapbench.run/1"
STORE_NAME = "run.sqlite"

SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS generations (
    gen INTEGER PRIMARY KEY, rng_state TEXT NOT NULL, summary TEXT NOT NULL, finished_at REAL NOT NULL);
CREATE TABLE IF NOT EXISTS individuals (
    gen INTEGER NOT NULL, species TEXT NOT NULL, idx INTEGER NOT NULL, hash TEXT NOT NULL, xml BLOB NOT NULL,
    fitness REAL, PRIMARY KEY (gen, species, idx));
CREATE TABLE IF NOT EXISTS contests (
    gen INTEGER NOT NULL, k INTEGER NOT NULL, pred_gen INTEGER NOT NULL, pred_idx INTEGER NOT NULL,
    prey_gen INTEGER NOT NULL, prey_idx INTEGER NOT NULL, counts_for TEXT NOT NULL, seed INTEGER NOT NULL,
    caught INTEGER NOT NULL, catch_time_s REAL, steps INTEGER NOT NULL, fit_pred REAL NOT NULL,
    fit_prey REAL NOT NULL, PRIMARY KEY (gen, k));
"""


class StoreError(SimError, RuntimeError):
    """A missing, foreign or damaged run store; the message names the file."""


def genome_hash(xml: bytes) -> str:
    """A short content hash of a genome document."""
    return hashlib.sha256(xml).hexdigest()[:16]


@dataclass(frozen=True)
class ContestRow:
    """A stored contest."""

    gen: int
    k: int
    pred: tuple[int, int]
    prey: tuple[int, int]
    counts_for: tuple[str, ...]
    seed: int
    caught: bool
    catch_time_s: float | None
    steps: int
    fit_pred: float
    fit_prey: float


class RunStore:
    """Open (or create) the store of a run directory."""

    def __init__(self, run_dir: str | Path, *, create: bool = False):
        self.dir = Path(run_dir)
        self.path = self.dir / STORE_NAME
        if not create and not self.path.exists():
            raise StoreError(f"{self.path}: no run store here (no run was started in {self.dir})")
        try:
            self.db = sqlite3.connect(self.path, isolation_level=None)
            self.db.execute("PRAGMA journal_mode=WAL")
            self.db.execute("PRAGMA synchronous=NORMAL")
            self.db.executescript(SCHEMA)
            fmt = self.meta("format")
        except sqlite3.DatabaseError as exc:
            raise StoreError(f"{self.path}: not a usable run store: {exc}") from None
        if fmt is None and create:
            self.db.execute("INSERT INTO meta VALUES ('format', ?)", (json.dumps(STORE_FORMAT),))
        elif fmt != STORE_FORMAT:
            raise StoreError(f"{self.path}: field meta.format = {fmt!r}: not a {STORE_FORMAT} store")

    def close(self) -> None:
        """Close the database."""
        self.db.close()

    # --- meta ---------------------------------------------------------------------------------
    def meta(self, key: str) -> Any:
        """A stored meta value (JSON-decoded), or None."""
        row = self.db.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        return None if row is None else json.loads(row[0])

    # --- writing --------------------------------------------------------------------------------
    def initialise(self, meta: dict[str, Any], population: dict[str, list[bytes]], rng_state: Any) -> None:
        """Run start: meta, generation 0's individuals and the random state (generation row -1)."""
        with self._transaction():
            for key, value in meta.items():
                self.db.execute("INSERT OR REPLACE INTO meta VALUES (?, ?)", (key, json.dumps(value)))
            self._individuals(0, population)
            self.db.execute("INSERT INTO generations VALUES (-1, ?, ?, strftime('%s','now'))",
                            (json.dumps(rng_state), json.dumps({"initialised": True})))

    def finish_generation(self, gen: int, contests: list[ContestRow], fitness: dict[str, list[float]],
                          next_population: dict[str, list[bytes]] | None, rng_state: Any,
                          summary: dict[str, Any]) -> None:
        """One transaction: the generation's contests and fitness, the next population, the random state."""
        with self._transaction():
            self.db.executemany(
                "INSERT INTO contests VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?)",
                [(c.gen, c.k, c.pred[0], c.pred[1], c.prey[0], c.prey[1], ",".join(c.counts_for), c.seed,
                  int(c.caught), c.catch_time_s, c.steps, c.fit_pred, c.fit_prey) for c in contests])
            for species, values in fitness.items():
                self.db.executemany("UPDATE individuals SET fitness = ? WHERE gen = ? AND species = ? AND idx = ?",
                                    [(float(v), gen, species, i) for i, v in enumerate(values)])
            if next_population is not None:
                self._individuals(gen + 1, next_population)
            self.db.execute("INSERT INTO generations VALUES (?, ?, ?, strftime('%s','now'))",
                            (gen, json.dumps(rng_state), json.dumps(summary)))

    def _individuals(self, gen: int, population: dict[str, list[bytes]]) -> None:
        rows = [(gen, species, i, genome_hash(xml), xml, None)
                for species, xmls in population.items() for i, xml in enumerate(xmls)]
        self.db.executemany("INSERT OR REPLACE INTO individuals VALUES (?,?,?,?,?,?)", rows)

    def _transaction(self) -> _Tx:
        return _Tx(self.db)

    # --- reading --------------------------------------------------------------------------------
    def last_generation(self) -> int | None:
        """The last finished generation (-1: initialised only), or None for an empty store."""
        row = self.db.execute("SELECT MAX(gen) FROM generations").fetchone()
        return None if row[0] is None else int(row[0])

    def rng_state(self, gen: int) -> dict:
        """The GA's random state stored when generation `gen` finished."""
        row = self.db.execute("SELECT rng_state FROM generations WHERE gen = ?", (gen,)).fetchone()
        if row is None:
            raise StoreError(f"{self.path}: generation {gen} is not finished")
        return json.loads(row[0])

    def population(self, gen: int, species: str) -> list[tuple[str, bytes, float | None]]:
        """(hash, xml, fitness) of a generation's individuals, by index."""
        rows = self.db.execute("SELECT hash, xml, fitness FROM individuals WHERE gen = ? AND species = ? "
                               "ORDER BY idx", (gen, species)).fetchall()
        return [(h, bytes(x), f) for h, x, f in rows]

    def summaries(self) -> list[tuple[int, dict[str, Any], float]]:
        """(generation, summary, finished_at) of every finished generation, in order."""
        rows = self.db.execute("SELECT gen, summary, finished_at FROM generations WHERE gen >= 0 ORDER BY gen")
        return [(g, json.loads(s), t) for g, s, t in rows.fetchall()]

    def contests(self, gen: int) -> list[ContestRow]:
        """A generation's stored contests, by k."""
        rows = self.db.execute("SELECT * FROM contests WHERE gen = ? ORDER BY k", (gen,)).fetchall()
        return [ContestRow(r[0], r[1], (r[2], r[3]), (r[4], r[5]), tuple(r[6].split(",")), r[7], bool(r[8]), r[9],
                           r[10], r[11], r[12]) for r in rows]

    def genome_xml(self, gen: int, species: str, idx: int) -> bytes:
        """One stored genome."""
        row = self.db.execute("SELECT xml FROM individuals WHERE gen = ? AND species = ? AND idx = ?",
                              (gen, species, idx)).fetchone()
        if row is None:
            raise StoreError(f"{self.path}: no {species} {idx} in generation {gen}")
        return bytes(row[0])

    def dump(self) -> dict[str, Any]:
        """Everything but wall-clock times, for comparing runs."""
        out: dict[str, Any] = {}
        for table, order in (("individuals", "gen, species, idx"), ("contests", "gen, k")):
            out[table] = self.db.execute(f"SELECT * FROM {table} ORDER BY {order}").fetchall()
        out["generations"] = self.db.execute("SELECT gen, rng_state, summary FROM generations ORDER BY gen").fetchall()
        return out


class _Tx:
    """BEGIN IMMEDIATE ... COMMIT, or ROLLBACK on an exception."""

    def __init__(self, db: sqlite3.Connection):
        self.db = db

    def __enter__(self) -> None:
        self.db.execute("BEGIN IMMEDIATE")

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        self.db.execute("COMMIT" if exc_type is None else "ROLLBACK")
