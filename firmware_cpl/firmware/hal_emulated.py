# The emulated HAL: the serial line is this process's stdin/stdout (a pty or a pipe the bench
# connects), sensors come from a script file (rows `t_ms,ir1..ir4,b1..b4,hall`, each holding from
# its time on, board clock) or are all 0, motors and lights are remembered. Runs under the
# MicroPython unix port and under CPython (the bench's fallback runtime).

import select
import sys
import time

import proto

try:
    _ticks, _diff = time.ticks_ms, time.ticks_diff  # MicroPython
except AttributeError:  # CPython
    def _ticks():
        return int(time.monotonic() * 1000)

    def _diff(a, b):
        return a - b

ZERO = {"infra1": 0, "infra2": 0, "infra3": 0, "infra4": 0, "switch1": False, "switch2": False,
        "switch3": False, "switch4": False, "hall1": False}


class Hal:
    def __init__(self, sensors_path=None):
        self.t0 = _ticks()
        self.rows = []
        if sensors_path:
            with open(sensors_path) as f:
                lines = f.read().split("\n")
            for ln in lines[1:]:
                ln = ln.strip()
                if ln:
                    v = [int(x) for x in ln.split(",")]
                    self.rows.append((v[0], v[1:]))
        self.row = 0
        self.words = ("stop", "stop")
        self.lights = {}
        # CPython's buffered stdin would keep bytes the poller cannot see: read its raw stream
        self.inp = getattr(sys.stdin.buffer, "raw", sys.stdin.buffer)
        self.out = sys.stdout.buffer
        self.poller = select.poll()
        self.poller.register(sys.stdin, select.POLLIN)

    def ticks_ms(self):
        return _diff(_ticks(), self.t0)

    def sensors(self):
        if not self.rows:
            return ZERO
        now = self.ticks_ms()
        while self.row + 1 < len(self.rows) and self.rows[self.row + 1][0] <= now:
            self.row += 1
        t, v = self.rows[self.row]
        if t > now:
            return ZERO
        return {"infra1": v[0], "infra2": v[1], "infra3": v[2], "infra4": v[3], "switch1": v[4] != 0,
                "switch2": v[5] != 0, "switch3": v[6] != 0, "switch4": v[7] != 0, "hall1": v[8] != 0}

    def motors(self, left, right):
        self.words = (left, right)

    def light(self, dev, word):
        self.lights[dev] = word

    def read(self, timeout_ms):
        """Bytes that arrived within timeout_ms (b"" when none; None at end of input)."""
        return proto.read_ready(self.poller, self.inp, timeout_ms)

    def write(self, data):
        self.out.write(data)
        self.out.flush()
