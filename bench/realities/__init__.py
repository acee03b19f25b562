"""Reality profiles (`gapbench.envelope/1` documents with fixed values) that drive the virtual
bench's robots and the synthetic recordings.

What the envelope models is given in its typed fields (the wheels' lag as
`actuation_time_constant_s`, sample-and-hold IR as `ir.delay_s` and `ir.refresh_s`, with
`ir.latency_s` the mean sample age); `unmodelled` holds only what it does not model
(`camera_latency_s`, `wheel_slip`, `board_step_cost_s`, `drive_kv_turn`: the engine world's
yaw-servo gain, and `independent`: the independent world's own numbers,
bench/twin/independent.py). Profiles written before that, with
`unmodelled.ir_refresh_s` / `motor_time_constant_s` and `ir.latency_s` as the pure delay, are
read into the typed fields (`sim.envelope.typed_timing`)."""

from __future__ import annotations

from pathlib import Path

from sim.envelope import Envelope, read_envelope, typed_timing

HERE = Path(__file__).parent
SHIPPED = ("thesis-like", "benign")


def reality_path(name_or_path: str) -> Path:
    """A shipped profile's file, or the given path."""
    if name_or_path in SHIPPED:
        return HERE / f"{name_or_path}.json"
    return Path(name_or_path)


def read_reality(name_or_path: str) -> Envelope:
    """Read a shipped profile by name, or any envelope file by path (typed_timing applied).

    Raises EnvelopeError for a bad file, `unmodelled.independent` included."""
    from bench.twin.independent import physics_of
    from bench.twin.world import reality_kv_turn

    path = reality_path(name_or_path)
    env = typed_timing(read_envelope(path))
    physics_of(env, str(path))  # refused here, before any twin or demo starts
    reality_kv_turn(env, str(path))
    return env
