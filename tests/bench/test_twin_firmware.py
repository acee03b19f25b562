"""The twin's boards as the board firmware on real MicroPython (`twin up --board-runtime micropython`).

Truth: the board protocol's contract (a complete trial: verified uploads, telemetry, STOP) and
the world's own state (/state: the robots moved because the firmware's motor words drove them)."""

from __future__ import annotations

import csv
import subprocess
from pathlib import Path

import numpy as np
import pytest

from bench.twin.client import TwinProcess
from firmware_cpl.runtime import micropython_exe

from ..conftest import DATA, gapbench_cmd

GENOMES = {"pred": DATA / "standard-predator-20.xml", "prey": DATA / "standard-prey-20.xml"}


@pytest.mark.skipif(micropython_exe() is None, reason="no micropython executable")
def test_a_trial_on_firmware_boards_drives_the_twin(tmp_path: Path) -> None:
    with TwinProcess(reality="thesis-like", robots=GENOMES, lab_out=tmp_path / "lab.toml",
                     extra_args=("--board-runtime", "micropython")) as twin:
        twin.place({"pred": (80.0, 140.0, 0.0), "prey": (240.0, 140.0, 180.0)})
        before = twin.state()["robots"]
        rec = tmp_path / "rec"
        r = subprocess.run(gapbench_cmd() + ["trial", "--robot", f"pred={twin.ports['pred']}:{GENOMES['pred']}",
                                             "--robot", f"prey={twin.ports['prey']}:{GENOMES['prey']}", "--camera",
                                             twin.camera, "--lab", str(twin.lab), "--duration", "5", "--out", str(rec),
                                             "--quiet"], capture_output=True, text=True, timeout=300)
        after = twin.state()["robots"]
    assert r.returncode == 0, r.stderr[-1500:]
    rows = list(csv.DictReader((rec / "telemetry.csv").open()))
    for name in ("pred", "prey"):
        mine = [row for row in rows if row["robot"] == name]
        assert len(mine) >= 100  # 25 ms telemetry for 5 s, some lost to start-up at most
        assert len({(row["motor_left"], row["motor_right"]) for row in mine}) >= 1
    moved = [float(np.hypot(after[n][0] - before[n][0], after[n][1] - before[n][1])) for n in ("pred", "prey")]
    assert max(moved) > 10.0, moved  # the firmware's words reached the wheels
