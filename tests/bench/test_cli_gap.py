"""`gapbench gap`: a lab's figures from its score.json files, through the console script.
Truth: figures worked out by hand for a few small trials (Brier scores, ratios of means, the
paired cross-play means), and the command's contract for bad input (one line naming the file
and field, non-zero exit, nothing written)."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from tests.conftest import gapbench_cmd

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)


def _score(path: Path, bench: tuple[float, float], caught: bool, pred: list[float], prey: list[float],
           contests: list[bool]) -> str:
    """A score.json as `gapbench score` writes it (only the fields the figures read, plus a few others)."""
    doc = {"recording": str(path.parent), "sim_trials": len(pred),
           "real": {"fitness": {"predator": bench[0], "prey": bench[1]}, "caught": caught},
           "sim": {"fitness": {"predator": {"mean": sum(pred) / len(pred), "all": pred},
                               "prey": {"mean": sum(prey) / len(prey), "all": prey}},
                   "catch_rate": sum(contests) / len(contests), "caught": contests},
           "behaviour": {n: {"real": {"at_wall": 0.5}, "sim": {"at_wall": 0.25}} for n in ("pred", "prey")}}
    path.mkdir(parents=True, exist_ok=True)
    (path / "score.json").write_text(json.dumps(doc))
    return str(path)


def _gap(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(gapbench_cmd() + ["gap", *args], capture_output=True, text=True, timeout=120)


def _one_line_error(r: subprocess.CompletedProcess, *parts: str) -> None:
    assert r.returncode != 0 and "Traceback" not in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    for part in parts:
        assert part in r.stderr, r.stderr


def _round(tmp: Path, name: str, pred: dict[str, list[float]], prey: dict[str, list[float]],
           caught: dict[str, list[bool]]) -> dict[str, list[str]]:
    """Two trials of each pairing: bench fitness as given, simulated contests equal to the bench's
    fitness (ratios 1), three contests each, caught as `caught[pairing]` per trial: the bench
    catches in the first trial's first contest pattern."""
    files: dict[str, list[str]] = {}
    for pairing in ("fitted", "perfect", "cross-fitted-predator", "cross-perfect-predator"):
        files[pairing] = []
        for k in range(2):
            c = caught[pairing][k]
            files[pairing].append(_score(tmp / name / f"{pairing}-{k}", (pred[pairing][k], prey[pairing][k]), c,
                                         [pred[pairing][k]] * 3, [prey[pairing][k]] * 3, [c, c, not c]))
    return files


PRED = {"fitted": [10.0, 4.0], "perfect": [6.0, 2.0], "cross-fitted-predator": [12.0, 8.0],
        "cross-perfect-predator": [5.0, 3.0]}
PREY = {"fitted": [3.0, 7.0], "perfect": [2.0, 4.0], "cross-fitted-predator": [1.0, 5.0],
        "cross-perfect-predator": [6.0, 6.0]}
CAUGHT = {"fitted": [True, False], "perfect": [True, True], "cross-fitted-predator": [False, False],
          "cross-perfect-predator": [True, False]}


def _args(files: dict[str, list[str]]) -> list[str]:
    return [a for k, v in files.items() for a in ["--" + k, *v]]


def test_a_rounds_figures_cross_play_and_the_brier_change_from_the_round_before(tmp_path):
    """By hand: each trial's 3 contests catch as the bench did in 2 of 3, so every trial's squared
    error is (1/3)^2 and each set's Brier score 1/9. Cross-play, predator: the fitted champion
    scored 10, 4 (against the fitted prey) and 12, 8 (the perfect prey), mean 8.5; the perfect one
    5, 3 and 6, 2, mean 4: +4.5. Prey: the fitted prey 3, 7 (fitted predator) and 6, 6 (perfect
    predator), mean 5.5; the perfect prey 1, 5 and 2, 4, mean 3: +2.5. Round 2 makes the fitted
    set's first trial a miss where every contest caught: its squared error 1, Brier (1 + 1/9) / 2."""
    one = _round(tmp_path, "r1", PRED, PREY, CAUGHT)
    # the perfect set's forecast: here its trials themselves, whose simulated contests score as the bench did
    r = _gap(*_args(one), "--perfect-forecast", *one["perfect"], "--seed", "3", "--json", str(tmp_path / "gap-1.json"))
    assert r.returncode == 0, r.stderr
    doc = json.loads((tmp_path / "gap-1.json").read_text())
    assert doc["cross_play_sim"]["predator"]["difference"]["mean"] == pytest.approx(4.5)
    assert doc["cross_play_sim"]["prey"]["bench_band"]["bench"] == pytest.approx(2.5)
    assert doc["format"] == "gapbench.gap/1"
    for name in ("fitted", "perfect", "cross_fitted_predator", "cross_perfect_predator"):
        assert doc["sets"][name]["catch_brier"] == pytest.approx(1 / 9, abs=1e-4)
        assert doc["sets"][name]["transfer_ratio"] == {"predator": 1.0, "prey": 1.0}
    assert doc["sets"]["fitted"]["bench_catches"] == 1
    assert doc["sets"]["fitted"]["behaviour"]["pred"]["at_wall"]["difference"]["mean"] == pytest.approx(0.25)
    assert "touching a wall, bench / sim: pred 0.50 / 0.25 (difference +0.25" in r.stdout
    assert doc["cross_play"]["predator"]["difference"]["mean"] == pytest.approx(4.5)
    assert doc["cross_play"]["prey"]["difference"]["mean"] == pytest.approx(2.5)
    assert "cross-play on the bench, predator: fitted 8.500, perfect 4.000, difference +4.500" in r.stdout
    assert [Path(f["path"]) for f in doc["inputs"]["fitted"]] == [Path(p, "score.json").resolve()
                                                                  for p in one["fitted"]]

    # round 2: the fitted set's first trial now misses where every simulated contest caught
    two_dir = tmp_path / "r2"
    two = _round(tmp_path, "r2", PRED, PREY, CAUGHT)
    _score(two_dir / "fitted-0", (PRED["fitted"][0], PREY["fitted"][0]), False, [10.0] * 3, [3.0] * 3,
           [True, True, True])
    r = _gap("--fitted", *two["fitted"], "--perfect", *two["perfect"], "--before", str(tmp_path / "gap-1.json"),
             "--json", str(tmp_path / "gap-2.json"))
    assert r.returncode == 0, r.stderr
    change = json.loads((tmp_path / "gap-2.json").read_text())["catch_brier_change"]
    assert change["fitted"]["observed"] == pytest.approx((1 + 1 / 9) / 2 - 1 / 9, abs=1e-4)
    assert change["fitted"]["p"] < 0.05  # all contests caught: an exact simulation cannot miss there
    assert change["perfect"]["observed"] == pytest.approx(0.0, abs=1e-4)
    assert "Brier change, fitted: +0.444" in r.stdout


def test_bad_input_is_one_line_naming_the_file_and_field(tmp_path):
    one = _round(tmp_path, "r1", PRED, PREY, CAUGHT)
    out = tmp_path / "gap.json"
    _one_line_error(_gap("--json", str(out)), "at least one set")
    _one_line_error(_gap("--fitted", str(tmp_path / "nowhere")), "nowhere: no such file")
    (tmp_path / "empty").mkdir()
    _one_line_error(_gap("--fitted", str(tmp_path / "empty")), "empty/score.json: no such file")
    bad = tmp_path / "bad" / "score.json"
    bad.parent.mkdir()
    bad.write_text("{not json")
    _one_line_error(_gap("--fitted", str(bad), "--json", str(out)), str(bad), "not JSON")
    doc = json.loads(Path(one["fitted"][0], "score.json").read_text())
    doc["real"]["caught"] = "yes"
    bad.write_text(json.dumps(doc))
    _one_line_error(_gap("--fitted", str(bad)), str(bad), "field real.caught", "'yes'")
    doc["real"]["caught"] = True
    doc["sim"]["catch_rate"] = 1.5
    bad.write_text(json.dumps(doc))
    _one_line_error(_gap("--fitted", str(bad)), "field sim.catch_rate", "1.5")
    del doc["sim"]["fitness"]["prey"]
    bad.write_text(json.dumps(doc))
    _one_line_error(_gap("--fitted", str(bad)), "field sim.fitness.prey.mean is missing")
    # cross-play needs all four pairings, with as many trials as the fitted set
    _one_line_error(_gap(*_args({k: v for k, v in one.items() if k != "cross-perfect-predator"})),
                    "--cross-perfect-predator: cross-play needs both")
    short = {**one, "perfect": one["perfect"][:1]}
    _one_line_error(_gap(*_args(short), "--json", str(out)), "--perfect: 1 trials, where --fitted has 2")
    _one_line_error(_gap("--fitted", *one["fitted"], "--json", str(tmp_path / "no" / "gap.json")),
                    "does not exist")
    assert not out.exists()  # nothing written by a refused call
    # the round before's files must be the ones its figures were computed from
    before = tmp_path / "gap-1.json"
    assert _gap(*_args(one), "--json", str(before)).returncode == 0
    changed = Path(one["fitted"][1], "score.json")
    changed.write_text(changed.read_text().replace('"caught": false', '"caught": true', 1))
    _one_line_error(_gap("--fitted", *one["fitted"], "--before", str(before)), str(changed),
                    "changed since", "sha256")
    before.write_text(json.dumps({"format": "other"}))
    _one_line_error(_gap("--fitted", *one["fitted"], "--before", str(before)), "field format")
