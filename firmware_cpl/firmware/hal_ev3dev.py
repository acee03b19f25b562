# The HAL of a LEGO EV3 brick running ev3dev (Linux, CPython): motors through the tacho-motor
# sysfs class (`run-direct` with a signed duty cycle), IR and touch sensors through lego-sensor
# (`value0`), the Hall sensor as a touch-type input, lights through the LED class, the serial
# line on stdin/stdout (a USB gadget serial or Bluetooth RFCOMM tty attached to them). Ports are
# given by address (outA..outD, in1..in4); docs/firmware.md has the wiring table.

import os
import select
import sys
import time

DUTY = {"fastforward": 100, "slowforward": 55, "stop": 0, "slowreverse": -55, "fastreverse": -100}
CONFIG = {
    "root": "/sys/class",
    "motor_left": "ev3-ports:outB", "motor_right": "ev3-ports:outC",
    "ir": ("ev3-ports:in1", "ev3-ports:in2", None, None),  # an EV3 has four sensor ports in all
    "ir_max": 100,  # the EV3 IR sensor's proximity is 0..100, scaled to the raw 0..255
    "switch": ("ev3-ports:in3", None, None, None),
    "hall": "ev3-ports:in4",
    "light": ("led0:green:brick-status", "led1:green:brick-status"),
}


def _find(root, cls, address):
    """The sysfs directory of the device of class `cls` at `address`, or None."""
    base = os.path.join(root, cls)
    try:
        names = sorted(os.listdir(base))
    except OSError:
        return None
    for n in names:
        try:
            with open(os.path.join(base, n, "address")) as f:
                if f.read().strip() == address:
                    return os.path.join(base, n)
        except OSError:
            continue
    return None


def _write(path, text):
    with open(path, "w") as f:
        f.write(text)


def _read_int(path):
    try:
        with open(path) as f:
            return int(f.read().strip() or 0)
    except (OSError, ValueError):
        return 0


class Hal:
    def __init__(self, config=None):
        c = dict(CONFIG)
        if config:
            c.update(config)
        self.c, root = c, c["root"]
        self.motor = {}
        for side in ("motor_left", "motor_right"):
            d = _find(root, "tacho-motor", c[side])
            if d is None:
                raise OSError("no tacho-motor at %s" % c[side])
            _write(os.path.join(d, "command"), "run-direct")
            self.motor[side] = d
        self.ir = [_find(root, "lego-sensor", a) if a else None for a in c["ir"]]
        self.sw = [_find(root, "lego-sensor", a) if a else None for a in c["switch"]]
        self.hall = _find(root, "lego-sensor", c["hall"]) if c["hall"] else None
        self.leds = [os.path.join(root, "leds", n) for n in c["light"]]
        self.poller = select.poll()
        self.poller.register(sys.stdin, select.POLLIN)
        self.t0 = time.monotonic()
        self.motors("stop", "stop")

    def ticks_ms(self):
        return int((time.monotonic() - self.t0) * 1000)

    def sensors(self):
        v = {}
        for i in range(4):
            d = self.ir[i]
            raw = _read_int(os.path.join(d, "value0")) if d else 0
            top = self.c["ir_max"]
            v["infra%d" % (i + 1)] = min(255, (max(raw, 0) * 255 + top // 2) // top)
            s = self.sw[i]
            v["switch%d" % (i + 1)] = bool(_read_int(os.path.join(s, "value0"))) if s else False
        v["hall1"] = bool(_read_int(os.path.join(self.hall, "value0"))) if self.hall else False
        return v

    def motors(self, left, right):
        for side, word in (("motor_left", left), ("motor_right", right)):
            _write(os.path.join(self.motor[side], "duty_cycle_sp"), str(DUTY.get(word, 0)))

    def light(self, dev, word):
        i = int(dev[5:]) - 1
        if 0 <= i < len(self.leds):
            try:
                _write(os.path.join(self.leds[i], "brightness"), "255" if word == "on" else "0")
            except OSError:
                pass

    def read(self, timeout_ms):
        got = bytearray()
        ev = self.poller.poll(timeout_ms)
        while ev:
            ch = os.read(sys.stdin.fileno(), 256)
            if not ch:
                return None if not got else bytes(got)
            got.extend(ch)
            ev = self.poller.poll(0)
        return bytes(got)

    def write(self, data):
        sys.stdout.buffer.write(data)
        sys.stdout.buffer.flush()
