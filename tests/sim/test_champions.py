"""Champions by master tournament (sim.evolve.champions).

Truth: the final fitness form's definition (thesis Tables 3.8 / 3.9, thesis-facts) applied to
robots whose networks output constant words. A predator that never moves, against prey that
never move, never gets closer, never moves and never catches: its fitness is exactly 0 in
every contest. A predator that drives forward moves more than 0.5 cm in its first second, so
it scores at least 0.01. A standing prey that is never caught scores exactly 0.1 per second.
None of these figures comes from the code under test.
"""

from __future__ import annotations

import json
import sqlite3
import subprocess
from pathlib import Path

import pytest

from sim.config import ContestConfig
from sim.controller import FASTFORWARD, STOP
from sim.envelope import perfect_preset
from sim.evolve.champions import Candidate, pair_seed, run_candidates, select_champions, tournament
from sim.evolve.config import EvolveConfig
from sim.evolve.run import evolve
from sim.evolve.store import RunStore, genome_hash
from sim.genome.xmlio import genome_to_xml
from sim.world.engine import run_contest
from tests.conftest import gapbench_cmd
from tests.sim.test_world import PRED, PREY, constant

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)

STEPS = 50  # 5 s contests
CFG = ContestConfig(steps=STEPS)


def cand(genome, idx: int, gen: int = 0) -> Candidate:
    return Candidate(gen, idx, genome_hash(genome_to_xml(genome)), genome, None)


STILL_PRED, FORWARD_PRED = constant(PRED, STOP, STOP), constant(PRED, FASTFORWARD, FASTFORWARD)
STILL_PREY = constant(PREY, STOP, STOP)


def test_a_still_predator_scores_zero_and_a_moving_one_wins() -> None:
    env = perfect_preset()
    preds = [cand(STILL_PRED, 0), cand(FORWARD_PRED, 1)]
    prey = [cand(STILL_PREY, 0)]
    res = tournament({"predator": preds, "prey": prey}, {"predator": preds, "prey": prey}, CFG, (env, env),
                     repeats=4, run_seed=3)
    still, forward = res["predator"]
    assert still.mean == 0.0 and still.se == 0.0 and still.contests == 4
    assert forward.mean >= 0.01 and forward.contests == 4
    (prey_row,) = res["prey"]
    # the still prey met the still predator 4 times (0.1 a second, never caught) and the mover 4 times
    assert prey_row.contests == 8


def test_standings_equal_contests_run_one_by_one_with_the_documented_seeds() -> None:
    """Truth: sim.world.engine.run_contest, one contest at a time (not the batched executor),
    on the seeds pair_seed gives; a standing is the plain mean of those fitnesses."""
    env = perfect_preset()
    preds = [cand(FORWARD_PRED, 0)]
    prey = [cand(STILL_PREY, 0), cand(constant(PREY, FASTFORWARD, STOP), 1)]
    res = tournament({"predator": preds, "prey": prey}, {"predator": preds, "prey": prey}, CFG, (env, env),
                     repeats=2, run_seed=11)
    by_hand = [run_contest(FORWARD_PRED, o.genome, CFG, (env, env), pair_seed(11, r, preds[0].hash, o.hash))
               for r in range(2) for o in prey]
    assert res["predator"][0].mean == pytest.approx(sum(x.fitness.predator for x in by_hand) / 4, abs=1e-9)
    for row, o in zip(res["prey"], prey, strict=True):
        mine = [x.fitness.prey for x, (r, p) in zip(by_hand, [(r, p) for r in range(2) for p in prey]) if p is o]
        assert row.mean == pytest.approx(sum(mine) / 2, abs=1e-9)
    still = res["prey"][0]
    if still.catch_rate == 0:
        assert still.mean == pytest.approx(0.1 * STEPS / 10, abs=1e-9)


@pytest.fixture(scope="module")
def still_favoured_run(tmp_path_factory) -> Path:
    """A real one-generation run (its last generation is the initial one) whose predators are a
    still one and a forward one; its record
    of the generation's best predator is then set to the still one, as a lucky contest can
    make it (the stored best is one contest's score)."""
    d = tmp_path_factory.mktemp("champ") / "run"
    env = perfect_preset()
    cfg = EvolveConfig(population=2, generations=1, seed=4, contest=CFG)
    evolve(cfg, d, (env, env), workers=1,
           initial={"predator": [FORWARD_PRED, STILL_PRED], "prey": [STILL_PREY, STILL_PREY]})
    db = sqlite3.connect(d / "run.sqlite")
    (summary,) = db.execute("SELECT summary FROM generations WHERE gen = 0").fetchone()
    doc = json.loads(summary)
    last = [r[0] for r in db.execute("SELECT hash FROM individuals WHERE gen = 0 AND species = 'predator' "
                                     "ORDER BY idx")]
    still = genome_hash(genome_to_xml(STILL_PRED))
    doc["best_idx"]["predator"] = last.index(still)
    db.execute("UPDATE generations SET summary = ? WHERE gen = 0", (json.dumps(doc),))
    db.commit()
    db.close()
    return d


def test_the_selection_is_not_swayed_by_a_lucky_stored_best(still_favoured_run: Path) -> None:
    sel = select_champions(still_favoured_run, repeats=2, hall=1, history=1)
    champ = sel.champions["predator"]
    assert champ.candidate.hash == genome_hash(genome_to_xml(FORWARD_PRED))
    assert champ.mean == max(s.mean for s in sel.standings["predator"]) and champ.mean >= 0.01
    for s in sel.standings["predator"]:
        if s.candidate.hash == genome_hash(genome_to_xml(STILL_PRED)):
            assert s.mean == 0.0
    doc = sel.to_json()
    assert doc["format"] == "gapbench.champions/1" and doc["generation"] == 0
    assert sel.one_contest["predator"].candidate.hash == genome_hash(genome_to_xml(STILL_PRED))
    assert {c["hash"] for c in doc["species"]["predator"]["candidates"]} <= {
        genome_hash(genome_to_xml(g)) for g in (STILL_PRED, FORWARD_PRED)}
    assert select_champions(still_favoured_run, repeats=2, hall=1, history=1).to_json() == doc  # reproducible


def test_candidates_and_opponents_hold_each_genome_once(tmp_path: Path) -> None:
    env = perfect_preset()
    cfg = EvolveConfig(population=4, generations=5, seed=2, contest=ContestConfig(steps=20))
    evolve(cfg, tmp_path / "r", (env, env), workers=1)
    cands, opps, last = run_candidates(tmp_path / "r", hall=3, history=4)
    assert last == 4
    store = RunStore(tmp_path / "r")
    try:
        rows = store.summaries()
        for s in ("predator", "prey"):
            last_hashes = {h for h, _, _ in store.population(4, s)}
            for group in (cands[s], opps[s]):
                hashes = [c.hash for c in group]
                assert len(hashes) == len(set(hashes))
                assert last_hashes <= set(hashes)
            hall = {store.population(g, s)[summary["best_idx"][s]][0] for g, summary, _ in rows[1:4]}
            assert {c.hash for c in cands[s]} == last_hashes | hall
            assert all(c.gen < 4 for c in opps[s] if c.hash not in last_hashes)
    finally:
        store.close()


def test_runs_champions_writes_the_champions_and_refuses_bad_arguments(still_favoured_run: Path,
                                                                       tmp_path: Path) -> None:
    out = tmp_path / "ch"
    r = subprocess.run(gapbench_cmd() + ["runs", "champions", str(still_favoured_run), "--out", str(out),
                                         "--hall", "1", "--history", "1"], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    assert (out / "predator.xml").read_bytes() == genome_to_xml(FORWARD_PRED)
    doc = json.loads((out / "champions.json").read_text())
    assert doc["species"]["predator"]["champion"]["mean"] >= 0.01
    assert "one-contest best" in r.stdout
    # two predators and one prey genome (the two still prey are one genome), one contest each way shared:
    # 2 x 1 pairs for the predators, 1 x 2 for the prey, 2 distinct pairs, 2 repeats
    assert "playing 4 contests: 2 + 1 candidates against 1 + 2 opponents, 2 a pair on 1 worker(s)" in r.stderr
    for args, needle in ((["--repeats", "0"], "--repeats"), (["--envelope", str(tmp_path / "none.json")],
                                                            "none.json")):
        bad = subprocess.run(gapbench_cmd() + ["runs", "champions", str(still_favoured_run), "--out",
                                               str(tmp_path / "x"), *args], capture_output=True, text=True,
                             timeout=120)
        assert bad.returncode != 0 and needle in bad.stderr
        assert bad.stderr.strip().count("\n") == 0 and "Traceback" not in bad.stderr
    missing = subprocess.run(gapbench_cmd() + ["runs", "champions", str(tmp_path / "nowhere"), "--out",
                                               str(tmp_path / "y")], capture_output=True, text=True, timeout=120)
    assert missing.returncode != 0 and "no run store" in missing.stderr and "Traceback" not in missing.stderr
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()
