"""Where the demo's time goes: `gapbench demo` run once, its lines timed as they come, summed per phase.

    .venv/bin/python benchmarks/demo_phases.py [--rounds 2] [--full] [--out DIR] [-- DEMO OPTIONS...]

By default the quick plan (`--quick`) with two rounds, the command the 5-minute goal is set for
(docs/reality-gap.md). Each `[demo]` line is stamped with the time it arrived; a phase runs
from the line that starts it to the line that starts the next one:

- setup: the genomes, their build guides and CPL programs, up to the first calibration trial;
- calibration trials: the scripted trials on the twin (twin start, uploads, the scripts);
- calibration: tracking and fits from the recordings, the replay and the report (every round);
- preparation: evolving both controller sets and choosing their champions (every round);
- contest trials: twin starts, uploads, the trials themselves, and scoring each one.

The bench's own time (the trials' lengths) is printed beside the contest and calibration
phases, so what the host adds is the difference. Last line: one JSON object with every figure.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterable
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
GOAL_S = 300.0

PHASES = (  # (phase, the pattern of a line that starts it)
    ("calibration trials", re.compile(r"\[demo\] (twin up|calibration trial \S+: \d)")),
    ("calibration", re.compile(r"\[demo\] (calibrating from|round \d+: recalibrating)")),
    ("preparation", re.compile(r"\[demo\] fitted envelope ->")),
    ("contest trials", re.compile(r"\[demo\] contest trial '")),
    ("end", re.compile(r"\[demo\] done in")),
)
RUNNING = re.compile(r"\[demo\] running for ([0-9.]+) s")


def phase_times(lines: Iterable[tuple[float, str]]) -> tuple[dict[str, float], dict[str, float]]:
    """Seconds per phase, and the bench's own seconds (trial lengths) per phase, from stamped lines."""
    spent: dict[str, float] = {"setup": 0.0}
    bench: dict[str, float] = {"calibration trials": 0.0, "contest trials": 0.0}
    phase, since, now = "setup", 0.0, 0.0
    for now, line in lines:
        for name, pattern in PHASES:
            if pattern.search(line):
                if name != phase:
                    spent[phase] = spent.get(phase, 0.0) + now - since
                    phase, since = name, now
                break
        m = RUNNING.search(line)
        if m and phase in bench:
            bench[phase] += float(m.group(1))
    if phase != "end":
        spent[phase] = spent.get(phase, 0.0) + now - since
    return spent, bench


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--full", action="store_true", help="the full plan instead of --quick")
    ap.add_argument("--out", type=Path, default=None, help="the demo's folder (default: a temporary one)")
    ap.add_argument("demo_args", nargs="*", help="more options for gapbench demo (after --)")
    args = ap.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="demo-phases-")) / "demo"
    cmd = [sys.executable, "-u", "-m", "bench.cli", "demo", "--rounds", str(args.rounds), "--out", str(out),
           *([] if args.full else ["--quick"]), *args.demo_args]
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), "PYTHONPATH": str(ROOT)}
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    assert proc.stdout is not None

    def lines():
        for line in proc.stdout:
            now = time.monotonic() - t0
            if line.startswith(("[demo]", "gapbench")):  # its progress, and its one-line error if it fails
                print(f"{now:7.1f} {line.rstrip()[:150 if line.startswith('[demo]') else 400]}", flush=True)
            yield now, line

    spent, bench = phase_times(lines())
    rc = proc.wait()
    total = time.monotonic() - t0
    if rc != 0:
        print(f"demo_phases: the demo failed (exit status {rc})", file=sys.stderr)
        return rc
    print()
    print(f"{'phase':<20} {'seconds':>8} {'of which on the bench':>22}")
    for name, secs in spent.items():
        extra = f"{bench[name]:22.1f}" if name in bench else ""
        print(f"{name:<20} {secs:8.1f} {extra}")
    print(f"{'total':<20} {total:8.1f}   (goal {GOAL_S:.0f} s for --quick --rounds 2; ratio {total / GOAL_S:.2f})")
    print(json.dumps({"total_s": round(total, 1), "phases_s": {k: round(v, 1) for k, v in spent.items()},
                      "bench_s": {k: round(v, 1) for k, v in bench.items()}, "goal_s": GOAL_S,
                      "load_average": os.getloadavg(), "cores": os.cpu_count(), "command": cmd[2:]}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
