# The compiled CPL program on the board: its run-time checks and the generator the real-time loop
# steps. The compiler (cpl.py) is imported only while a program compiles and is dropped from
# sys.modules after, so the running firmware holds this module and the program's own code, not
# the compiler's (about 20 KB of heap on the unix port).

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


def _compile(text, int_bits, path):
    """The compiler's result for the program; the compiler is imported for it and dropped after."""
    import sys

    import cpl

    try:
        return cpl.compile_program(text, int_bits, path)
    finally:
        cpl = None
        if "cpl" in sys.modules:
            del sys.modules["cpl"]
        _collect()


class Program:
    """A compiled program: `start(read, write)` gives a fresh generator of its pauses."""

    def __init__(self, text, int_bits=32, max_steps=200000, max_ms=1000, ticks_ms=None, path=None):
        lo, hi = -(1 << (int_bits - 1)), (1 << (int_bits - 1)) - 1
        self.main, self.poss, self.inits, self.source_bytes = _compile(text, int_bits, path)
        self.lo, self.hi, self.int_bits = lo, hi, int_bits
        self.max_steps, self.max_ms = max_steps, max_ms
        self.ticks_ms = ticks_ms
        self.steps = 0
        self.t0 = 0

    @classmethod
    def load(cls, path, int_bits=32, max_steps=200000, max_ms=1000, ticks_ms=None):
        """The program in file `path`: its text is read here and dropped before the generated code
        is compiled, so that no caller holds a copy of it meanwhile."""
        return cls(None, int_bits, max_steps, max_ms, ticks_ms, path=path)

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
