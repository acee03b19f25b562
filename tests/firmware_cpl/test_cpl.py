"""CPL: parser errors with line:col, static checks, runtime errors, and the thesis's own program."""

from __future__ import annotations

import re

import numpy as np
import pytest

from firmware_cpl.devices import StaticDevices
from firmware_cpl.errors import CplCompileError, CplRuntimeError, CplSyntaxError
from firmware_cpl.interpreter import Machine, check_program
from firmware_cpl.syntax import parse
from sim.controller import COMMAND_WORDS, commands_for
from sim.genome.model import Controller, HiddenNode, OutputNode

from ..conftest import appendix_b_path

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)

APPENDIX_B = appendix_b_path().read_text()


def wrap(body: str, locals_: str = "(x 0) (y 0)") -> str:
    return (f"(team T (config {{stdcpl.cnf}} (fact (int (MUL 100))))\n"
            f"(cp main () (env (local (int {locals_})))\n{body}))\n")


def run_once(text: str, devices=None, bits=32):
    d = devices or StaticDevices()
    m = Machine(text, d, int_bits=bits)
    return m, d, m.run_until_pause()


def appendix_b_controller() -> Controller:
    """The network of Appendix B (8 inputs, 4 hidden nodes) read back from its constants."""
    p = parse(APPENDIX_B)
    v = p.locals
    names = {f"ir_{i}": f"IR{i}" for i in range(1, 5)} | {f"brush_{i}": f"Brush{i}" for i in range(1, 5)}
    hidden = tuple(HiddenNode(name=f"H{j}", threshold=v[f"H{j}_thresh"] / 100,
                              weights=tuple((names[k], v[f"H{j}_{k}"] / 100) for k in names))
                   for j in range(4))
    outs = tuple(OutputNode(name=o, lower=v[f"{o}_lowerThresh"] / 100, upper=v[f"{o}_upperThresh"] / 100,
                            weights=tuple((f"H{j}", v[f"{o}_H{j}"] / 100) for j in range(4)))
                 for o in ("left", "right"))
    return Controller(hidden=hidden, outputs=outs)


def test_appendix_b_parses_and_runs_one_second_per_loop():
    m, d, ticks = run_once(APPENDIX_B, StaticDevices((200, 0, 0, 35), (0, 1, 0, 0), 0))
    assert ticks == 100  # (send main 100): one second at 10 ms ticks
    assert d.sent["light8"] == "off"
    used = ("fastforward", "stop", "slowreverse")
    assert d.motors[0] in used and d.motors[1] in used
    assert m.run_until_pause() == 100  # the loop goes on


def test_appendix_b_agrees_with_the_controller_in_cpl_semantics():
    ctrl = appendix_b_controller()
    rng = np.random.default_rng(0)
    raw = rng.integers(0, 256, (3000, 9))
    raw[:, 4:] = rng.integers(0, 2, (3000, 5))
    expected = commands_for(ctrl, raw)
    d = StaticDevices()
    m = Machine(APPENDIX_B, d)
    for r, (left, right) in zip(raw, expected):
        d.set(tuple(r[:4]), tuple(r[4:8]), 0)
        m.run_until_pause()
        assert d.motors == (COMMAND_WORDS[left], COMMAND_WORDS[right])


def test_appendix_b_overflows_16_bit_as_the_thesis_facts_say():
    with pytest.raises(CplRuntimeError, match="-41200 exceeds the 16-bit range") as info:
        run_once(APPENDIX_B, StaticDevices((255,) * 4, (1,) * 4, 0), bits=16)
    assert info.value.line == 22


@pytest.mark.parametrize(("text", "line", "col", "fragment"), [
    (wrap("(setf x (+ 1 2)"), 1, 1, "never closed"),
    (wrap("(setf x 1))"), 3, 13, "unbalanced"),
    (wrap("(setf x (% 1 2))"), 3, 10, "unexpected character"),
    (wrap("(setf x (foo 1 2))"), 3, 9, "unknown operator 'foo'"),
    (wrap("(jump x)"), 3, 1, "unknown statement 'jump'"),
    (wrap("(setf x (< 1 2 3))"), 3, 9, "exactly two operands"),
    (wrap("(send main -1)"), 3, 12, "negative"),
    ("(team T (config stdcpl) (cp main () (env (local (int)))))", 1, 17, "{FILE}"),
    ("", 1, 1, "empty program"),
])
def test_syntax_errors_carry_line_and_column(text, line, col, fragment):
    with pytest.raises(CplSyntaxError) as info:
        check_program(text)
    assert (info.value.line, info.value.col) == (line, col)
    assert fragment in str(info.value)
    assert re.match(rf"^{line}:{col}: ", str(info.value))


@pytest.mark.parametrize(("body", "line", "col", "fragment"), [
    ("(setf z 1)", 3, 1, "cannot assign name 'z'"),
    ("(setf MUL 1)", 3, 1, "cannot assign constant 'MUL'"),
    ("(setf x y2)", 3, 9, "unknown name 'y2'"),
    ("(setf x (receive infra9))", 3, 9, "unknown receive device 'infra9'"),
    ("(send motor3 stop)", 3, 1, "unknown send device 'motor3'"),
    ("(send motor1 halt)", 3, 1, "unknown word 'halt'"),
    ("(send light1 fastforward)", 3, 1, "unknown word"),
    ("(setf x (< 1 2))", 3, 9, "cannot store a boolean"),
    ("(setf x (+ (receive switch1) 1))", 3, 12, "needs integers"),
    ("(setf x 99999999999)", 3, 9, "does not fit"),
])
def test_compile_errors_carry_line_and_column(body, line, col, fragment):
    with pytest.raises(CplCompileError) as info:
        check_program(wrap(body))
    assert (info.value.line, info.value.col) == (line, col)
    assert fragment in str(info.value)


def test_semantics_truncating_division_and_nary_operators():
    m, _, _ = run_once(wrap("(setf x (/ -7 2)) (setf y (- 10 1 2 3)) (send main 5)"))
    assert m.value("x") == -3 and m.value("y") == 4
    m, _, _ = run_once(wrap("(setf x (/ 7 -2)) (setf y (* 2 3 4)) (send main 5)"))
    assert m.value("x") == -3 and m.value("y") == 24


def test_cond_takes_first_true_clause_and_integers_are_tests():
    body = "(cond ((= x 1) (setf y 1)) (x (setf y 2)) (true (setf y 3))) (send main 1)"
    assert run_once(wrap(body, "(x 5) (y 0)"))[0].value("y") == 2
    assert run_once(wrap(body, "(x 1) (y 0)"))[0].value("y") == 1
    assert run_once(wrap(body, "(x 0) (y 0)"))[0].value("y") == 3
    body = "(cond ((and (not false) (or false (receive switch2))) (setf y 9))) (send main 1)"
    assert run_once(wrap(body), StaticDevices(brush=(0, 1, 0, 0)))[0].value("y") == 9
    assert run_once(wrap(body), StaticDevices())[0].value("y") == 0


@pytest.mark.parametrize(("body", "bits", "fragment"), [
    ("(setf x (* 50000 50000))", 32, "product 2500000000"),
    ("(setf x (+ 30000 30000))", 16, "sum 60000"),
    ("(setf x (- -30000 30000))", 16, "difference -60000"),
    ("(setf x (/ 5 y))", 32, "division by zero"),
    ("(setf x (/ -32768 -1))", 16, "quotient 32768"),
])
def test_runtime_errors(body, bits, fragment):
    with pytest.raises(CplRuntimeError, match=fragment) as info:
        run_once(wrap(body + " (send main 1)"), bits=bits)
    assert info.value.line == 3


def test_stepping_loop_iterations_and_program_end():
    text = wrap("(setf x 0) (while (< x 3) (setf x (+ x 1)) (send main 2)) (setf y 7)")
    d = StaticDevices()
    m = Machine(text, d)
    assert [m.run_until_pause() for _ in range(3)] == [2, 2, 2]
    assert m.value("x") == 3
    assert m.run_until_pause() is None and m.finished and m.value("y") == 7
    m.reset()
    assert m.run_until_pause() == 2 and m.value("x") == 1


def test_a_loop_that_never_pauses_is_a_runtime_error():
    m = Machine(wrap("(while true (setf x 1))"), StaticDevices(), max_steps=1000)
    with pytest.raises(CplRuntimeError, match="no \\(send main N\\) pause"):
        m.run_until_pause()


def test_devices_are_read_each_iteration():
    d = StaticDevices()
    m = Machine(wrap("(while true (setf x (receive infra3)) (send main 1))"), d)
    m.run_until_pause()
    d.set((0, 0, 77, 0), (0, 0, 0, 0), 0)
    m.run_until_pause()
    assert m.value("x") == 77 and d.reads["infra3"] == 2


def test_shipped_copy_of_appendix_b_matches_the_shared_artefact():
    from ..conftest import DATA, SHARED

    shared = SHARED / "data" / "appendix-b.cpl"
    if not shared.exists():
        pytest.skip("../shared is not beside this checkout")
    assert (DATA / "appendix-b.cpl").read_bytes() == shared.read_bytes()
