# The HAL of a twin's board: the serial line on stdin/stdout as in hal_emulated, the sensors and
# motors over two FIFOs the reality twin made (`--link DIR`: DIR/sensors carries fixed-length
# records `S ir1 ir2 ir3 ir4 b1 b2 b3 b4 hall`, newest last; DIR/motors takes `M ms left right`
# lines whenever the words change, `L ms light1..8 as 0/1` when a light changes and `B ms state`
# when the board's state does, for the twin's camera and its board view, and `C ms` four times a
# second; ms is the board clock, which the twin places on its own from the lines' arrival).

import select

import hal_emulated

RECORD = 30  # bytes per sensor record, newline included


class Hal(hal_emulated.Hal):
    def __init__(self, link):
        hal_emulated.Hal.__init__(self, None)
        self.sin = open(link + "/sensors", "rb")
        self.mout = open(link + "/motors", "wb")
        self.sp = select.poll()
        self.sp.register(self.sin, select.POLLIN)
        self.last = hal_emulated.ZERO
        self.bits = bytearray(b"00000000")
        self.clock_sent = -1000

    def sensors(self):
        rec = None
        while self.sp.poll(0):
            got = self.sin.read(RECORD)
            if not got or len(got) < RECORD:
                break
            rec = got
        if rec is not None:
            v = [int(x) for x in rec.split()[1:]]
            self.last = {"infra1": v[0], "infra2": v[1], "infra3": v[2], "infra4": v[3], "switch1": v[4] != 0,
                         "switch2": v[5] != 0, "switch3": v[6] != 0, "switch4": v[7] != 0, "hall1": v[8] != 0}
        return self.last

    def read(self, timeout_ms):
        self.sensors()  # drain the link on every turn of the loop, so the newest record is near
        now = self.ticks_ms()
        if now - self.clock_sent >= 250:  # the board clock, for the twin to place it on its own
            self.clock_sent = now
            self.mout.write(("C %d\n" % now).encode())
        return hal_emulated.Hal.read(self, min(timeout_ms, 250))

    def motors(self, left, right):
        if (left, right) != self.words:
            self.words = (left, right)
            self.mout.write(("M %d %s %s\n" % (self.ticks_ms(), left, right)).encode())  # unbuffered on the unix port

    def light(self, dev, word):
        hal_emulated.Hal.light(self, dev, word)
        i = int(dev[5:]) - 1
        if 0 <= i < 8:
            self.bits[i] = 49 if word == "on" else 48
            self.mout.write(("L %d " % self.ticks_ms()).encode() + bytes(self.bits) + b"\n")

    def board_state(self, state):
        self.mout.write(("B %d %s\n" % (self.ticks_ms(), state)).encode())
