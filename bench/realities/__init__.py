"""Reality profiles (`gapbench.envelope/1` documents with fixed values and an `unmodelled` section)
that drive the virtual bench's robots and the synthetic recordings."""

from __future__ import annotations

from pathlib import Path

from sim.envelope import Envelope, read_envelope

HERE = Path(__file__).parent
SHIPPED = ("thesis-like", "benign")


def reality_path(name_or_path: str) -> Path:
    """A shipped profile's file, or the given path."""
    if name_or_path in SHIPPED:
        return HERE / f"{name_or_path}.json"
    return Path(name_or_path)


def read_reality(name_or_path: str) -> Envelope:
    """Read a shipped profile by name, or any envelope file by path."""
    return read_envelope(reality_path(name_or_path))
