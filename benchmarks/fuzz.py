"""`make fuzz`: mutated real inputs at every reader and at the board; prints, per input kind, the
cases run, the crashes (an exception other than the project's own errors: a traceback a user
would see) and the hangs (a case over the time limit), and writes each crashing input to the
output directory for replay.

    python benchmarks/fuzz.py [--cases 10000] [--seed 1] [--timeout 5] [--out fuzz-crashes] [--kinds a,b]
"""

from __future__ import annotations

import argparse
import random
import signal
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests import fuzzing as F  # noqa: E402


class Hang(Exception):
    pass


def _alarm(_sig: int, _frame: object) -> None:
    raise Hang()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=10000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--timeout", type=float, default=5.0, help="seconds per case before it counts as a hang")
    ap.add_argument("--out", default="fuzz-crashes")
    ap.add_argument("--kinds", default="genome,envelope,lab,cpl,protocol,recording")
    args = ap.parse_args()
    out = Path(args.out)
    seeds = F.seeds()
    tmp = Path(tempfile.mkdtemp(prefix="gapbench-fuzz-"))
    base = F.seed_recording(tmp)
    for name in F.RECORDING_FILES:
        seeds[f"recording/{name}"] = [(base / name).read_bytes()]
    signal.signal(signal.SIGALRM, _alarm)
    total_bad = 0
    print(f"{'kind':<26}{'cases':>8}{'crashes':>9}{'hangs':>7}{'seconds':>9}")
    for kind in args.kinds.split(","):
        parts = [k for k in seeds if k == kind or k.startswith(kind + "/")]
        if not parts:
            print(f"unknown kind {kind!r}", file=sys.stderr)
            return 2
        for part in parts:
            if part.startswith("recording/"):
                which = part.split("/", 1)[1]
                target = lambda d, w=which: F.recording_target(d, w, base)  # noqa: E731
                n = max(1, args.cases // len(F.RECORDING_FILES))
            else:
                target, n = F.TARGETS[part], args.cases
            rng = random.Random(f"{args.seed}:{part}")
            crashes = hangs = 0
            kinds: dict[str, int] = {}
            t0 = time.monotonic()
            for i in range(n):
                data = F.mutate(rng.choice(seeds[part]), rng)
                signal.setitimer(signal.ITIMER_REAL, args.timeout)
                try:
                    crash = F.run_case(target, data)
                except Hang:
                    crash = "hang"
                finally:
                    signal.setitimer(signal.ITIMER_REAL, 0)
                if crash is None:
                    continue
                if crash == "hang":
                    hangs += 1
                else:
                    crashes += 1
                key = crash.split(":")[0]
                kinds[key] = kinds.get(key, 0) + 1
                if kinds[key] <= 3:
                    out.mkdir(parents=True, exist_ok=True)
                    (out / f"{part.replace('/', '-')}-{i}.bin").write_bytes(data)
                    (out / f"{part.replace('/', '-')}-{i}.txt").write_text(crash + "\n")
            total_bad += crashes + hangs
            print(f"{part:<26}{n:>8}{crashes:>9}{hangs:>7}{time.monotonic() - t0:>9.1f}"
                  + (f"   {kinds}" if kinds else ""))
    print(f"total crashes and hangs: {total_bad}" + (f" (inputs in {out})" if total_bad else ""))
    return 1 if total_bad else 0


if __name__ == "__main__":
    sys.exit(main())
