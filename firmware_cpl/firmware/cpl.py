# CPL on the board: parse, check and compile a program into MicroPython source (one generator
# function that yields its pauses), compiled once at COMMIT so a tick runs bytecode, never an
# AST walk. The semantics are spec/cpl.md's, as firmware_cpl.interpreter implements them on the
# host: checked two's complement arithmetic of the board's width, division truncating toward
# zero, `and`/`or` short-circuiting, a pause of 0 counting as one tick.

MAX_DEPTH = 100
MAX_INT_DIGITS = 20
MOTOR_WORDS = ("fastforward", "slowforward", "stop", "slowreverse", "fastreverse")
LIGHT_WORDS = ("on", "off")
RECEIVE = {"infra1": "int", "infra2": "int", "infra3": "int", "infra4": "int",
           "switch1": "bool", "switch2": "bool", "switch3": "bool", "switch4": "bool", "hall1": "bool"}
SEND = {"motor1": MOTOR_WORDS, "motor2": MOTOR_WORDS}
for _i in range(1, 9):
    SEND["light%d" % _i] = LIGHT_WORDS
ARITH = ("+", "-", "*", "/")
COMPARE = ("<", ">", "<=", ">=", "=")
LOGIC = ("and", "or")


class CplFault(Exception):
    """A compile or run-time fault; `pos` is (line, col) when known."""

    def __init__(self, message, pos=None):
        super().__init__(message)
        self.message = message
        self.pos = pos


# --- tokens and lists ---------------------------------------------------------------------------
def _name_char(c):
    return c.isalpha() or c.isdigit() or c == "_"


def tokenize(text):
    """(kind, text, line, col) one at a time (no token list: a board's heap is small); kinds lp
    rp file int name op."""
    i, n, line, start = 0, len(text), 1, 0
    while i < n:
        c = text[i]
        col = i - start + 1
        if c == "\n":
            line, start, i = line + 1, i + 1, i + 1
        elif c in " \t\r":
            i += 1
        elif c == ";":
            while i < n and text[i] != "\n":
                i += 1
        elif c == "(":
            yield ("lp", c, line, col)
            i += 1
        elif c == ")":
            yield ("rp", c, line, col)
            i += 1
        elif c == "{":
            j = i
            while j < n and text[j] not in "}\n":
                j += 1
            if j >= n or text[j] != "}":
                raise CplFault("unexpected character '{'", (line, col))
            yield ("file", text[i:j + 1], line, col)
            i = j + 1
        elif c.isdigit() or (c in "+-" and i + 1 < n and text[i + 1].isdigit()):
            j = i + 1
            while j < n and text[j].isdigit():
                j += 1
            if j < n and _name_char(text[j]):
                raise CplFault("unexpected character %r" % text[i], (line, col))
            yield ("int", text[i:j], line, col)
            i = j
        elif c.isalpha() or c == "_":
            j = i + 1
            while j < n and _name_char(text[j]):
                j += 1
            yield ("name", text[i:j], line, col)
            i = j
        elif c in "<>" and i + 1 < n and text[i + 1] == "=":
            yield ("op", text[i:i + 2], line, col)
            i += 2
        elif c in "-+*/<>=" and (i + 1 >= n or text[i + 1] in " \t\r\n()"):
            yield ("op", c, line, col)
            i += 1
        else:
            raise CplFault("unexpected character %r" % c, (line, col))


def read_lists(toks):
    """Nested lists [pos, item...] of tokens, at most MAX_DEPTH deep."""
    stack = [[(1, 1)]]
    for t in toks:
        if t[0] == "lp":
            if len(stack) > MAX_DEPTH:
                raise CplFault("nested deeper than %d parentheses" % MAX_DEPTH, (t[2], t[3]))
            stack.append([(t[2], t[3])])
        elif t[0] == "rp":
            if len(stack) == 1:
                raise CplFault("unbalanced ')'", (t[2], t[3]))
            done = stack.pop()
            stack[-1].append(done)
        else:
            if t[0] == "int" and len(t[1].lstrip("+-")) > MAX_INT_DIGITS:
                raise CplFault("integer literal of %d digits (at most %d)" % (len(t[1]), MAX_INT_DIGITS),
                               (t[2], t[3]))
            stack[-1].append(t)
    if len(stack) > 1:
        raise CplFault("'(' is never closed", stack[-1][0])
    return stack[0][1:]


def _pos(x):
    return x[0] if isinstance(x, list) else (x[2], x[3])


def _is_tok(x, kind=None):
    return isinstance(x, tuple) and (kind is None or x[0] == kind)


def _head(x):
    if not isinstance(x, list) or len(x) < 2 or not _is_tok(x[1]):
        raise CplFault("expected an operator or keyword after '('", _pos(x))
    return x[1][1]


def _expect(x, head, min_items):
    if not isinstance(x, list) or len(x) < 2 or not _is_tok(x[1]) or x[1][1] != head or len(x) - 1 < min_items:
        raise CplFault("expected (%s ...)" % head, _pos(x))
    return x


def _name(x, what):
    if not _is_tok(x, "name"):
        raise CplFault("expected " + what, _pos(x))
    return x[1]


def _int(x, what):
    if not _is_tok(x, "int"):
        raise CplFault("expected %s (an integer)" % what, _pos(x))
    return int(x[1])


# --- parse: expressions ("i"|"b"|"n"|"r"|"op", pos, ...) and statements ---------------------------
def parse_expr(x):
    if _is_tok(x):
        if x[0] == "int":
            return ("i", _pos(x), int(x[1]))
        if x[0] == "name":
            if x[1] in ("true", "false"):
                return ("b", _pos(x), x[1] == "true")
            return ("n", _pos(x), x[1])
        raise CplFault("unexpected %r in an expression" % x[1], _pos(x))
    head, args = _head(x), x[2:]
    if head == "receive":
        if len(args) != 1:
            raise CplFault("(receive DEVICE) takes one device", _pos(x))
        return ("r", _pos(x), _name(args[0], "a device name"))
    if head in ARITH or head in LOGIC:
        if len(args) < 2:
            raise CplFault("(%s ...) needs at least two operands" % head, _pos(x))
        return ("op", _pos(x), head, [parse_expr(a) for a in args])
    if head in COMPARE:
        if len(args) != 2:
            raise CplFault("(%s a b) takes exactly two operands" % head, _pos(x))
        return ("op", _pos(x), head, [parse_expr(a) for a in args])
    if head == "not":
        if len(args) != 1:
            raise CplFault("(not x) takes one operand", _pos(x))
        return ("op", _pos(x), "not", [parse_expr(args[0])])
    raise CplFault("unknown operator %r" % head, _pos(x))


def parse_stmt(x):
    if not isinstance(x, list):
        raise CplFault("expected a statement '(...)'", _pos(x))
    head, args = _head(x), x[2:]
    if head == "setf":
        if len(args) != 2:
            raise CplFault("(setf NAME expr) takes a name and an expression", _pos(x))
        return ("set", _pos(x), _name(args[0], "a variable name"), parse_expr(args[1]))
    if head == "send":
        if len(args) != 2:
            raise CplFault("(send DEVICE WORD) takes a device and a word", _pos(x))
        dev = _name(args[0], "a device name")
        if dev == "main":
            ticks = _int(args[1], "a pause in board ticks")
            if ticks < 0:
                raise CplFault("a pause cannot be negative", _pos(args[1]))
            return ("pause", _pos(x), ticks)
        return ("send", _pos(x), dev, _name(args[1], "a command word"))
    if head == "while":
        if not args:
            raise CplFault("(while test stmt*) needs a test", _pos(x))
        return ("while", _pos(x), parse_expr(args[0]), [parse_stmt(s) for s in args[1:]])
    if head == "cond":
        if not args:
            raise CplFault("(cond (test stmt*)+) needs at least one clause", _pos(x))
        clauses = []
        for c in args:
            if not isinstance(c, list) or len(c) < 2:
                raise CplFault("a cond clause is (test stmt*)", _pos(c))
            clauses.append((parse_expr(c[1]), [parse_stmt(s) for s in c[2:]]))
        return ("cond", _pos(x), clauses)
    raise CplFault("unknown statement %r" % head, _pos(x))


def parse(text):
    """(facts, locals in order, body)."""
    tops = read_lists(tokenize(text))
    if not tops:
        raise CplFault("empty program", (1, 1))
    if len(tops) > 1:
        raise CplFault("only one (team ...) form is allowed", _pos(tops[1]))
    team = _expect(tops[0], "team", 4)
    if len(team) != 5:
        raise CplFault("expected (team NAME (config ...) (cp main () ...))", _pos(team))
    _name(team[2], "a team name")
    config = _expect(team[3], "config", 2)
    if not _is_tok(config[2], "file"):
        raise CplFault("expected {FILE} in config", _pos(config[2]))
    facts = {}
    for f in config[3:]:
        fact = _expect(f, "fact", 2)
        if len(fact) != 3:
            raise CplFault("expected (fact (int (NAME INT)))", _pos(fact))
        typ = _expect(fact[2], "int", 1)
        for b in typ[2:]:
            if not isinstance(b, list) or len(b) != 3:
                raise CplFault("expected (NAME INT)", _pos(b))
            fname = _name(b[1], "a constant name")
            if fname in facts:
                raise CplFault("constant %r defined twice" % fname, _pos(b))
            facts[fname] = (_int(b[2], "the constant's value"), _pos(b))
    cp = _expect(team[4], "cp", 4)
    if _name(cp[2], "'main'") != "main":
        raise CplFault("the process must be called main", _pos(cp[2]))
    if not isinstance(cp[3], list) or len(cp[3]) != 1:
        raise CplFault("expected an empty parameter list ()", _pos(cp[3]))
    env = _expect(cp[4], "env", 1)
    if len(env) != 3:
        raise CplFault("expected (env (local (int binding*)))", _pos(env))
    local = _expect(env[2], "local", 1)
    if len(local) != 3:
        raise CplFault("expected (local (int binding*))", _pos(local))
    ints = _expect(local[2], "int", 0)
    names, inits = [], []
    for b in ints[2:]:
        if not isinstance(b, list) or len(b) != 3:
            raise CplFault("expected a binding (NAME INT)", _pos(b))
        vname = _name(b[1], "a variable name")
        if vname in names or vname in facts:
            raise CplFault("name %r defined twice" % vname, _pos(b))
        names.append(vname)
        inits.append((_int(b[2], "an initial value"), _pos(b)))
    return facts, names, inits, [parse_stmt(s) for s in cp[5:]]


# --- check and generate ----------------------------------------------------------------------------
class _Gen:
    def __init__(self, facts, names, lo, hi):
        self.facts, self.slots, self.lo, self.hi = facts, {n: i for i, n in enumerate(names)}, lo, hi
        self.lines = []
        self.poss = []  # positions referenced by the generated code (P[k])

    def pos(self, p):
        self.poss.append(p)
        return len(self.poss) - 1

    def typ(self, e):
        k = e[0]
        if k == "i":
            if not self.lo <= e[2] <= self.hi:
                raise CplFault("literal %d does not fit the board's integers" % e[2], e[1])
            return "int"
        if k == "b":
            return "bool"
        if k == "n":
            if e[2] not in self.slots and e[2] not in self.facts:
                raise CplFault("unknown name %r" % e[2], e[1])
            return "int"
        if k == "r":
            if e[2] not in RECEIVE:
                raise CplFault("unknown receive device %r" % e[2], e[1])
            return RECEIVE[e[2]]
        types = [self.typ(a) for a in e[3]]
        op = e[2]
        if op in ARITH or op in COMPARE:
            for a, t in zip(e[3], types):
                if t != "int" and not (op == "=" and len(set(types)) == 1):
                    raise CplFault("(%s ...) needs integers, got a boolean" % op, a[1])
            return "int" if op in ARITH else "bool"
        return "bool"

    def expr(self, e):
        k = e[0]
        if k in ("i", "b"):
            return repr(e[2])
        if k == "n":
            if e[2] in self.slots:
                return "L[%d]" % self.slots[e[2]]
            return repr(self.facts[e[2]][0])
        if k == "r":
            return "R(%r)" % e[2]
        op, args = e[2], [self.expr(a) for a in e[3]]
        if op in ("+", "-", "*"):
            p, acc = self.pos(e[1]), args[0]
            for a in args[1:]:
                acc = "C(%s %s %s, %d)" % (acc, op, a, p)
            return acc
        if op == "/":
            p, acc = self.pos(e[1]), args[0]
            for a in args[1:]:
                acc = "D(%s, %s, %d)" % (acc, a, p)
            return acc
        if op in COMPARE:
            return "(%s %s %s)" % (args[0], "==" if op == "=" else op, args[1])
        if op == "not":
            return "(not %s)" % args[0]
        return "(" + (" %s " % op).join("bool(%s)" % a for a in args) + ")"

    def block(self, stmts, ind):
        if not stmts:
            self.lines.append(ind + "pass")
        for s in stmts:
            self.stmt(s, ind)

    def stmt(self, s, ind):
        k = s[0]
        if k == "set":
            if s[2] not in self.slots:
                raise CplFault("cannot assign %s %r" % ("constant" if s[2] in self.facts else "name", s[2]), s[1])
            if self.typ(s[3]) != "int":
                raise CplFault("cannot store a boolean in int variable %r" % s[2], s[3][1])
            self.lines.append("%sL[%d] = %s" % (ind, self.slots[s[2]], self.expr(s[3])))
        elif k == "send":
            if s[2] not in SEND:
                raise CplFault("unknown send device %r" % s[2], s[1])
            if s[3] not in SEND[s[2]]:
                raise CplFault("unknown word %r for %s (expected one of %s)" % (s[3], s[2], ", ".join(SEND[s[2]])),
                               s[1])
            self.lines.append("%sW(%r, %r)" % (ind, s[2], s[3]))
        elif k == "pause":
            self.lines.append("%syield %d" % (ind, s[2]))
        elif k == "while":
            self.typ(s[2])
            self.lines.append("%swhile %s:" % (ind, self.expr(s[2])))
            self.lines.append("%s    S(%d)" % (ind, self.pos(s[1])))
            self.block(s[3], ind + "    ")
        elif k == "cond":
            for j, (test, body) in enumerate(s[2]):
                self.typ(test)
                self.lines.append("%s%s %s:" % (ind, "if" if j == 0 else "elif", self.expr(test)))
                self.block(body, ind + "    ")


def _collect():
    try:
        import gc

        gc.collect()
    except ImportError:
        pass


class Program:
    """A compiled program: `start(read, write)` gives a fresh generator of its pauses."""

    def __init__(self, text, int_bits=32, max_steps=200000, max_ms=1000, ticks_ms=None):
        lo, hi = -(1 << (int_bits - 1)), (1 << (int_bits - 1)) - 1
        facts, names, inits, body = parse(text)
        for name, (v, p) in list(facts.items()):
            if not lo <= v <= hi:
                raise CplFault("%s = %d does not fit %d-bit integers" % (name, v, int_bits), p)
        for name, (v, p) in zip(names, inits):
            if not lo <= v <= hi:
                raise CplFault("%s = %d does not fit %d-bit integers" % (name, v, int_bits), p)
        g = _Gen(facts, names, lo, hi)
        g.lines.append("def main(L, R, W, C, D, S):")
        g.block(body, "    ")
        g.lines.append("    if False:")
        g.lines.append("        yield 0")
        body = None
        source = "\n".join(g.lines) + "\n"
        g.lines = None
        _collect()
        scope = {}
        exec(source, scope)
        self.main = scope["main"]
        self.source = source
        self.poss = g.poss
        self.inits = [v for v, _ in inits]
        self.lo, self.hi, self.int_bits = lo, hi, int_bits
        self.max_steps, self.max_ms = max_steps, max_ms
        self.ticks_ms = ticks_ms
        self.steps = 0
        self.t0 = 0

    def start(self, read, write):
        lo, hi, poss, bits = self.lo, self.hi, self.poss, self.int_bits

        def C(v, p):
            if v > hi or v < lo:
                raise CplFault("integer overflow: %d exceeds the %d-bit range" % (v, bits), poss[p])
            return v

        def D(a, d, p):
            if d == 0:
                raise CplFault("division by zero", poss[p])
            q = abs(a) // abs(d)
            v = q if (a >= 0) == (d > 0) else -q
            if v > hi:
                raise CplFault("integer overflow: quotient %d exceeds the %d-bit range" % (v, bits), poss[p])
            return v

        prog = self

        def S(p):
            prog.steps += 1
            if prog.steps > prog.max_steps:
                raise CplFault("no (send main N) pause within %d loop iterations" % prog.max_steps, poss[p])
            if prog.ticks_ms is not None and prog.steps & 63 == 0 and prog.ticks_ms() - prog.t0 > prog.max_ms:
                raise CplFault("no (send main N) pause within %d ms" % prog.max_ms, poss[p])

        return self.main(list(self.inits), read, write, C, D, S)

    def step(self, gen):
        """Run to the next pause: its ticks, or None when the program ended."""
        self.steps = 0
        if self.ticks_ms is not None:
            self.t0 = self.ticks_ms()
        try:
            return next(gen)
        except StopIteration:
            return None
