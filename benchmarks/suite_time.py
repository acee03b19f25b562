"""The default test suite's wall time: one pytest process (the baseline) against `make test`'s
two lanes (tests/lanes.py), measured one after the other in the same run.

    .venv/bin/python benchmarks/suite_time.py [--lanes-only] [--log DIR] [-- PYTEST-ARGS ...]

Each run is the same selection (`-m 'not slow'`, or the arguments given). Printed per run: wall
time, exit status, the tests passed, failed and skipped (pytest's summary line), and the host's
load average at the end; then the ratio of the lanes' time to the serial time. The serial run
comes first so that a machine warming up (page cache, compiled kernels) favours the baseline,
not the lanes. `--log DIR` keeps each run's whole output (DIR/serial.log, DIR/lanes.log), e.g.
with `-- --durations=40`. Last line: one JSON object with every figure.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def run(mode: str, args: list[str], log: Path | None) -> dict:
    cmd = [sys.executable, "-m", "tests.lanes"] + (["--serial"] if mode == "serial" else []) + ["--", "-q", *args]
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    t0 = time.monotonic()
    p = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    wall = time.monotonic() - t0
    if log is not None:
        (log / f"{mode}.log").write_text(p.stdout + p.stderr)
    counts = {k: 0 for k in ("passed", "failed", "skipped", "error")}
    for line in p.stdout.splitlines():
        if re.search(r"\d+ (passed|failed)", line) and (" in " in line):
            for n, k in re.findall(r"(\d+) (passed|failed|skipped|error)", line):
                counts[k] += int(n)
    failed = [ln.split()[1] for ln in p.stdout.splitlines() if ln.startswith("FAILED ")]
    return {"mode": mode, "wall_s": round(wall, 1), "exit": p.returncode, **counts, "failed_tests": failed,
            "load_avg": [round(x, 2) for x in os.getloadavg()]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lanes-only", action="store_true", help="skip the serial baseline")
    ap.add_argument("--log", type=Path, help="a directory to keep each run's output in")
    ap.add_argument("pytest_args", nargs="*", help="passed to both runs (after --)")
    a = ap.parse_args()
    if a.log is not None and not a.log.is_dir():
        ap.error(f"--log {a.log}: not a directory")
    runs = [] if a.lanes_only else [run("serial", a.pytest_args, a.log)]
    runs.append(run("lanes", a.pytest_args, a.log))
    for r in runs:
        failed = f"  FAILED {r['failed_tests']}" if r["failed"] else ""
        print(f"{r['mode']:6s} {r['wall_s']:7.1f} s  exit {r['exit']}  passed {r['passed']}  failed {r['failed']}  "
              f"skipped {r['skipped']}  load {r['load_avg']}{failed}")
    out = {"runs": runs}
    if len(runs) == 2:
        out["lanes_over_serial"] = round(runs[1]["wall_s"] / runs[0]["wall_s"], 3)
        print(f"lanes / serial: {out['lanes_over_serial']:.3f}")
    print(json.dumps(out))
    return 0 if all(r["exit"] == 0 for r in runs) else 1


if __name__ == "__main__":
    sys.exit(main())
