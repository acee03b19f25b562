# The HAL of MicroPython boards (RP2040, ESP32) on the `machine` module: IR sensors on ADC pins,
# brush switches and the Hall sensor on digital inputs, each motor on an H-bridge driven by two
# PWM pins, lights on digital outputs, the serial line on the USB/REPL stdio (Ctrl-C disabled)
# or on a UART. Pin numbers and duty cycles come from CONFIGS (docs/firmware.md has the wiring
# tables); a board's boot.py may pass its own.

import select
import sys
import time

import machine
import proto

# duty (fraction of full speed, signed) per motor word; the envelope calibrates what they give
DUTY = {"fastforward": 1.0, "slowforward": 0.55, "stop": 0.0, "slowreverse": -0.55, "fastreverse": -1.0}

CONFIGS = {
    # Raspberry Pi Pico-style RP2040 board: 3 ADC pins (GP26-28) plus GP29 where the board breaks
    # it out; a DRV8833 dual H-bridge; the serial line is the USB CDC stdio
    "rp2040": {
        "ir": (26, 27, 28, 29), "adc_shift": 8,
        "switch": (2, 3, 4, 5), "switch_active_low": True,
        "hall": 6, "hall_active_low": True,
        "motor_left": (10, 11), "motor_right": (12, 13), "pwm_hz": 20000,
        "light": (14, 15, 16, 17, 18, 19, 20, 21),
        "uart": None,
    },
    # ESP32 DevKit: ADC1 pins (ADC2 is unusable with Wi-Fi), 11 dB attenuation for 0-3.3 V;
    # the serial line is UART0 (the USB bridge) as stdio
    "esp32": {
        "ir": (36, 39, 34, 35), "adc_shift": 8, "atten_11db": True,
        "switch": (25, 26, 27, 14), "switch_active_low": True,
        "hall": 13, "hall_active_low": True,
        "motor_left": (16, 17), "motor_right": (18, 19), "pwm_hz": 20000,
        "light": (21, 22, 23, 4, 5, 15, 2, 0),
        "uart": None,
    },
}


class Hal:
    def __init__(self, board="rp2040", config=None):
        c = dict(CONFIGS[board])
        if config:
            c.update(config)
        self.c = c
        self.adc = []
        for pin in c["ir"]:
            a = machine.ADC(machine.Pin(pin))
            if c.get("atten_11db") and hasattr(machine.ADC, "ATTN_11DB"):
                a.atten(machine.ADC.ATTN_11DB)
            self.adc.append(a)
        pull = machine.Pin.PULL_UP
        self.sw = [machine.Pin(p, machine.Pin.IN, pull) for p in c["switch"]]
        self.hall = machine.Pin(c["hall"], machine.Pin.IN, pull)
        self.pwm = {}
        for side in ("motor_left", "motor_right"):
            pa, pb = c[side]
            self.pwm[side] = (machine.PWM(machine.Pin(pa), freq=c["pwm_hz"], duty_u16=0),
                              machine.PWM(machine.Pin(pb), freq=c["pwm_hz"], duty_u16=0))
        self.lights = [machine.Pin(p, machine.Pin.OUT, value=0) for p in c["light"]]
        if c["uart"]:
            u = c["uart"]
            self.uart = machine.UART(u[0], baudrate=u[1], tx=machine.Pin(u[2]), rx=machine.Pin(u[3]))
            self.poller = None
        else:
            self.uart = None
            self.poller = select.poll()
            self.poller.register(sys.stdin, select.POLLIN)
        self.t0 = time.ticks_ms()
        self.motors("stop", "stop")

    def ticks_ms(self):
        return time.ticks_diff(time.ticks_ms(), self.t0)

    def sensors(self):
        c, sh = self.c, self.c["adc_shift"]
        low, hall_low = c["switch_active_low"], c["hall_active_low"]
        v = {}
        for i in range(4):
            v["infra%d" % (i + 1)] = min(255, self.adc[i].read_u16() >> sh)
            v["switch%d" % (i + 1)] = (self.sw[i].value() == 0) if low else (self.sw[i].value() == 1)
        v["hall1"] = (self.hall.value() == 0) if hall_low else (self.hall.value() == 1)
        return v

    def _drive(self, side, word):
        a, b = self.pwm[side]
        d = DUTY.get(word, 0.0)
        duty = int(abs(d) * 65535)
        if d > 0:
            a.duty_u16(duty)
            b.duty_u16(0)
        elif d < 0:
            a.duty_u16(0)
            b.duty_u16(duty)
        else:  # coast: both low
            a.duty_u16(0)
            b.duty_u16(0)

    def motors(self, left, right):
        self._drive("motor_left", left)
        self._drive("motor_right", right)

    def light(self, dev, word):
        i = int(dev[5:]) - 1
        if 0 <= i < len(self.lights):
            self.lights[i].value(1 if word == "on" else 0)

    def read(self, timeout_ms):
        if self.uart is not None:
            t0 = time.ticks_ms()
            while not self.uart.any():
                if time.ticks_diff(time.ticks_ms(), t0) >= timeout_ms:
                    return b""
                time.sleep_ms(1)
            return self.uart.read(self.uart.any()) or b""
        return proto.read_ready(self.poller, sys.stdin.buffer, timeout_ms)

    def write(self, data):
        if self.uart is not None:
            self.uart.write(data)
        else:
            sys.stdout.buffer.write(data)
