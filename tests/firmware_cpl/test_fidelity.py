"""What is evolved is what the robot runs: compiled program == controller `cpl` semantics."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_cpl.compiler import CompileOptions, compile_genome
from firmware_cpl.devices import StaticDevices
from firmware_cpl.errors import CplCompileError
from firmware_cpl.interpreter import Machine
from sim.controller import COMMAND_WORDS, commands_for, quantize
from sim.genome import random_genome, read_genome
from sim.genome.model import Controller, HiddenNode, OutputNode

from ..conftest import DATA

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)

raw_rows = st.lists(
    st.tuples(st.tuples(*[st.integers(0, 255)] * 4), st.tuples(*[st.integers(0, 1)] * 4), st.integers(0, 1)),
    min_size=1, max_size=30)


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n_hidden=st.integers(1, 9), hall=st.booleans(),
       ir=st.sampled_from(["linear", "three-level"]), rows=raw_rows)
def test_interpreted_program_matches_controller_cpl_semantics(seed, n_hidden, hall, ir, rows):
    g = random_genome(np.random.default_rng(seed), "predator", n_hidden=n_hidden, hall=hall)
    d = StaticDevices()
    m = Machine(compile_genome(g, CompileOptions(ir=ir)), d)
    raw = np.array([list(a) + list(b) + [h] for a, b, h in rows])
    expected = commands_for(g.controller, raw, ir=ir)
    for (irs, brushes, h), (left, right) in zip(rows, expected):
        d.set(irs, brushes, h)
        assert m.run_until_pause() == 10
        assert d.motors == (COMMAND_WORDS[left], COMMAND_WORDS[right])


def extreme_controller(rng: np.random.Generator) -> Controller:
    """Weights and thresholds on rounding ties and range edges, where semantics are fragile."""
    edges = [-2.0, 2.0, -1.995, 1.995, 0.005, -0.005, 0.015, -0.015, 0.0, 1.0, -1.0, 0.285, -0.285]
    inputs = ["IR1", "IR2", "IR3", "IR4", "Brush1", "Brush2", "Brush3", "Brush4", "Hall"]
    pick = lambda vals: float(vals[int(rng.integers(len(vals)))])  # noqa: E731
    hidden = tuple(HiddenNode(name=f"H{j}", threshold=pick([t for t in edges if abs(t) <= 1]),
                              weights=tuple((i, pick(edges)) for i in inputs)) for j in range(9))
    outs = []
    for o in ("left", "right"):
        a, b = sorted((pick(edges[4:]), pick(edges[4:])))
        outs.append(OutputNode(name=o, lower=a, upper=b, weights=tuple((h.name, pick(edges)) for h in hidden)))
    return Controller(hidden=hidden, outputs=tuple(outs))


def test_agreement_on_rounding_ties_and_range_edges():
    rng = np.random.default_rng(3)
    base = random_genome(rng, "prey")
    for _ in range(20):
        from dataclasses import replace
        g = replace(base, controller=extreme_controller(rng))
        d = StaticDevices()
        m = Machine(compile_genome(g), d)
        raw = rng.integers(0, 256, (100, 9))
        raw[:, 4:] = rng.integers(0, 2, (100, 5))
        raw[:10, :4] = [[0, 255, 1, 254]] * 10
        for r, (left, right) in zip(raw, commands_for(g.controller, raw)):
            d.set(tuple(r[:4]), tuple(r[4:8]), r[8])
            m.run_until_pause()
            assert d.motors == (COMMAND_WORDS[left], COMMAND_WORDS[right])


def test_quantisation_is_decimal_half_away_from_zero():
    assert [quantize(v) for v in (0.285, -0.285, 0.005, -0.005, 1.994, 2.0, -2.0)] == [29, -29, 1, -1, 199, 200, -200]


def test_compiled_program_stores_quantised_weights_with_appendix_b_names():
    g = read_genome(DATA / "example-predator.xml")
    text = compile_genome(g)
    h0 = g.controller.hidden[0]
    assert f"(H0_ir_1 {quantize(dict(h0.weights)['IR1'])})" in text
    assert f"(H0_thresh {quantize(h0.threshold)})" in text
    right = g.controller.output("right")
    assert f"(right_upperThresh {quantize(right.upper)})" in text
    assert "(send motor1 fastforward)" in text and "(send motor2 slowreverse)" in text
    assert text.rstrip().endswith("(send main 10) ) ) )")
    assert text.startswith("; Auto translated controller.")


def test_options_change_pause_and_ir_mapping():
    g = read_genome(DATA / "example-predator.xml")
    assert "(send main 25)" in compile_genome(g, CompileOptions(tick_ms=4, period_s=0.1))
    assert "(send main 100)" in compile_genome(g, CompileOptions(period_s=1.0))
    three = compile_genome(g, CompileOptions(ir="three-level"))
    assert "(< ir_1 50)" in three and "(/ ir_1 255)" not in three
    with pytest.raises(CplCompileError, match="whole number"):
        CompileOptions(tick_ms=10, period_s=0.105)


def test_16_bit_target_refuses_genomes_that_could_overflow_and_accepts_small_ones():
    g = read_genome(DATA / "example-predator.xml")
    with pytest.raises(CplCompileError, match=r"hidden node H0 can reach 37700, beyond the 16-bit range"):
        compile_genome(g, CompileOptions(int_bits=16))
    small = random_genome(np.random.default_rng(0), "prey", n_hidden=2)
    from dataclasses import replace
    tiny = Controller(hidden=tuple(replace(h, weights=tuple((n, w / 10) for n, w in h.weights))
                                   for h in small.controller.hidden), outputs=small.controller.outputs)
    g16 = replace(small, controller=tiny)
    text = compile_genome(g16, CompileOptions(int_bits=16))
    wide = compile_genome(g16, CompileOptions(int_bits=32))
    rng = np.random.default_rng(1)
    cases = [((255,) * 4, (1,) * 4, 1), ((0,) * 4, (0,) * 4, 0)]
    cases += [(tuple(rng.integers(0, 256, 4)), tuple(rng.integers(0, 2, 4)), int(rng.integers(0, 2)))
              for _ in range(50)]
    for ir, br, hall in cases:  # no overflow on any input, and the same words as the 32-bit program
        d16, d32 = StaticDevices(ir, br, hall), StaticDevices(ir, br, hall)
        assert Machine(text, d16, int_bits=16).run_until_pause() is not None
        Machine(wide, d32, int_bits=32).run_until_pause()
        assert d16.motors == d32.motors


def test_static_bound_is_tight_the_worst_case_really_overflows():
    """A genome refused for 16 bits really overflows on some input when run at 16 bits."""
    g = read_genome(DATA / "example-predator.xml")
    text = compile_genome(g, CompileOptions(int_bits=32))
    # Drive every input with a positive weight on H0 to its maximum.
    w = dict(g.controller.hidden[0].weights)
    ir = tuple(255 if w[f"IR{i}"] > 0 else 0 for i in range(1, 5))
    br = tuple(1 if w[f"Brush{i}"] > 0 else 0 for i in range(1, 5))
    from firmware_cpl.errors import CplRuntimeError
    with pytest.raises(CplRuntimeError, match="16-bit"):
        Machine(text, StaticDevices(ir, br, int(w["Hall"] > 0)), int_bits=16).run_until_pause()
