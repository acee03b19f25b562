"""Long-running commands killed with SIGKILL leave no process behind.

Truth: the kernel's process table (/proc), read independently of the code under test: every
descendant a command had when it was killed must be gone a few seconds later (pool workers,
multiprocessing's resource tracker, the demo's twin)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from ..conftest import DATA, gapbench_cmd
from ..conftest import process_alive as alive


def children_of() -> dict[int, list[int]]:
    out: dict[int, list[int]] = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        out.setdefault(ppid, []).append(int(d.name))
    return out


def descendants(pid: int) -> set[int]:
    tree, seen, todo = children_of(), set(), [pid]
    while todo:
        for c in tree.get(todo.pop(), []):
            if c not in seen:
                seen.add(c)
                todo.append(c)
    return seen


def kill_and_count(cmd: list[str], ready: int, cwd: Path, within_s: float = 90.0) -> tuple[int, int]:
    """Start cmd, wait until it has `ready` descendants (0: until it has run 3 s), SIGKILL it and
    return (descendants at the kill, survivors 10 s later)."""
    proc = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + within_s
        kids: set[int] = set()
        while time.monotonic() < deadline:
            kids = descendants(proc.pid)
            if (ready and len(kids) >= ready) or (not ready and time.monotonic() > deadline - within_s + 3):
                break
            assert proc.poll() is None, "the command ended before it could be killed"
            time.sleep(0.1)
        assert not ready or len(kids) >= ready, kids
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        end = time.monotonic() + 10
        while time.monotonic() < end and any(alive(k) for k in kids):
            time.sleep(0.2)
        return len(kids), sum(alive(k) for k in kids)
    finally:
        for k in descendants(proc.pid):
            os.kill(k, signal.SIGKILL)


def test_a_killed_evolution_leaves_no_workers(tmp_path):
    cfg = tmp_path / "exp.toml"
    cfg.write_text("[evolve]\npopulation = 16\ngenerations = 500\nseed = 1\n")
    n, left = kill_and_count(gapbench_cmd() + ["evolve", "--config", str(cfg), "--out", "run", "--workers", "2",
                                               "--quiet"], ready=2, cwd=tmp_path)
    assert n >= 2 and left == 0


def test_a_killed_demo_leaves_no_twin(tmp_path):
    n, left = kill_and_count(gapbench_cmd() + ["demo", "--quick", "--out", "d"], ready=1, cwd=tmp_path)
    assert n >= 1 and left == 0


@pytest.mark.parametrize("args", [["board", "serve", "--pty"], ["twin", "up", "--robot", "pred"]])
def test_killed_servers_leave_nothing(tmp_path, args):
    n, left = kill_and_count(gapbench_cmd() + args, ready=0, cwd=tmp_path)
    assert left == 0


def test_a_killed_trial_leaves_nothing(tmp_path):
    """A trial on a running twin, killed mid-recording: nothing it started survives, and the twin
    (not its child) keeps running."""
    twin = subprocess.Popen(gapbench_cmd() + ["twin", "up", "--robot", f"pred={DATA / 'standard-predator-20.xml'}",
                                              "--lab-out", str(tmp_path / "lab.toml")],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        assert twin.stdout is not None
        port = camera = ""
        for line in twin.stdout:
            doc = json.loads(line) if line.startswith("{") else {}
            port = doc.get("port", port)
            camera = doc.get("camera", camera)
            if doc.get("status") == "running":
                break
        cmd = gapbench_cmd() + ["trial", "--lab", str(tmp_path / "lab.toml"), "--robot",
                                f"pred={port}:{DATA / 'standard-predator-20.xml'}", "--camera", camera,
                                "--duration", "60", "--out", "rec", "--quiet"]
        n, left = kill_and_count(cmd, ready=0, cwd=tmp_path)
        assert left == 0 and twin.poll() is None
    finally:
        twin.kill()
        twin.wait()
