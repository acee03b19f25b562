"""Upload fault matrix: the board emulator (a separate process on a pty) with injected faults.

    .venv/bin/python benchmarks/board_faults.py [--uploads 5]

For each fault kind, rate and line speed: several uploads of the thesis's Appendix B program
(a different comment each time), each followed by an independent INFO check of what the
board stored. Prints success rate, mean upload time and the check that no reported success
is false and no failure left a partial program. Last line: one JSON object with the cells.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

from firmware_cpl import protocol as p
from firmware_cpl.errors import BoardError
from firmware_cpl.host import BoardLink

ROOT = Path(__file__).resolve().parent.parent
PROGRAM = ((ROOT.parent / "shared" / "data" / "appendix-b.cpl") if (ROOT.parent / "shared" / "data").exists()
           else ROOT / "tests" / "data" / "appendix-b.cpl")
CELLS = [("none", 115200), ("corrupt=0.001", 115200), ("corrupt=0.01", 115200), ("drop=0.02", 115200),
         ("drop=0.1", 115200), ("latency=0.05", 115200), ("reset=0.05", 115200), ("disconnect=3000", 115200),
         ("corrupt=0.001", 9600), ("corrupt=0.01", 9600)]


def cell(faults: str, baud: int, uploads: int, seed: int) -> dict:
    args = [sys.executable, "-m", "bench.cli", "board", "serve", "--pty", "--baud", str(baud), "--seed", str(seed)]
    if faults != "none":
        args += ["--faults", faults]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, cwd=ROOT)
    url = proc.stdout.readline().strip()  # type: ignore[union-attr]
    base = PROGRAM.read_bytes()
    line_s = 300 * 10 / baud  # one long line on this line speed
    ok, times, false_success, partial = 0, [], 0, 0
    previous: int | None = None
    try:
        for i in range(uploads):
            text = base + f"; upload {i}\n".encode()
            crc = p.crc32(text)
            t0 = time.monotonic()
            try:
                with BoardLink(url, baud=baud, timeout=max(0.3, 4 * line_s), retries=8) as link:
                    res = link.upload(text)
                reported = res.crc32
            except (BoardError, OSError):
                reported = None
            times.append(time.monotonic() - t0)
            try:  # what does the board hold? (a separate, patient link)
                with BoardLink(url, baud=baud, timeout=max(0.3, 4 * line_s), retries=30) as check:
                    stored = check.info()[1]
            except (BoardError, OSError):
                stored = "unknown"
            if reported is not None:
                ok += 1
                false_success += stored not in (crc, "unknown")
                previous = crc
            else:
                partial += stored not in (previous, crc, "unknown")  # old program, or the new one committed
                if stored == crc:
                    previous = crc
    finally:
        proc.kill()
        proc.wait()
    return {"faults": faults, "baud": baud, "uploads": uploads, "success_rate": ok / uploads,
            "mean_upload_s": round(sum(times) / len(times), 3), "false_successes": false_success,
            "partial_programs": partial}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--uploads", type=int, default=5)
    args = ap.parse_args()
    rows = []
    print(f"program: {PROGRAM.name} ({PROGRAM.stat().st_size} bytes)")
    print(f"{'faults':<18}{'baud':>7}{'uploads':>9}{'success':>9}{'mean s':>9}{'false ok':>10}{'partial':>9}")
    for k, (faults, baud) in enumerate(CELLS):
        n = args.uploads if baud >= 57600 else max(1, args.uploads // 2)
        r = cell(faults, baud, n, seed=k + 1)
        rows.append(r)
        print(f"{faults:<18}{baud:>7}{n:>9}{r['success_rate']:>9.0%}{r['mean_upload_s']:>9.2f}"
              f"{r['false_successes']:>10}{r['partial_programs']:>9}", flush=True)
    print(json.dumps({"cells": rows}))


if __name__ == "__main__":
    main()
