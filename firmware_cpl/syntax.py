"""CPL tokenizer and parser (spec/cpl.md) into a small AST with line:col positions."""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from firmware_cpl.errors import CplSyntaxError

_TOKEN = re.compile(r"""
    (?P<ws>[ \t\r\n]+) | (?P<comment>;[^\n]*) | (?P<lp>\() | (?P<rp>\)) |
    (?P<file>\{[^}\n]*\}) | (?P<int>[+-]?\d+(?![A-Za-z0-9_])) | (?P<name>[A-Za-z_][A-Za-z0-9_]*) |
    (?P<op><=|>=|[-+*/<>=](?=[\s()]|$))
""", re.VERBOSE)


@dataclass(frozen=True)
class Tok:
    kind: str  # lp rp file int name op
    text: str
    line: int
    col: int


@dataclass
class SExp:
    """A parenthesised list."""

    items: list[SExp | Tok]
    line: int
    col: int


def tokenize(text: str) -> list[Tok]:
    """Tokens with positions; comments and whitespace dropped."""
    toks: list[Tok] = []
    pos, line, line_start = 0, 1, 0
    n = len(text)
    while pos < n:
        m = _TOKEN.match(text, pos)
        if m is None:
            col = pos - line_start + 1
            raise CplSyntaxError(f"unexpected character {text[pos]!r}", line, col)
        kind = m.lastgroup or ""
        tok_text = m.group()
        if kind not in ("ws", "comment"):
            toks.append(Tok(kind, tok_text, line, pos - line_start + 1))
        nl = tok_text.count("\n")
        if nl:
            line += nl
            line_start = m.start() + tok_text.rindex("\n") + 1
        pos = m.end()
    return toks


MAX_DEPTH = 100  # nesting of parentheses: far beyond any program (Appendix B nests 12 deep)
MAX_INT_DIGITS = 20  # an integer literal beyond 64 bits is no program's constant


def read_sexps(toks: list[Tok]) -> list[SExp | Tok]:
    """Group tokens into nested lists (at most MAX_DEPTH deep, so nothing later recurses deeper)."""
    stack: list[SExp] = [SExp([], 1, 1)]
    for t in toks:
        if t.kind == "lp":
            if len(stack) > MAX_DEPTH:
                raise CplSyntaxError(f"nested deeper than {MAX_DEPTH} parentheses", t.line, t.col)
            stack.append(SExp([], t.line, t.col))
        elif t.kind == "rp":
            if len(stack) == 1:
                raise CplSyntaxError("unbalanced ')'", t.line, t.col)
            done = stack.pop()
            stack[-1].items.append(done)
        else:
            if t.kind == "int" and len(t.text.lstrip("+-")) > MAX_INT_DIGITS:
                raise CplSyntaxError(f"integer literal of {len(t.text)} digits (at most {MAX_INT_DIGITS})",
                                     t.line, t.col)
            stack[-1].items.append(t)
    if len(stack) > 1:
        open_ = stack[-1]
        raise CplSyntaxError("'(' is never closed", open_.line, open_.col)
    return stack[0].items


# --- AST ------------------------------------------------------------------------------------
@dataclass
class Node:
    line: int
    col: int


@dataclass
class Int(Node):
    value: int


@dataclass
class Bool(Node):
    value: bool


@dataclass
class Name(Node):
    name: str


@dataclass
class Receive(Node):
    device: str


@dataclass
class Op(Node):
    op: str  # + - * / and or < > <= >= = not
    args: list[Node]


@dataclass
class Setf(Node):
    name: str
    expr: Node


@dataclass
class Send(Node):
    device: str
    word: str | None  # None for (send main N)
    ticks: int | None


@dataclass
class While(Node):
    test: Node
    body: list[Node]


@dataclass
class Cond(Node):
    clauses: list[tuple[Node, list[Node]]]


@dataclass
class Program:
    team: str
    config_file: str
    facts: dict[str, int]
    locals: dict[str, int]
    body: list[Node]
    positions: dict[str, tuple[int, int]] = field(default_factory=dict)


ARITH = ("+", "-", "*", "/")
LOGIC = ("and", "or")
COMPARE = ("<", ">", "<=", ">=", "=")


def _where(x: SExp | Tok) -> tuple[int, int]:
    return x.line, x.col


def _fail(x: SExp | Tok, msg: str) -> CplSyntaxError:
    return CplSyntaxError(msg, *_where(x))


def _name(x: SExp | Tok, what: str) -> str:
    if not isinstance(x, Tok) or x.kind != "name":
        raise _fail(x, f"expected {what}")
    return x.text


def _head(x: SExp | Tok) -> str | None:
    if isinstance(x, SExp) and x.items and isinstance(x.items[0], Tok):
        return x.items[0].text
    return None


def _expect(x: SExp | Tok, head: str, min_len: int = 1) -> SExp:
    if not isinstance(x, SExp) or _head(x) != head or len(x.items) < min_len:
        raise _fail(x, f"expected ({head} ...)")
    return x


def _int(x: SExp | Tok, what: str) -> int:
    if not isinstance(x, Tok) or x.kind != "int":
        raise _fail(x, f"expected {what} (an integer)")
    return int(x.text)


def _ops_head(x: SExp) -> str:
    first = x.items[0] if x.items else None
    if not isinstance(first, Tok):
        raise _fail(x, "expected an operator or keyword after '('")
    return first.text


def parse_expr(x: SExp | Tok) -> Node:
    """An expression."""
    line, col = _where(x)
    if isinstance(x, Tok):
        if x.kind == "int":
            return Int(line, col, int(x.text))
        if x.kind == "name":
            if x.text in ("true", "false"):
                return Bool(line, col, x.text == "true")
            return Name(line, col, x.text)
        raise _fail(x, f"unexpected {x.text!r} in an expression")
    head = _ops_head(x)
    args = x.items[1:]
    if head == "receive":
        if len(args) != 1:
            raise _fail(x, "(receive DEVICE) takes one device")
        return Receive(line, col, _name(args[0], "a device name"))
    if head in ARITH or head in LOGIC:
        if len(args) < 2:
            raise _fail(x, f"({head} ...) needs at least two operands")
        return Op(line, col, head, [parse_expr(a) for a in args])
    if head in COMPARE:
        if len(args) != 2:
            raise _fail(x, f"({head} a b) takes exactly two operands")
        return Op(line, col, head, [parse_expr(a) for a in args])
    if head == "not":
        if len(args) != 1:
            raise _fail(x, "(not x) takes one operand")
        return Op(line, col, "not", [parse_expr(args[0])])
    raise _fail(x, f"unknown operator {head!r}")


def parse_stmt(x: SExp | Tok) -> Node:
    """A statement."""
    if not isinstance(x, SExp):
        raise _fail(x, "expected a statement '(...)'")
    line, col = _where(x)
    head = _ops_head(x)
    args = x.items[1:]
    if head == "setf":
        if len(args) != 2:
            raise _fail(x, "(setf NAME expr) takes a name and an expression")
        return Setf(line, col, _name(args[0], "a variable name"), parse_expr(args[1]))
    if head == "send":
        if len(args) != 2:
            raise _fail(x, "(send DEVICE WORD) takes a device and a word")
        dev = _name(args[0], "a device name")
        if dev == "main":
            ticks = _int(args[1], "a pause in board ticks")
            if ticks < 0:
                raise _fail(args[1], "a pause cannot be negative")
            return Send(line, col, dev, None, ticks)
        return Send(line, col, dev, _name(args[1], "a command word"), None)
    if head == "while":
        if not args:
            raise _fail(x, "(while test stmt*) needs a test")
        return While(line, col, parse_expr(args[0]), [parse_stmt(s) for s in args[1:]])
    if head == "cond":
        if not args:
            raise _fail(x, "(cond (test stmt*)+) needs at least one clause")
        clauses = []
        for c in args:
            if not isinstance(c, SExp) or not c.items:
                raise _fail(c, "a cond clause is (test stmt*)")
            clauses.append((parse_expr(c.items[0]), [parse_stmt(s) for s in c.items[1:]]))
        return Cond(line, col, clauses)
    raise _fail(x, f"unknown statement {head!r}")


def parse(text: str) -> Program:
    """Parse a whole program.

    Raises:
        CplSyntaxError: with line and column.
    """
    tops = read_sexps(tokenize(text))
    if not tops:
        raise CplSyntaxError("empty program", 1, 1)
    if len(tops) > 1:
        raise _fail(tops[1], "only one (team ...) form is allowed")
    team = _expect(tops[0], "team", 4)
    if len(team.items) != 4:
        raise _fail(team, "expected (team NAME (config ...) (cp main () ...))")
    name = _name(team.items[1], "a team name")
    config = _expect(team.items[2], "config", 2)
    file_tok = config.items[1]
    if not isinstance(file_tok, Tok) or file_tok.kind != "file":
        raise _fail(file_tok, "expected {FILE} in config")
    facts: dict[str, int] = {}
    positions: dict[str, tuple[int, int]] = {}
    for f in config.items[2:]:
        fact = _expect(f, "fact", 2)
        if len(fact.items) != 2:
            raise _fail(fact, "expected (fact (int (NAME INT)))")
        typ = _expect(fact.items[1], "int", 2)
        for b in typ.items[1:]:
            if not isinstance(b, SExp) or len(b.items) != 2:
                raise _fail(b, "expected (NAME INT)")
            fname = _name(b.items[0], "a constant name")
            if fname in facts:
                raise _fail(b, f"constant {fname!r} defined twice")
            facts[fname] = _int(b.items[1], "the constant's value")
            positions[fname] = _where(b)
    cp = _expect(team.items[3], "cp", 4)
    if _name(cp.items[1], "'main'") != "main":
        raise _fail(cp.items[1], "the process must be called main")
    if not isinstance(cp.items[2], SExp) or cp.items[2].items:
        raise _fail(cp.items[2], "expected an empty parameter list ()")
    env = _expect(cp.items[3], "env", 2)
    if len(env.items) != 2:
        raise _fail(env, "expected (env (local (int binding*)))")
    local = _expect(env.items[1], "local", 2)
    if len(local.items) != 2:
        raise _fail(local, "expected (local (int binding*))")
    ints = _expect(local.items[1], "int", 1)
    locals_: dict[str, int] = {}
    for b in ints.items[1:]:
        if not isinstance(b, SExp) or len(b.items) != 2:
            raise _fail(b, "expected a binding (NAME INT)")
        vname = _name(b.items[0], "a variable name")
        if vname in locals_ or vname in facts:
            raise _fail(b, f"name {vname!r} defined twice")
        locals_[vname] = _int(b.items[1], "an initial value")
        positions[vname] = _where(b)
    body = [parse_stmt(s) for s in cp.items[4:]]
    return Program(name, file_tok.text[1:-1], facts, locals_, body, positions)
