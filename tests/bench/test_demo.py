"""`gapbench demo` runs end to end on what exists and leaves its outputs and summary."""

from __future__ import annotations

import json
import subprocess

from ..conftest import gapbench_cmd


def test_demo_runs_and_writes_summary(tmp_path):
    out = tmp_path / "demo"
    r = subprocess.run(gapbench_cmd() + ["demo", "--out", str(out), "--quick"], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "[demo]" in r.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stages"][-4:] == ["dry-run", "contest", "evolve", "board"]
    assert summary["board"]["telemetry_lines"] >= 5
    assert summary["evolve"]["contests"] == summary["evolve"]["generations"] * summary["evolve"]["population"]
    assert (out / "run" / "run.sqlite").exists()
    contest = summary["contest"]
    assert isinstance(contest["caught"], bool) and set(contest["fitness"]) == {"predator", "prey"}
    rows = (out / "contest-trajectory.csv").read_text().splitlines()
    assert rows[0] == "t_s,robot,x_cm,y_cm,yaw_deg" and len(rows) == 1 + 2 * (contest["steps"] + 1) or contest["caught"]
    for species in ("predator", "prey"):
        assert (out / f"{species}.cpl").read_text().startswith("; Auto translated controller.")
        assert summary["cpl"][species]["dry_run_agreement"] == 1.0
        assert list((out / f"guide-{species}").glob("level-*.png"))
