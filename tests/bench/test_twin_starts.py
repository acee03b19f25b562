"""The demo starts the next controller set's twin while the last trial of a set is scored
(bench.demo.TwinStarts); the next set takes that twin instead of starting its own.

Truth: the processes themselves. A twin taken is the very process started ahead (its pid), and
answers for the robots it was asked for (its /state); one started ahead for other robots is
stopped and a new one started; one never taken is stopped when the demo's round ends, and a
twin started without being asked ahead is a new process. The order of a round's sets is the
one docs/reality-gap.md gives (the fitted set, the perfect set, then the two cross-plays)."""

from __future__ import annotations

from pathlib import Path

from bench.demo import QUICK, TwinStarts, _twin_kwargs, round_sets
from tests.conftest import DATA

CHAMPS = {"predator": DATA / "standard-predator-20.xml", "prey": DATA / "standard-prey-20.xml"}


def test_a_twin_started_ahead_is_the_one_taken(tmp_path: Path) -> None:
    ahead = _twin_kwargs(tmp_path, "thesis-like", "perfect", CHAMPS, QUICK, 5)
    with TwinStarts() as starts:
        starts.begin(ahead)
        starts.begin(ahead)  # asked twice: started once
        assert len(starts.pending) == 1
        first = starts.pending[str(ahead["lab_out"])][1].result()
        twin = starts.take(ahead)
        assert twin is first and twin.proc.poll() is None
        assert set(twin.state()["robots"]) == {"pred", "prey"}
        other = dict(ahead, seed=6)  # the same set's lab file, other arguments: not the twin started ahead
        starts.begin(ahead)
        stale = starts.pending[str(ahead["lab_out"])][1].result()
        fresh = starts.take(other)
        assert fresh is not stale and stale.proc.poll() is not None and fresh.proc.poll() is None
        left = _twin_kwargs(tmp_path, "thesis-like", "cross-fitted-predator", CHAMPS, QUICK, 5)
        starts.begin(left)
        never = starts.pending[str(left["lab_out"])][1].result()
        assert never.proc.poll() is None
        for t in (twin, fresh):
            t.close()
    assert never.proc.poll() is not None  # stopped with the round
    assert starts.pending == {}


def test_a_rounds_sets_in_bench_order() -> None:
    a = {"predator": Path("fa.xml"), "prey": Path("fb.xml")}
    b = {"predator": Path("pa.xml"), "prey": Path("pb.xml")}
    order = round_sets({"fitted": a, "perfect": b}, "-round2")
    assert [n for n, _ in order] == ["fitted-round2", "perfect-round2", "cross-fitted-predator-round2",
                                     "cross-perfect-predator-round2"]
    assert order[2][1] == {"predator": a["predator"], "prey": b["prey"]}
    assert order[3][1] == {"predator": b["predator"], "prey": a["prey"]}
