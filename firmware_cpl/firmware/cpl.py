# CPL on the board: parse, check and translate a program into MicroPython source (helper
# functions and one generator function that yields its pauses), written to a file that cplrun
# compiles once at COMMIT, so a tick runs bytecode, never an AST walk. This module is the
# translator only: cplrun imports it for a translation and drops it before MicroPython compiles
# the generated source, so its code is never on the heap beside MicroPython's compiler. The semantics are
# spec/cpl.md's, as firmware_cpl.interpreter implements them on the host: checked two's
# complement arithmetic of the board's width, division truncating toward zero, `and`/`or`
# short-circuiting, a pause of 0 counting as one tick.

from array import array

from cplrun import MOTOR_WORDS, CplFault, Program, program_bytes  # noqa: F401 - Program: for callers importing cpl

MAX_DEPTH = 100
OUTLINE_MIN = 160  # bytes of generated code: shorter runs stay in place (a call costs more than it saves)
OUTLINE_MAX = 350  # a longer run is cut into helpers of about this size
MAX_INT_DIGITS = 20
LIGHT_WORDS = ("on", "off")
RECEIVE = {"infra1": "int", "infra2": "int", "infra3": "int", "infra4": "int",
           "switch1": "bool", "switch2": "bool", "switch3": "bool", "switch4": "bool", "hall1": "bool"}
SEND = {"motor1": MOTOR_WORDS, "motor2": MOTOR_WORDS}
for _i in range(1, 9):
    SEND["light%d" % _i] = LIGHT_WORDS
ARITH = ("+", "-", "*", "/")
COMPARE = ("<", ">", "<=", ">=", "=")
LOGIC = ("and", "or")


def _name_char(c):
    return c.isalpha() or c.isdigit() or c == "_"


def _lines(text, path):
    """The program's lines, each with its newline: from `text`, or read from the file `path` a
    line at a time (the board never holds the whole text, whose one block a fragmented heap may
    not have room for)."""
    if path is not None:
        with open(path) as f:
            while True:
                ln = f.readline()
                if not ln:
                    return
                yield ln
    i, n = 0, len(text)
    while i < n:
        j = text.find("\n", i)
        j = n if j < 0 else j + 1
        yield text[i:j]
        i = j


def tokenize(text, path=None):
    """(kind, text, line, col) one at a time (no token list: a board's heap is small); kinds lp
    rp file int name op. Tokens never span lines."""
    for line, ln in enumerate(_lines(text, path), 1):
        yield from _line_tokens(ln, line)


def _line_tokens(text, line):
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        col = i + 1
        if c in " \t\r\n":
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


def sizes(size):
    """(names, ints, main, helper) for a program of `size` bytes: the bytes of the name table, the
    entries of the integer tables, and the bytes of main's and of the helpers' source buffers."""
    return max(256, size // 4), max(32, size // 40), max(1024, size // 6), 2 * OUTLINE_MAX + 256


def _move(buf, src, dst, n, chunk):
    """Move buf[src:src + n] to buf[dst:dst + n] (the two may overlap) through `chunk`, a piece
    at a time, in the order that never writes over bytes not yet moved; nothing is allocated
    but small memoryviews."""
    if n <= 0 or src == dst:
        return
    view, cv, step = memoryview(buf), memoryview(chunk), len(chunk)
    if dst < src:  # to the left: front to back
        off = 0
        while off < n:
            m = min(step, n - off)
            cv[:m] = view[src + off:src + off + m]
            view[dst + off:dst + off + m] = cv[:m]
            off += m
    else:  # to the right: back to front
        end = n
        while end > 0:
            m = min(step, end)
            cv[:m] = view[src + end - m:src + end]
            view[dst + end - m:dst + end] = cv[:m]
            end -= m


class _Out:
    """The generated source, written into one buffer allocated before compiling starts (while the
    heap is still in one piece): no list of line strings and no large join at the end."""

    def __init__(self, capacity):
        self.buf = bytearray(capacity)
        self.n = 0
        self.count = 0

    def append(self, line):
        b = line.encode()
        end = self.n + len(b) + 1
        if end > len(self.buf):  # rare: grow (one reallocation)
            self.buf.extend(bytearray(max(end - len(self.buf), len(self.buf) // 2)))
        self.buf[self.n:end - 1] = b
        self.buf[end - 1] = 10
        self.n = end
        self.count += 1

    def __len__(self):
        return self.count

    def source(self):
        return memoryview(self.buf)[:self.n]


class _Names:
    """Names to small ints (0..65535), in one bytearray: entries 0x00 name 0x01 low high, found by
    a search. A dict would keep every name's string object where its token was read, and those
    small objects, scattered among the freed tokens, leave the heap in pieces too small for the
    compiler's next block."""

    def __init__(self, capacity):
        self.buf = bytearray(capacity)
        self.n = 0

    def get(self, nm):
        """The name's number, or -1."""
        key = b"\0" + nm.encode() + b"\1"
        i = self.buf.find(key, 0, self.n)
        if i < 0:
            return -1
        j = i + len(key)
        return self.buf[j] | (self.buf[j + 1] << 8)

    def __contains__(self, nm):
        return self.get(nm) >= 0

    def add(self, nm, v):
        e = b"\0" + nm.encode() + b"\1" + bytes((v & 255, v >> 8))
        if self.n + len(e) > len(self.buf):
            self.buf.extend(bytearray(max(len(e), len(self.buf) // 2)))
        self.buf[self.n:self.n + len(e)] = e
        self.n += len(e)


class _Ints:
    """Ints in an array with room for `capacity` allocated at once (`code`: the array's type,
    4 bytes an entry for 32-bit values, against 8 for a list's): appending one at a time would
    reallocate it at each doubling and leave a hole where it was each time."""

    def __init__(self, capacity, code):
        self.code = code
        self.items = array(code, [0] * capacity)
        self.n = 0

    def append(self, v):
        if self.n == len(self.items):
            self.items.extend(array(self.code, [0] * self.n))
        self.items[self.n] = v
        self.n += 1

    def __len__(self):
        return self.n

    def __getitem__(self, i):
        return self.items[i]

    def values(self):
        return self.items[:self.n]


class _Compiler:
    """One pass from the token stream to the generated source, checking as it goes: no token list
    and no syntax tree are ever held (Appendix B translates in a few KB of heap). Each helper is
    written to `out` when it is complete, and main at the end."""

    def __init__(self, text, int_bits, path, out, size):
        self.out = out
        self.int_bits = int_bits
        lo, hi = -(1 << (int_bits - 1)), (1 << (int_bits - 1)) - 1
        self.toks = tokenize(text, path)
        self.look = None
        self.opens = []  # positions of the open parentheses
        self.lo, self.hi = lo, hi
        # Every table and buffer that lives through the translation is allocated here, at its
        # start, sized from the program's `size` in bytes, while the heap is still in one piece:
        # grown later, each would need a contiguous block among the tokens' leftovers.
        names, ints, main, helper = sizes(size)
        self.facts, self.slots = _Names(max(64, names // 8)), _Names(names)
        code = "i" if int_bits <= 32 else "q"  # a position is line * 65536 + col: 32 bits
        self.inits, self.fact_values, self.poss = _Ints(ints, code), _Ints(ints // 4, code), _Ints(ints, "i")
        self.lines = _Out(main)  # with runs outlined into helpers, main's own source stays small
        self.hsrc = bytearray(helper)  # the helpers' source (OUTLINE_MAX and more): one buffer, reused
        self.chunk = bytearray(256)  # moves bytes within `lines` (`_move`)
        self.helpers = 0
        self.yields = 0

    # --- tokens ------------------------------------------------------------------------------
    def peek(self):
        if self.look is None:
            self.look = next(self.toks, ("eof", "", 0, 0))
        return self.look

    def take(self):
        t = self.peek()
        self.look = None
        if t[0] == "lp":
            if len(self.opens) >= MAX_DEPTH:
                raise CplFault("nested deeper than %d parentheses" % MAX_DEPTH, (t[2], t[3]))
            self.opens.append((t[2], t[3]))
        elif t[0] == "rp":
            if not self.opens:
                raise CplFault("unbalanced ')'", (t[2], t[3]))
            self.opens.pop()
        elif t[0] == "eof" and self.opens:
            raise CplFault("'(' is never closed", self.opens[-1])
        elif t[0] == "int" and len(t[1].lstrip("+-")) > MAX_INT_DIGITS:
            raise CplFault("integer literal of %d digits (at most %d)" % (len(t[1]), MAX_INT_DIGITS), (t[2], t[3]))
        return t

    def open(self, head=None, what=None):
        """`(` and its head word (checked against `head` when given); the head and its position."""
        t = self.take()
        if t[0] != "lp":
            raise CplFault("expected " + (what or "(%s ...)" % head), (t[2], t[3]))
        h = self.take()
        if h[0] not in ("name", "op"):
            raise CplFault("expected an operator or keyword after '('", (t[2], t[3]))
        if head is not None and h[1] != head:
            raise CplFault("expected (%s ...)" % head, (t[2], t[3]))
        return h[1], (t[2], t[3])

    def close(self, what):
        t = self.take()
        if t[0] != "rp":
            raise CplFault(what, (t[2], t[3]))

    def at_close(self):
        return self.peek()[0] == "rp"

    def name(self, what):
        t = self.take()
        if t[0] != "name":
            raise CplFault("expected " + what, (t[2], t[3]))
        return t[1], (t[2], t[3])

    def integer(self, what):
        t = self.take()
        if t[0] != "int":
            raise CplFault("expected %s (an integer)" % what, (t[2], t[3]))
        return int(t[1]), (t[2], t[3])

    def pos(self, p):
        self.poss.append(p[0] * 65536 + p[1])  # a small int: no object on the heap per position
        return len(self.poss) - 1

    # --- blocks: runs of statements without a pause become helper functions ------------------------
    def block(self, ind):
        """The statements up to the closing parenthesis, at indentation `ind`. A run of them that
        never pauses is moved into a helper function, compiled at once on its own (MicroPython's
        compiler then never holds the syntax tree of the whole program: the heap it needs is that
        of the largest run), and the run is replaced by one call of it."""
        start = None  # where the pending run of pause-free statements begins in the buffer
        while not self.at_close():
            s0, y0 = self.lines.n, self.yields
            self.stmt(ind)
            if self.yields == y0:
                if start is None:
                    start = s0
                if self.lines.n - start >= OUTLINE_MAX:
                    self.outline(start, self.lines.n, ind)
                    start = None
            else:
                if start is not None and s0 - start >= OUTLINE_MIN:
                    self.outline(start, s0, ind)
                start = None
        if start is not None and self.lines.n - start >= OUTLINE_MIN:
            self.outline(start, self.lines.n, ind)

    def outline(self, a, b, ind):
        """Move buffer bytes [a, b) (whole lines at indentation `ind`) into helper F<k>, write it
        out, and put a call of it in their place."""
        out = self.lines
        k = self.helpers
        self.helpers += 1
        cut = len(ind)
        head = b"def F%d(L, R, W, C, D, S):\n" % k
        need = len(head) + (b - a) + 8 * (b - a) // 20 + 16  # room for re-indenting
        if len(self.hsrc) < need:  # rare: one statement longer than a helper's usual size
            self.hsrc = None
            self.hsrc = bytearray(need)
        src = self.hsrc
        src[:len(head)] = head
        m = len(head)
        i = a
        while i < b:
            j = out.buf.find(b"\n", i, b)
            line = out.buf[i + cut:j + 1]
            if m + 4 + len(line) > len(src):
                src.extend(bytearray(m + 4 + len(line) - len(src) + 64))
            src[m:m + 4] = b"    "
            src[m + 4:m + 4 + len(line)] = line
            m += 4 + len(line)
            i = j + 1
        self.out.write(memoryview(src)[:m])
        # the call takes the run's place; what follows the run (the pausing statement, which can
        # hold most of the program) moves within the buffer: a copy of it would need a block of
        # its size among the tokens' leftovers, which a heap near its limit may not have
        call = ("%sF%d(L, R, W, C, D, S)\n" % (ind, k)).encode()
        n = out.n - b
        dst = a + len(call)
        if dst + n > len(out.buf):  # a call longer than the run (deep indentation): grow first
            out.buf.extend(bytearray(dst + n - len(out.buf)))
        _move(out.buf, b, dst, n, self.chunk)
        out.buf[a:dst] = call
        out.n = dst + n

    # --- program -------------------------------------------------------------------------------
    def program(self):
        self.open("team")
        self.name("a team name")
        self.open("config")
        t = self.take()
        if t[0] != "file":
            raise CplFault("expected {FILE} in config", (t[2], t[3]))
        while not self.at_close():
            self.open("fact")
            self.open("int")
            while not self.at_close():
                self._binding(self.facts, "a constant name", "the constant's value")
            self.take()
            self.close("expected (fact (int (NAME INT)))")
        self.take()
        self.open("cp")
        nm, p = self.name("'main'")
        if nm != "main":
            raise CplFault("the process must be called main", p)
        t = self.take()
        if t[0] != "lp" or self.take()[0] != "rp":
            raise CplFault("expected an empty parameter list ()", (t[2], t[3]))
        self.open("env")
        self.open("local")
        self.open("int")
        while not self.at_close():
            self._binding(None, "a variable name", "an initial value")
        self.take()
        self.close("expected (local (int binding*))")
        self.close("expected (env (local (int binding*)))")
        self.lines.append("def main(L, R, W, C, D, S):")
        n0 = len(self.lines)
        self.block("    ")
        if len(self.lines) == n0:
            self.lines.append("    pass")
        self.take()
        self.close("expected (team NAME (config ...) (cp main () ...))")
        t = self.take()
        if t[0] != "eof":
            raise CplFault("only one (team ...) form is allowed", (t[2], t[3]))
        self.lines.append("    if False:")
        self.lines.append("        yield 0")

    def _binding(self, facts, what_name, what_value):
        t = self.take()
        if t[0] != "lp":
            raise CplFault("expected (NAME INT)", (t[2], t[3]))
        p = (t[2], t[3])
        nm, _ = self.name(what_name)
        v, _ = self.integer(what_value)
        self.close("expected (NAME INT)")
        if not self.lo <= v <= self.hi:
            raise CplFault("%s = %d does not fit %d-bit integers" % (nm, v, self.int_bits), p)
        if facts is not None:
            if nm in facts:
                raise CplFault("constant %r defined twice" % nm, p)
            facts.add(nm, len(self.fact_values))
            self.fact_values.append(v)
        else:
            if nm in self.slots or nm in self.facts:
                raise CplFault("name %r defined twice" % nm, p)
            self.slots.add(nm, len(self.inits))
            self.inits.append(v)


    # --- expressions: (code, type) ---------------------------------------------------------------
    def expr(self):
        t = self.peek()
        p = (t[2], t[3])
        if t[0] == "int":
            v = int(self.take()[1])
            if not self.lo <= v <= self.hi:
                raise CplFault("literal %d does not fit the board's integers" % v, p)
            return repr(v), "int", p
        if t[0] == "name":
            nm = self.take()[1]
            if nm in ("true", "false"):
                return repr(nm == "true"), "bool", p
            k = self.slots.get(nm)
            if k >= 0:
                return "L[%d]" % k, "int", p
            k = self.facts.get(nm)
            if k >= 0:
                return repr(self.fact_values[k]), "int", p
            raise CplFault("unknown name %r" % nm, p)
        if t[0] != "lp":
            raise CplFault("unexpected %r in an expression" % t[1], p)
        head, p = self.open()
        if head == "receive":
            dev, dp = self.name("a device name")
            if dev not in RECEIVE:
                raise CplFault("unknown receive device %r" % dev, dp)
            self.close("(receive DEVICE) takes one device")
            return "R(%r)" % dev, RECEIVE[dev], p
        if head not in ARITH and head not in COMPARE and head not in LOGIC and head != "not":
            raise CplFault("unknown operator %r" % head, p)
        args = []
        while not self.at_close():
            args.append(self.expr())
        self.take()
        if head == "not":
            if len(args) != 1:
                raise CplFault("(not x) takes one operand", p)
            return "(not %s)" % args[0][0], "bool", p
        if head in COMPARE and len(args) != 2:
            raise CplFault("(%s a b) takes exactly two operands" % head, p)
        if len(args) < 2:
            raise CplFault("(%s ...) needs at least two operands" % head, p)
        if head in ARITH or head in COMPARE:
            types = set(a[1] for a in args)
            for a in args:
                if a[1] != "int" and not (head == "=" and len(types) == 1):
                    raise CplFault("(%s ...) needs integers, got a boolean" % head, a[2])
        if head in COMPARE:
            return "(%s %s %s)" % (args[0][0], "==" if head == "=" else head, args[1][0]), "bool", p
        if head in LOGIC:
            return "(" + (" %s " % head).join("bool(%s)" % a[0] for a in args) + ")", "bool", p
        k, acc = self.pos(p), args[0][0]
        for a in args[1:]:
            acc = ("D(%s, %s, %d)" if head == "/" else "C(%s " + head + " %s, %d)") % (acc, a[0], k)
        return acc, "int", p

    # --- statements ------------------------------------------------------------------------------
    def stmt(self, ind):
        t = self.peek()
        if t[0] != "lp":
            raise CplFault("expected a statement '(...)'", (t[2], t[3]))
        head, p = self.open()
        if head == "setf":
            nm, np_ = self.name("a variable name")
            k = self.slots.get(nm)
            if k < 0:
                raise CplFault("cannot assign %s %r" % ("constant" if nm in self.facts else "name", nm), p)
            code, typ, ep = self.expr()
            if typ != "int":
                raise CplFault("cannot store a boolean in int variable %r" % nm, ep)
            self.close("(setf NAME expr) takes a name and an expression")
            self.lines.append("%sL[%d] = %s" % (ind, k, code))
        elif head == "send":
            dev, _ = self.name("a device name")
            if dev == "main":
                ticks, tp = self.integer("a pause in board ticks")
                if ticks < 0:
                    raise CplFault("a pause cannot be negative", tp)
                self.lines.append("%syield %d" % (ind, ticks))
                self.yields += 1
            else:
                word, _ = self.name("a command word")
                if dev not in SEND:
                    raise CplFault("unknown send device %r" % dev, p)
                if word not in SEND[dev]:
                    raise CplFault("unknown word %r for %s (expected one of %s)" % (word, dev, ", ".join(SEND[dev])), p)
                self.lines.append("%sW(%r, %r)" % (ind, dev, word))
            self.close("(send DEVICE WORD) takes a device and a word")
        elif head == "while":
            if self.at_close():
                raise CplFault("(while test stmt*) needs a test", p)
            code, _, _ = self.expr()
            self.lines.append("%swhile %s:" % (ind, code))
            self.lines.append("%s    S(%d)" % (ind, self.pos(p)))
            self.block(ind + "    ")
            self.take()
        elif head == "cond":
            if self.at_close():
                raise CplFault("(cond (test stmt*)+) needs at least one clause", p)
            first = True
            while not self.at_close():
                t = self.take()
                if t[0] != "lp" or self.at_close():
                    raise CplFault("a cond clause is (test stmt*)", (t[2], t[3]))
                code, _, _ = self.expr()
                self.lines.append("%s%s %s:" % (ind, "if" if first else "elif", code))
                n0 = len(self.lines)
                self.block(ind + "    ")
                if len(self.lines) == n0:
                    self.lines.append(ind + "    pass")
                self.take()
                first = False
            self.take()
        else:
            raise CplFault("unknown statement %r" % head, p)


def translate(text, int_bits, out, path=None):
    """Check the program in `text`, or in file `path` (read a line at a time), and write its
    MicroPython source to the binary file `out`: helper functions `def F<k>(L, R, W, C, D, S):`,
    then the generator `def main(L, R, W, C, D, S):`, each starting with `def ` at column 0 and
    nothing else doing so. (positions, initial values, bytes written)."""
    c = _Compiler(text, int_bits, path, out, program_bytes(text, path))
    text = None  # the compiler's token stream holds it until it is done
    try:
        c.program()
    finally:
        c.toks.close()  # a fault midway: the file is closed now, not when the collector finds it
    out.write(c.lines.source())
    return c.poss.values(), c.inits.values(), out.tell()

