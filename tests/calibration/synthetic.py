"""Synthetic recordings for calibration tests (written once per session into a temp directory)."""

from __future__ import annotations

from pathlib import Path

from bench.realities import read_reality
from calibration.synth import SynthCamera, SynthScene, SynthTruth, protocol_scene, write_synthetic
from sim.envelope import Envelope

PROTOCOLS = ("motor-steps", "ir-approach", "bump")


def truth() -> Envelope:
    """The reality the synthetic robots obey: the shipped thesis-like profile."""
    return read_reality("thesis-like")


def small_scene(seed: int = 0, seconds: float = 3.0) -> SynthScene:
    """A short recording (fast to write) for reader and CLI tests."""
    from dataclasses import replace

    scene = protocol_scene(truth(), "motor-steps", robots=("pred", "prey"), seed=seed, camera=SynthCamera())
    return replace(scene, duration_s=seconds)


def write_protocols(root: Path) -> dict[str, tuple[Path, SynthTruth]]:
    """The three calibration protocols with two robots at 1280x720 30 fps."""
    out = {}
    for i, name in enumerate(PROTOCOLS):
        scene = protocol_scene(truth(), name, robots=("pred", "prey"), seed=10 + i)
        out[name] = (root / name, write_synthetic(scene, root / name))
    return out
