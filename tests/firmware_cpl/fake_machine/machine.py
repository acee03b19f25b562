# A recording stand-in for MicroPython's `machine` module (tests only): pins and ADCs read what
# the test sets in INPUTS, and every output (pin value, PWM duty) is appended to LOG.
LOG = []
INPUTS = {}  # pin number -> digital value, or ADC raw 16-bit value


class Pin:
    IN, OUT, PULL_UP, PULL_DOWN = 0, 1, 2, 3

    def __init__(self, n, mode=0, pull=None, value=None):
        self.n, self.mode = n, mode
        LOG.append(("pin", n, mode, pull))
        if value is not None:
            self.value(value)

    def value(self, v=None):
        if v is None:
            return INPUTS.get(self.n, 1)
        LOG.append(("out", self.n, v))
        return None


class ADC:
    ATTN_11DB = 3

    def __init__(self, pin):
        self.pin = pin
        LOG.append(("adc", pin.n))

    def atten(self, a):
        LOG.append(("atten", self.pin.n, a))

    def read_u16(self):
        return INPUTS.get(self.pin.n, 0)


class PWM:
    def __init__(self, pin, freq=1000, duty_u16=0):
        self.pin = pin
        LOG.append(("pwm", pin.n, freq, duty_u16))

    def duty_u16(self, d):
        LOG.append(("duty", self.pin.n, d))


class UART:
    def __init__(self, n, baudrate=115200, tx=None, rx=None):
        self.buf = b""
        LOG.append(("uart", n, baudrate))

    def any(self):
        return len(self.buf)

    def read(self, n):
        out, self.buf = self.buf[:n], self.buf[n:]
        return out

    def write(self, data):
        LOG.append(("tx", data))


def reset():
    """A hard reset: the board starts again from main.py. Here the process ends, and whoever runs
    it (tests/firmware_cpl/pty_board.py) starts it again."""
    import sys

    sys.exit(0)
