"""Shared fixtures: paths to test data and the thesis artefacts in ../shared."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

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


def gapbench_cmd() -> list[str]:
    """The console script of this environment (run as a real subprocess in CLI tests)."""
    exe = Path(sys.executable).with_name("gapbench")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "bench.cli"]
