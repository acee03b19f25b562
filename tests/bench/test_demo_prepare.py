"""The demo prepares its two controller sets side by side (bench.demo._prepare_sets): the first
in the demo's process, the other in a spawned process of its own.

Truth: the same preparation done one set after the other in this process (`_prepare`), which
is what the demo did before; evolution and the champion tournament are specified to give the
same result whatever the number of workers or processes (sim.evolve.run), so the run stores'
genomes and the champion files must be byte-identical. The error case's truth is the missing
run folder named in the one-line error."""

from __future__ import annotations

import dataclasses
import sqlite3
from pathlib import Path

import pytest

from bench.demo import QUICK, _prepare, _prepare_sets
from bench.errors import CliError
from sim.envelope import Interval, perfect_preset, thesis_preset

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)

PLAN = dataclasses.replace(QUICK, population=4, generations=3, champion_hall=1, champion_history=1)


def _stored(run_dir: Path) -> tuple[list[tuple], list[tuple]]:
    """Every individual (genome and fitness) and every contest of a run store."""
    with sqlite3.connect(f"file:{run_dir / 'run.sqlite'}?mode=ro", uri=True) as db:
        return (db.execute("select * from individuals order by gen, species, idx").fetchall(),
                db.execute("select * from contests order by gen, k").fetchall())


def test_side_by_side_gives_what_one_after_the_other_gives(tmp_path: Path) -> None:
    sets = {"fitted": thesis_preset(), "perfect": perfect_preset()}
    together = _prepare_sets(tmp_path / "a", sets, "", PLAN, 11, {}, False)
    for name, env in sets.items():
        run_dir, champs, chosen = _prepare(tmp_path / "b", name, env, PLAN, 11, None, False, 1, False)
        a_run, a_champs, a_chosen = together[name]
        assert a_run == tmp_path / "a" / "runs" / name
        assert a_chosen == chosen
        for species in ("predator", "prey"):
            assert a_champs[species].read_bytes() == champs[species].read_bytes()
        assert (tmp_path / "a" / "champions" / f"{name}.json").read_bytes() == \
            (tmp_path / "b" / "champions" / f"{name}.json").read_bytes()
        assert _stored(a_run) == _stored(run_dir)


def test_an_error_in_the_other_process_is_one_line_naming_the_set(tmp_path: Path) -> None:
    sets = {"fitted": thesis_preset(), "perfect": perfect_preset()}
    gone = tmp_path / "no-such-run"
    with pytest.raises(CliError) as err:
        _prepare_sets(tmp_path / "a", sets, "-round2", PLAN, 11, {"perfect": gone}, False)
    msg = str(err.value)
    assert msg.startswith("evolution 'perfect-round2': ") and "\n" not in msg


def test_a_resumed_evolution_says_when_this_starts_calibration_differs(tmp_path: Path, capsys) -> None:
    """Truth: the envelope stored in the run (sim.evolve.run.stored_config) against the one given
    on resume. The same envelope again (its fit record and notes aside) says nothing; one whose IR
    range moved says so in one line naming the run and the aspect that moved most."""
    env = thesis_preset()
    _prepare(tmp_path, "fitted", env, PLAN, 11, None, False, 1, False)
    capsys.readouterr()
    same = dataclasses.replace(env, fit={"note": "another calibration's record"}, unmodelled={"note": "x"})
    _prepare(tmp_path, "fitted", same, PLAN, 11, None, True, 1, False)
    assert "warning" not in capsys.readouterr().out
    moved = dataclasses.replace(env, ir_max_range_cm=Interval(60.0, 50.0, 70.0))
    _prepare(tmp_path, "fitted", moved, PLAN, 11, None, True, 1, False)
    said = [ln for ln in capsys.readouterr().out.splitlines() if "warning" in ln]
    assert len(said) == 1, said
    assert f"evolution 'fitted' goes on in the envelope it was started with ({tmp_path / 'runs' / 'fitted'}" in said[0]
    assert "most in ir.max_range_cm" in said[0]


def test_a_resumed_run_keeps_the_champions_it_chose_until_its_evolution_goes_on(tmp_path: Path, capsys) -> None:
    """Truth: the champion files an earlier start left (here made to name another candidate of the
    same selection, as a tournament run again by changed code might). A resume whose evolution was
    already done keeps them byte for byte, and its summary entry is read from them; a selection
    made before the run's last generation is stale, and the champions are chosen again."""
    import json

    env = thesis_preset()
    _prepare(tmp_path, "fitted", env, PLAN, 11, None, False, 1, False)
    sel_path = tmp_path / "champions" / "fitted.json"
    doc = json.loads(sel_path.read_text())
    pred = doc["species"]["predator"]
    other = next(c for c in pred["candidates"] if (c["generation"], c["index"]) !=
                 (pred["champion"]["generation"], pred["champion"]["index"]))
    pred["champion"] = other
    sel_path.write_text(json.dumps(doc))
    xml = tmp_path / "champions" / "fitted-predator.xml"
    xml.write_bytes(xml.read_bytes() + b"\n<!-- chosen earlier -->\n")
    before = {p.name: p.read_bytes() for p in (tmp_path / "champions").iterdir()}
    capsys.readouterr()

    _, champs, chosen = _prepare(tmp_path, "fitted", env, PLAN, 11, None, True, 1, False)
    assert {p.name: p.read_bytes() for p in (tmp_path / "champions").iterdir()} == before
    assert champs["predator"] == xml
    assert (chosen["predator"]["generation"], chosen["predator"]["index"]) == (other["generation"], other["index"])
    assert chosen["predator"]["mean"] == round(other["mean"], 4)
    assert "champions 'fitted': kept from the earlier start" in capsys.readouterr().out

    doc["generation"] = PLAN.generations - 2  # chosen before the run's last generation: stale
    sel_path.write_text(json.dumps(doc))
    _prepare(tmp_path, "fitted", env, PLAN, 11, None, True, 1, False)
    assert json.loads(sel_path.read_text())["generation"] == PLAN.generations - 1  # again, at the last
    assert b"chosen earlier" not in xml.read_bytes()


def test_the_plans_yaw_gain_range_reaches_the_evolution_and_the_scores(tmp_path: Path) -> None:
    """`demo --kv-turn LOW HIGH` (DemoPlan.kv_turn): the set's evolution stores the range in its
    contest set-up, so its contests, its champion tournament and its replays draw from it, and
    the contests differ from the default's. Truth: the run store's own configuration, and the
    same evolution at the default gain."""
    import subprocess

    from bench.demo import sim_config
    from sim.evolve.run import stored_config
    from sim.evolve.store import RunStore
    from tests.conftest import gapbench_cmd

    ranged = dataclasses.replace(PLAN, kv_turn=[4.0, 40.0])
    assert sim_config(ranged).drive_kv_turn == (4.0, 40.0) and sim_config(PLAN).drive_kv_turn == 4.0
    env = thesis_preset()
    run_a, _, _ = _prepare(tmp_path / "a", "fitted", env, ranged, 11, None, False, 1, False)
    run_b, _, _ = _prepare(tmp_path / "b", "fitted", env, PLAN, 11, None, False, 1, False)
    store = RunStore(run_a)
    assert stored_config(store)[0].contest.drive_kv_turn == (4.0, 40.0)
    store.close()
    assert _stored(run_a)[1] != _stored(run_b)[1]
    bad = subprocess.run(gapbench_cmd() + ["demo", "--quick", "--kv-turn", "40", "4", "--out", str(tmp_path / "x")],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode != 0 and "--kv-turn 40 4" in bad.stderr and bad.stderr.strip().count("\n") == 0
    assert not (tmp_path / "x").exists()
