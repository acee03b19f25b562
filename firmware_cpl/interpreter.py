"""CPL semantic check and interpreter: the program compiled to Python closures.

Types are checked statically (ints vs booleans), so running needs no type tests; every
arithmetic result is checked against the board's integer width at run time.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from typing import Any

from firmware_cpl.devices import RECEIVE_DEVICES, SEND_DEVICES, Devices
from firmware_cpl.errors import CplCompileError, CplRuntimeError
from firmware_cpl.syntax import (
    ARITH,
    COMPARE,
    Bool,
    Cond,
    Int,
    Name,
    Node,
    Op,
    Program,
    Receive,
    Send,
    Setf,
    While,
    parse,
)

Env = list  # local variable slots
DEFAULT_MAX_STEPS = 200_000
DEFAULT_MAX_SECONDS = 1.0


def _pauses(stmts: list[Node]) -> bool:
    for s in stmts:
        if isinstance(s, Send) and s.device == "main":
            return True
        if isinstance(s, While) and _pauses(s.body):
            return True
        if isinstance(s, Cond) and any(_pauses(b) for _, b in s.clauses):
            return True
    return False


class Machine:
    """A program loaded on a board: run it pause by pause.

    Args:
        program: parsed program (or its text).
        devices: where `receive` reads and `send` writes.
        int_bits: the board's integer width (the CPL int range is two's complement).
        max_steps: loop iterations allowed between two pauses before the program is
            declared stuck (a runtime error, as a real board's watchdog would).
        max_seconds: wall-clock time allowed between two pauses (checked every 64 loop
            iterations): a loop with a huge body is stuck long before max_steps.

    Raises:
        CplCompileError: unknown names/devices/words, type errors, literals out of range.
    """

    def __init__(self, program: Program | str, devices: Devices, *, int_bits: int = 32,
                 max_steps: int = DEFAULT_MAX_STEPS, max_seconds: float = DEFAULT_MAX_SECONDS):
        if isinstance(program, str):
            program = parse(program)
        if int_bits < 8:
            raise ValueError(f"int_bits must be >= 8, got {int_bits}")
        self.program = program
        self.devices = devices
        self.int_bits = int_bits
        self.lo = -(1 << (int_bits - 1))
        self.hi = (1 << (int_bits - 1)) - 1
        self.max_steps = max_steps
        self.max_seconds = max_seconds
        self._deadline = math.inf
        self.slots = {name: i for i, name in enumerate(program.locals)}
        for name, value in list(program.facts.items()) + list(program.locals.items()):
            if not self.lo <= value <= self.hi:
                line, col = program.positions.get(name, (None, None))
                raise CplCompileError(f"{name} = {value} does not fit {int_bits}-bit integers", line, col)
        self._steps = 0
        body = program.body
        self._main = self._block_gen(body)
        self.pauses = _pauses(body)
        self.env: Env = []
        self._gen: Iterator[int] | None = None
        self.finished = False
        self.reset()

    # -- running -------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to the top of the program with fresh locals."""
        self.env = list(self.program.locals.values())
        self._gen = self._main(self.env)
        self.finished = False
        self._steps = 0

    def run_until_pause(self) -> int | None:
        """Run to the next `(send main N)`; return N, or None when the program ended.

        Raises:
            CplRuntimeError: overflow, division by zero, or no pause within max_steps.
        """
        if self.finished or self._gen is None:
            return None
        self._steps = 0
        self._deadline = time.monotonic() + self.max_seconds
        try:
            return next(self._gen)
        except StopIteration:
            self.finished = True
            return None

    def value(self, name: str) -> int | bool:
        """Current value of a local or constant."""
        if name in self.slots:
            return self.env[self.slots[name]]
        return self.program.facts[name]

    # -- static checks and closure compilation ---------------------------------------------
    def _type(self, node: Node) -> str:
        if isinstance(node, Int):
            if not self.lo <= node.value <= self.hi:
                raise CplCompileError(f"literal {node.value} does not fit {self.int_bits}-bit integers",
                                      node.line, node.col)
            return "int"
        if isinstance(node, Bool):
            return "bool"
        if isinstance(node, Name):
            if node.name not in self.slots and node.name not in self.program.facts:
                raise CplCompileError(f"unknown name {node.name!r}", node.line, node.col)
            return "int"
        if isinstance(node, Receive):
            if node.device not in RECEIVE_DEVICES:
                raise CplCompileError(f"unknown receive device {node.device!r}", node.line, node.col)
            return RECEIVE_DEVICES[node.device]
        if isinstance(node, Op):
            types = [self._type(a) for a in node.args]
            if node.op in ARITH or node.op in COMPARE:
                for a, t in zip(node.args, types):
                    if t != "int" and not (node.op == "=" and len(set(types)) == 1):
                        raise CplCompileError(f"({node.op} ...) needs integers, got a boolean",
                                              a.line, a.col)
                return "int" if node.op in ARITH else "bool"
            return "bool"
        raise CplCompileError("not an expression", node.line, node.col)

    def _overflow(self, node: Node, what: str) -> CplRuntimeError:
        return CplRuntimeError(f"integer overflow: {what} exceeds the {self.int_bits}-bit range",
                               node.line, node.col)

    def _checked_expr(self, node: Node) -> Callable[[Env], Any]:
        """Type-check a whole expression once, then compile it."""
        self._type(node)
        return self._expr(node)

    def _expr(self, node: Node) -> Callable[[Env], Any]:
        """Compile an expression already checked by `_type`."""
        lo, hi = self.lo, self.hi
        if isinstance(node, (Int, Bool)):
            const = node.value
            return lambda env: const
        if isinstance(node, Name):
            if node.name in self.slots:
                i = self.slots[node.name]
                return lambda env: env[i]
            const = self.program.facts[node.name]
            return lambda env: const
        if isinstance(node, Receive):
            dev = node.device
            devices = self.devices
            if RECEIVE_DEVICES[dev] == "bool":
                return lambda env: bool(devices.read(dev))
            return lambda env: int(devices.read(dev))
        assert isinstance(node, Op)
        fs = [self._expr(a) for a in node.args]
        op = node.op
        if op in ("+", "-", "*"):
            first, rest = fs[0], fs[1:]
            overflow = self._overflow

            if op == "+":
                def f(env: Env) -> int:
                    acc = first(env)
                    for g in rest:
                        acc += g(env)
                        if acc > hi or acc < lo:
                            raise overflow(node, f"sum {acc}")
                    return acc
            elif op == "-":
                def f(env: Env) -> int:
                    acc = first(env)
                    for g in rest:
                        acc -= g(env)
                        if acc > hi or acc < lo:
                            raise overflow(node, f"difference {acc}")
                    return acc
            else:
                def f(env: Env) -> int:
                    acc = first(env)
                    for g in rest:
                        acc *= g(env)
                        if acc > hi or acc < lo:
                            raise overflow(node, f"product {acc}")
                    return acc
            return f
        if op == "/":
            first, rest = fs[0], fs[1:]

            def div(env: Env) -> int:
                acc = first(env)
                for g in rest:
                    d = g(env)
                    if d == 0:
                        raise CplRuntimeError("division by zero", node.line, node.col)
                    q = abs(acc) // abs(d)
                    acc = q if (acc >= 0) == (d > 0) else -q
                    if acc > hi:  # only MIN / -1
                        raise self._overflow(node, f"quotient {acc}")
                return acc
            return div
        if op in COMPARE:
            a, b = fs
            table: dict[str, Callable[[Env], bool]] = {
                "<": lambda env: a(env) < b(env), ">": lambda env: a(env) > b(env),
                "<=": lambda env: a(env) <= b(env), ">=": lambda env: a(env) >= b(env),
                "=": lambda env: a(env) == b(env),
            }
            return table[op]
        if op == "and":
            return lambda env: all(bool(g(env)) for g in fs)
        if op == "or":
            return lambda env: any(bool(g(env)) for g in fs)
        if op == "not":
            g0 = fs[0]
            return lambda env: not g0(env)
        raise CplCompileError(f"unknown operator {op!r}", node.line, node.col)

    def _stmt(self, node: Node) -> Callable[[Env], None]:
        """A statement without pauses as a plain function."""
        if isinstance(node, Setf):
            if node.name not in self.slots:
                what = "constant" if node.name in self.program.facts else "name"
                raise CplCompileError(f"cannot assign {what} {node.name!r}", node.line, node.col)
            if self._type(node.expr) != "int":
                raise CplCompileError(f"cannot store a boolean in int variable {node.name!r}",
                                      node.expr.line, node.expr.col)
            i = self.slots[node.name]
            f = self._expr(node.expr)  # checked just above

            def setf(env: Env) -> None:
                env[i] = f(env)
            return setf
        if isinstance(node, Send):
            if node.device not in SEND_DEVICES:
                raise CplCompileError(f"unknown send device {node.device!r}", node.line, node.col)
            if node.word not in SEND_DEVICES[node.device]:
                raise CplCompileError(f"unknown word {node.word!r} for {node.device} (expected one of "
                                      + ", ".join(SEND_DEVICES[node.device]) + ")", node.line, node.col)
            write, dev, word = self.devices.write, node.device, node.word
            return lambda env: write(dev, word)
        if isinstance(node, Cond):
            clauses = [(self._checked_expr(t), self._plain_block(b)) for t, b in node.clauses]

            def cond(env: Env) -> None:
                for test, body in clauses:
                    if test(env):
                        body(env)
                        return
            return cond
        if isinstance(node, While):
            test, body = self._checked_expr(node.test), self._plain_block(node.body)

            def loop(env: Env) -> None:
                while test(env):
                    self._step(node)
                    body(env)
            return loop
        raise CplCompileError("not a statement", node.line, node.col)

    def _step(self, node: Node) -> None:
        self._steps += 1
        if self._steps > self.max_steps:
            raise CplRuntimeError(f"no (send main N) pause within {self.max_steps} loop iterations",
                                  node.line, node.col)
        if self._steps & 63 == 0 and time.monotonic() > self._deadline:
            raise CplRuntimeError(f"no (send main N) pause within {self.max_seconds:g} s", node.line, node.col)

    def _plain_block(self, stmts: list[Node]) -> Callable[[Env], None]:
        fs = [self._stmt(s) for s in stmts]

        def block(env: Env) -> None:
            for f in fs:
                f(env)
        return block

    def _gen_stmt(self, node: Node) -> Callable[[Env], Iterator[int]]:
        if isinstance(node, Send) and node.device == "main":
            ticks = node.ticks or 0

            def pause(env: Env) -> Iterator[int]:
                yield ticks
            return pause
        if isinstance(node, While):
            test, body = self._checked_expr(node.test), self._block_gen(node.body)

            def loop(env: Env) -> Iterator[int]:
                while test(env):
                    self._step(node)
                    yield from body(env)
            return loop
        if isinstance(node, Cond):
            clauses = [(self._checked_expr(t), self._block_gen(b)) for t, b in node.clauses]

            def cond(env: Env) -> Iterator[int]:
                for test, body in clauses:
                    if test(env):
                        yield from body(env)
                        return
            return cond
        raise CplCompileError("not a statement", node.line, node.col)

    def _block_gen(self, stmts: list[Node]) -> Callable[[Env], Iterator[int]]:
        items: list[tuple[bool, Any]] = []
        for s in stmts:
            if _pauses([s]):
                items.append((True, self._gen_stmt(s)))
            else:
                items.append((False, self._stmt(s)))

        def block(env: Env) -> Iterator[int]:
            for gen, f in items:
                if gen:
                    yield from f(env)
                else:
                    f(env)
        return block


def check_program(text: str, *, int_bits: int = 32) -> Program:
    """Parse and statically check a program (what a board's COMMIT does).

    Raises:
        CplSyntaxError, CplCompileError: with line and column.
    """
    from firmware_cpl.devices import StaticDevices

    program = parse(text)
    Machine(program, StaticDevices(), int_bits=int_bits)
    return program
