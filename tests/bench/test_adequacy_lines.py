"""The replay check's lines for a terminal (bench.adequacy.briefly): the calibration scripts'
verdicts one by one, the contest recordings' in one line with their count.

Truth: verdict lines and recordings written here, counted by hand."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import pytest

from bench.adequacy import Divergence, briefly, verdicts

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)


def _rows(name: str, robot: str, cm_1s: float, cm_5s: float) -> list[Divergence]:
    return [Divergence(name, robot, 1.0, 10, cm_1s, cm_1s, 1.0), Divergence(name, robot, 5.0, 10, cm_5s, cm_5s, 1.0)]


def test_contest_verdicts_are_counted_in_one_line_and_script_verdicts_kept() -> None:
    cal = SimpleNamespace(recordings=[
        SimpleNamespace(path=Path("/r/calibration-motor-steps"), protocol="motor-steps"),
        SimpleNamespace(path=Path("/r/contest-fitted-0"), protocol="contest"),
        SimpleNamespace(path=Path("/r/contest-fitted-1"), protocol="contest")])
    rows = (_rows("calibration-motor-steps", "pred", 4.0, 5.0) + _rows("calibration-motor-steps", "prey", 0.5, 2.0)
            + _rows("contest-fitted-0", "pred", 5.0, 30.0) + _rows("contest-fitted-0", "prey", 0.5, 12.0)
            + _rows("contest-fitted-1", "pred", 0.5, 11.0) + _rows("contest-fitted-1", "prey", 0.5, 1.0))
    said = verdicts(rows)
    assert len(said) == 4  # the script's pred at 1 s; the contests' pred (1 s), prey (5 s), pred (5 s)
    lines = briefly(said, rows, cal)  # type: ignore[arg-type]
    assert lines[0] == said[0] and lines[0].startswith("calibration-motor-steps:pred: ")
    assert lines[1:] == ["contest recordings: the envelope does not explain the motion of 3 of their 4 robot runs "
                         "(1 of them within 1 s); the report lists each"]
    # without contest verdicts the lines are the verdicts themselves
    calm = [r for r in rows if not r.recording.startswith("contest")]
    assert briefly(verdicts(calm), calm, cal) == verdicts(calm)  # type: ignore[arg-type]
