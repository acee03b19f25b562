"""The headline experiment (docs/reality-gap.md), shortened: on both shipped realities the demo
calibrates to that reality and reports transfer ratios for both controller sets."""

from __future__ import annotations

import json
import subprocess

import pytest

from bench.realities import read_reality

from ..conftest import gapbench_cmd


@pytest.mark.slow
@pytest.mark.parametrize("reality", ["thesis-like", "benign"])
def test_the_experiment_calibrates_to_each_reality_and_reports_transfer(tmp_path, reality):
    out = tmp_path / reality
    r = subprocess.run(gapbench_cmd() + ["demo", "--reality", reality, "--out", str(out), "--generations", "40",
                                         "--trials", "2", "--sim-trials", "8"],
                       capture_output=True, text=True, timeout=3000)
    assert r.returncode == 0, r.stderr[-2000:]
    s = json.loads((out / "summary.json").read_text())
    real = read_reality(reality)
    fitted = s["fitted_envelope"]
    assert abs(fitted["ir_max_range_cm"] - real.ir_max_range_cm.estimate) <= 0.1 * real.ir_max_range_cm.estimate
    assert abs(fitted["ir_latency_s"] - real.ir_latency_s.estimate) <= 0.05  # the profile's mean sample age
    # the headline ratio, recomputed from each trial's own score.json (bench fitness over the mean
    # of its simulated contests, summed over species): the summary must say what the trials say
    for name, ctl in s["controllers"].items():
        scores = [json.loads((out / "scores" / f"{name}-{k}" / "score.json").read_text()) for k in range(2)]
        bench = sum(sc["real"]["fitness"][sp] for sc in scores for sp in ("predator", "prey")) / 2
        sim = sum(sc["sim"]["fitness"][sp]["mean"] for sc in scores for sp in ("predator", "prey")) / 2
        assert sim > 0 and ctl["transfer_ratio_total"] == pytest.approx(bench / sim, abs=1e-4)
        lo, hi = ctl["ci95"]["transfer_ratio_total"]
        assert lo <= ctl["transfer_ratio_total"] <= hi
