"""Bad invocations, as a new user makes them: every one is a one-line error with a non-zero exit,
never a traceback, and nothing half-written. Truth: the house rule itself, checked on the real
console script in a subprocess against real files (tests/data) made unreadable in typical ways."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from ..conftest import DATA, gapbench_cmd

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)

PRED, PREY, CPL = DATA / "standard-predator-20.xml", DATA / "standard-prey-20.xml", DATA / "appendix-b.cpl"


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("bad")
    (d / "file").write_text("x")
    (d / "binary.xml").write_bytes(b"\xff\xfe\x00<Agent>")
    (d / "binary.json").write_bytes(b"\xff\xfe{")
    (d / "binary.cpl").write_bytes(b"\xff\xfe(team")
    (d / "deep.json").write_text("[" * 5000)
    (d / "huge.json").write_text('{"a": ' + "9" * 5000 + "}")
    (d / "deep.cpl").write_text("(" * 5000)
    (d / "empty").write_text("")
    (d / "lab.toml").write_bytes(b"[camera]\nK = 1e99999\n")
    (d / "dir").mkdir()
    return {k.name: k for k in d.iterdir()} | {"root": d}


def cases(f: dict[str, Path]) -> list[list[str]]:
    under = str(f["file"] / "x")
    return [
        ["random", "--species", "predator", "--seed", "1", "--out", under],
        ["random", "--species", "predator", "--seed", "1", "--out", "/proc/self/x.xml"],
        ["compile", str(PRED), "--out", under],
        ["compile", str(f["binary.xml"]), "--out", str(f["root"] / "o.cpl")],
        ["compile", str(f["dir"]), "--out", str(f["root"] / "o.cpl")],
        ["mirror", str(PRED), "--out", under],
        ["validate", str(f["binary.xml"])],
        ["validate", str(f["empty"])],
        ["validate", str(f["root"] / "missing.xml")],
        ["envelope", "show", str(f["binary.json"])],
        ["envelope", "show", str(f["deep.json"])],
        ["envelope", "show", str(f["huge.json"])],
        ["envelope", "preset", "thesis", "--out", under],
        ["cpl", "check", str(f["binary.cpl"])],
        ["cpl", "check", str(f["deep.cpl"])],
        ["cpl", "run", str(f["deep.cpl"])],
        ["cpl", "run", str(CPL), "--ir", "1,2,x,4"],
        ["contest", str(PRED), str(PREY), "--trajectory", under],
        ["contest", str(PRED), str(f["binary.xml"])],
        ["evolve", "--config", "thesis-exp1", "--out", under],
        ["evolve", "--config", str(f["deep.json"]), "--out", str(f["root"] / "run")],
        ["evolve", "--out", str(f["root"] / "nowhere"), "--resume"],
        ["runs", "show", str(f["root"] / "nowhere")],
        ["board", "serve", "--tcp", "localhost:99999"],
        ["board", "serve", "--tcp", "nonsense"],
        ["board", "serve", "--faults", "drop=7"],
        ["upload", str(f["root"] / "no-port"), str(CPL)],
        ["upload", "socket://127.0.0.1:1", str(CPL)],
        ["run", "socket://127.0.0.1:1"],
        ["stop", str(f["file"])],
        ["calibrate", str(f["dir"]), "--out", str(f["root"] / "e.json")],
        ["calibrate", str(f["file"]), "--out", str(f["root"] / "e.json")],
        ["calibrate", str(f["dir"]), "--out", under],
        ["track", str(f["dir"]), "--out", under],
        ["synth-recording", under],
        ["score", str(f["dir"])],
        ["trial", "--robot", "pred=/dev/null", "--camera", "0", "--lab", str(f["lab.toml"]), "--out",
         str(f["root"] / "rec")],
        ["trial", "--robot", "pred=/dev/null", "--camera", "0", "--lab", str(f["binary.json"]), "--out", under],
        ["twin", "up", "--reality", str(f["deep.json"])],
        ["twin", "up", "--robot", f"pred={f['binary.xml']}"],
        ["demo", "--out", under],
        ["demo", "--reality", str(f["huge.json"]), "--out", str(f["root"] / "demo")],
        ["guide", str(PRED), "--out", under],
        ["mjcf", str(PRED), "--out", under],
        ["camera", "board", "--out", under],
        ["camera", "board", "--out", str(f["root"] / "b.pdf"), "--squares", "7by5"],
        ["camera", "board", "--out", str(f["root"] / "b.pdf"), "--dictionary", "DICT_NONE"],
        ["camera", "calibrate", str(f["root"] / "missing.avi"), "--out", str(f["root"] / "c.toml")],
        ["camera", "calibrate", str(f["dir"]), "--out", str(f["root"] / "c.toml")],
        ["camera", "calibrate", str(f["file"]), "--out", str(f["root"] / "c.toml")],
        ["camera", "calibrate", str(f["dir"]), "--lab", str(f["lab.toml"])],
        ["camera", "latency", "--camera", "0", "--lab", str(f["lab.toml"]), "--port", "/dev/null"],
        ["markers", "--lab", str(f["lab.toml"]), "--out", str(f["root"] / "m.pdf")],
        ["markers", "--lab", str(f["binary.json"]), "--out", under],
        ["lab", "check", "--camera", "0", "--lab", str(f["root"] / "missing.toml")],
        ["refine", str(f["dir"]), str(f["dir"]), "--out", str(f["root"] / "e.json")],
        ["evolve", "--from", str(f["dir"]), "--out", str(f["root"] / "run")],
    ]


def test_bad_invocations_are_one_line_errors(files):
    from concurrent.futures import ThreadPoolExecutor

    def run(args: list[str]) -> subprocess.CompletedProcess[str]:
        return subprocess.run(gapbench_cmd() + args, capture_output=True, text=True, timeout=120)

    bad = []
    with ThreadPoolExecutor(2) as pool:  # two at a time: each is a refusal, none writes what another reads
        done = list(pool.map(run, cases(files)))
    for args, r in zip(cases(files), done, strict=True):
        err = r.stderr.strip()
        if r.returncode == 0 or "Traceback" in r.stderr or err.count("\n") != 0 or not err:
            bad.append((args, r.returncode, r.stderr[-400:]))
    assert not bad, "\n".join(f"{a}: exit {c}: {e}" for a, c, e in bad)
    assert not (files["root"] / "run").exists() and not (files["root"] / "demo" / "summary.json").exists()
    for name in ("b.pdf", "c.toml", "m.pdf", "e.json"):  # nothing half-written
        assert not (files["root"] / name).exists(), name
