"""Shared fixtures: paths to test data and the thesis artefacts in ../shared."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import settings

# no test is timed (machines here are shared): Hypothesis's per-example deadline of 200 ms failed a
# pure computation whose example stalled for 0.7 s while the computation lane ran at idle priority
settings.register_profile("gapbench", deadline=None)
settings.load_profile("gapbench")

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "data"
SHARED = ROOT.parent / "shared"

os.environ.setdefault("MUJOCO_GL", "egl")


def appendix_b_path() -> Path:
    """The thesis's Appendix B program: ../shared/data when present, else the copy in tests/data."""
    shared = SHARED / "data" / "appendix-b.cpl"
    return shared if shared.exists() else DATA / "appendix-b.cpl"


@pytest.fixture
def data_dir() -> Path:
    return DATA


@pytest.fixture
def shared_dir() -> Path:
    return SHARED


def skip_if_refused_for_timing(stderr: str) -> None:
    """On a host too busy for the twin's real-time camera (e.g. `make test-load`: two CPU-bound
    processes on two cores beside the twin's renderer), the bench refuses recordings whose
    timing fails the gates, in one line naming the figure: the specified behaviour, checked
    here, after which a test of accuracy has nothing to measure and is skipped with the figure."""
    import pytest

    lines = stderr.strip().splitlines()
    if lines and "field trial.timing" in lines[-1]:
        assert lines[-1].startswith("gapbench ") and "cannot be trusted" in lines[-1], lines[-1]
        pytest.skip(f"the host was too busy for the twin's real-time camera: {lines[-1][-160:]}")


def gapbench_cmd() -> list[str]:
    """The console script of this environment (run as a real subprocess in CLI tests)."""
    exe = Path(sys.executable).with_name("gapbench")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "bench.cli"]


def stop_process(proc: subprocess.Popen, timeout: float = 10.0) -> None:
    """End a command a test started as a user would (SIGTERM), so that it cleans up after itself
    (`board serve` stops its firmware and removes the flash folder it made); SIGKILL only if it
    has not ended within `timeout` seconds."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
    proc.wait()


def render_in_chromium(page: Path, shot: Path, height: int = 2200) -> list[str]:
    """Screenshot an HTML page in headless Chromium; returns its console / missing-file error lines.

    Skips the calling test where no Chromium is installed (`make test` installs Debian's when it can).
    """
    import shutil
    import subprocess

    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        pytest.skip("no headless Chromium here: the page's files were checked, not its rendering")
    b = subprocess.run([browser, "--headless", "--no-sandbox", "--disable-gpu", "--enable-logging=stderr", "--v=0",
                        f"--window-size=1100,{height}", f"--screenshot={shot}", page.as_uri()],
                       capture_output=True, text=True, timeout=120)
    assert shot.exists() and shot.stat().st_size > 20000, b.stderr[-1000:]
    return [ln for ln in b.stderr.splitlines() if "CONSOLE" in ln or "ERR_FILE_NOT_FOUND" in ln or "Uncaught" in ln]


def process_alive(pid: int) -> bool:
    """Whether process `pid` exists and is not a zombie, read from /proc (not from the code under test)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"
