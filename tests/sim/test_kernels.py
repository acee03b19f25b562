"""The compiled network kernel computes exactly what sim.controller.evaluate computes."""

from __future__ import annotations

import numpy as np
import pytest

from sim.controller import IR_THREE_LEVEL_BANDS, MUL, NetworkArrays, evaluate, network_arrays
from sim.genome.generate import random_controller
from sim.world.kernels import networks

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)


@pytest.mark.parametrize("semantics", ["cpl", "float"])
@pytest.mark.parametrize("ir", ["linear", "three-level"])
def test_network_kernel_matches_the_controller_module(semantics: str, ir: str) -> None:
    rng = np.random.default_rng(7)
    ctrls = [random_controller(rng, n_hidden=int(rng.integers(1, 10)), hall=bool(rng.integers(2)))
             for _ in range(40)]
    nets = network_arrays(ctrls, semantics)
    raw = np.concatenate([rng.integers(0, 256, (4000, 4)), rng.integers(0, 2, (4000, 5))], 1)
    raw[::7, :4] = rng.choice([0, 49, 50, 149, 150, 255], (len(raw[::7]), 4))  # band edges
    idx = rng.integers(0, len(ctrls), len(raw))
    expect = evaluate(NetworkArrays(*(a[idx] for a in (nets.w_in, nets.thr, nets.w_out, nets.lower, nets.upper,
                                                       nets.h_mask))), raw, semantics=semantics, ir=ir)
    got = np.empty((len(raw), 2), np.int64)
    networks(raw, idx, nets.w_in, nets.thr, nets.w_out, nets.lower, nets.upper, nets.h_mask, semantics == "cpl",
             ir == "three-level", IR_THREE_LEVEL_BANDS[0], IR_THREE_LEVEL_BANDS[1], MUL, got)
    assert np.array_equal(got, expect)
    assert len(np.unique(got)) >= 2  # not a degenerate comparison
