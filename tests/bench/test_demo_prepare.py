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
from sim.envelope import perfect_preset, thesis_preset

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
