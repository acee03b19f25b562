# The compiled CPL program on the board: its run-time checks and the generator the real-time loop
# steps. A program compiles in two steps. The translator (cpl.py) is imported, checks the program
# and writes its MicroPython source to a file (the board's: in its flash directory) or to memory,
# and is dropped from sys.modules. Then that source is compiled here one function at a time. So
# the translator's code (about 19 KB of heap on the unix port) is never on the heap while
# MicroPython's own compiler needs it, nor while the program runs.

MOTOR_WORDS = ("fastforward", "slowforward", "stop", "slowreverse", "fastreverse")


class CplFault(Exception):
    """A compile or run-time fault; `pos` is (line, col) when known."""

    def __init__(self, message, pos=None):
        super().__init__(message)
        self.message = message
        self.pos = pos


def _at(code):
    """(line, col) of a position stored by _Compiler.pos."""
    return code >> 16, code & 0xFFFF


def _collect():
    try:
        import gc

        gc.collect()
    except ImportError:
        pass


def _compile(text, int_bits, path, gen):
    """(main, positions, initial values, generated source bytes) of the program in `text` or in
    file `path`. The generated source goes to the file `gen` (removed after) or, when it is None,
    to memory."""
    f = _Source(_source_room(text, path)) if gen is None else open(gen, "wb")
    try:
        poss, inits, n = _translate(text, int_bits, path, f)
        text = None
        if gen is None:
            f.seek(0)
        else:
            f.close()
            f = open(gen, "rb")
        _collect()
        return _define(f), poss, inits, n
    finally:
        f.close()
        if gen is not None:
            remove_file(gen)
        _collect()


def program_bytes(text, path):
    """The size of the program in `text`, or in file `path`."""
    if path is None:
        return len(text)
    import os

    return os.stat(path)[6]


def _source_room(text, path):
    """Bytes to set aside for the generated source of the program in `text` or file `path`: it
    comes to 0.75-1.0 times the program's size (Appendix B, and Appendix B with its loop body
    three times over), so a quarter more than that and a little."""
    size = program_bytes(text, path)
    return size + size // 4 + 256


class _Source:
    """The generated source in memory: one buffer, allocated before the translator is imported
    (while the heap is still in one piece) and grown only if the source outgrows it, where a
    growing BytesIO would need ever larger blocks among the translator's leftovers. Written by
    the translator, then read a line at a time by `_define`."""

    def __init__(self, capacity):
        self.buf = bytearray(capacity)
        self.n = 0
        self.pos = 0

    def write(self, data):
        end = self.n + len(data)
        if end > len(self.buf):
            self.buf.extend(bytearray(max(end - len(self.buf), len(self.buf) // 2)))
        self.buf[self.n:end] = data
        self.n = end
        return len(data)

    def tell(self):
        return self.n

    def seek(self, pos):
        self.pos = pos

    def readline(self):
        if self.pos >= self.n:
            return b""
        j = self.buf.find(b"\n", self.pos, self.n)
        end = self.n if j < 0 else j + 1
        line = bytes(self.buf[self.pos:end])
        self.pos = end
        return line

    def close(self):
        self.buf = None


def _translate(text, int_bits, path, f):
    """cpl.translate, with the translator imported for it and dropped after."""
    import sys

    import cpl

    try:
        return cpl.translate(text, int_bits, f, path)
    finally:
        cpl = None
        if "cpl" in sys.modules:
            del sys.modules["cpl"]


def _define(f):
    """Compile the generated source in file `f` one function at a time (each begins with `def ` at
    column 0), so MicroPython's compiler holds the syntax tree of one of them at a time; main."""
    scope = {}
    buf = bytearray(768)
    n = 0
    while True:
        ln = f.readline()
        if n and (not ln or ln.startswith(b"def ")):
            exec(memoryview(buf)[:n], scope)
            n = 0
        if not ln:
            return scope["main"]
        if n + len(ln) > len(buf):
            buf.extend(bytearray(max(n + len(ln) - len(buf), len(buf) // 2)))
        buf[n:n + len(ln)] = ln
        n += len(ln)


def remove_file(path):
    """Remove a file if it is there (the board's and the compiler's scratch files)."""
    import os

    try:
        os.remove(path)
    except OSError:
        pass


class Program:
    """A compiled program: `start(read, write)` gives a fresh generator of its pauses."""

    def __init__(self, text, int_bits=32, max_steps=200000, max_ms=1000, ticks_ms=None, path=None, gen=None):
        lo, hi = -(1 << (int_bits - 1)), (1 << (int_bits - 1)) - 1
        self.main, self.poss, self.inits, self.source_bytes = _compile(text, int_bits, path, gen)
        self.lo, self.hi, self.int_bits = lo, hi, int_bits
        self.max_steps, self.max_ms = max_steps, max_ms
        self.ticks_ms = ticks_ms
        self.steps = 0
        self.t0 = 0

    @classmethod
    def load(cls, path, int_bits=32, max_steps=200000, max_ms=1000, ticks_ms=None, gen=None):
        """The program in file `path`: its text is read there a line at a time, so that no caller
        holds a copy of it. Its generated source goes to the file `gen`, or to memory."""
        return cls(None, int_bits, max_steps, max_ms, ticks_ms, path=path, gen=gen)

    def start(self, read, write):
        lo, hi, poss, bits = self.lo, self.hi, self.poss, self.int_bits

        def C(v, p):
            if v > hi or v < lo:
                raise CplFault("integer overflow: %d exceeds the %d-bit range" % (v, bits), _at(poss[p]))
            return v

        def D(a, d, p):
            if d == 0:
                raise CplFault("division by zero", _at(poss[p]))
            q = abs(a) // abs(d)
            v = q if (a >= 0) == (d > 0) else -q
            if v > hi:
                raise CplFault("integer overflow: quotient %d exceeds the %d-bit range" % (v, bits), _at(poss[p]))
            return v

        prog = self

        def S(p):
            prog.steps += 1
            if prog.steps > prog.max_steps:
                raise CplFault("no (send main N) pause within %d loop iterations" % prog.max_steps, _at(poss[p]))
            if prog.ticks_ms is not None and prog.steps & 63 == 0 and prog.ticks_ms() - prog.t0 > prog.max_ms:
                raise CplFault("no (send main N) pause within %d ms" % prog.max_ms, _at(poss[p]))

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
