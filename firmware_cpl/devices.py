"""The board's devices as the CPL program sees them, and simple implementations."""

from __future__ import annotations

from typing import Protocol

MOTOR_WORDS = ("fastforward", "slowforward", "stop", "slowreverse", "fastreverse")
LIGHT_WORDS = ("on", "off")
# receive devices -> value type; IR raw 0..255 is an int, switches and hall are booleans
RECEIVE_DEVICES: dict[str, str] = {
    **{f"infra{i}": "int" for i in range(1, 5)},
    **{f"switch{i}": "bool" for i in range(1, 5)},
    "hall1": "bool",
}
SEND_DEVICES: dict[str, tuple[str, ...]] = {
    "motor1": MOTOR_WORDS,  # right wheel
    "motor2": MOTOR_WORDS,  # left wheel
    **{f"light{i}": LIGHT_WORDS for i in range(1, 9)},
}
# Channel names (spec/board-protocol.md telemetry order) for each receive device.
CHANNEL_OF = {**{f"infra{i}": f"ir{i}" for i in range(1, 5)},
              **{f"switch{i}": f"b{i}" for i in range(1, 5)}, "hall1": "hall"}


class Devices(Protocol):
    """What the interpreter reads and writes; the board emulator plugs its I/O in here."""

    def read(self, device: str) -> int | bool:
        """Latest sample of a receive device (infra1..4: 0..255; switch1..4, hall1: bool)."""
        ...

    def write(self, device: str, word: str) -> None:
        """A command word sent to a motor or light."""
        ...


class StaticDevices:
    """Fixed sensor readings; remembers the last word sent to every device.

    Args:
        ir: raw IR1..IR4 readings 0..255.
        brush: Brush1..Brush4 closed (truthy) or open.
        hall: the Hall sensor's "not moving" flag.
    """

    def __init__(self, ir: tuple[int, ...] = (0, 0, 0, 0), brush: tuple[int, ...] = (0, 0, 0, 0),
                 hall: int = 0):
        self.values: dict[str, int | bool] = {}
        self.set(ir, brush, hall)
        self.sent: dict[str, str] = {"motor1": "stop", "motor2": "stop"}
        self.reads: dict[str, int] = {}

    def set(self, ir: tuple[int, ...], brush: tuple[int, ...], hall: int) -> None:
        """Replace all readings."""
        for i, v in enumerate(ir, 1):
            self.values[f"infra{i}"] = int(v)
        for i, v in enumerate(brush, 1):
            self.values[f"switch{i}"] = bool(v)
        self.values["hall1"] = bool(hall)

    def read(self, device: str) -> int | bool:
        self.reads[device] = self.reads.get(device, 0) + 1
        return self.values[device]

    def write(self, device: str, word: str) -> None:
        self.sent[device] = word

    @property
    def motors(self) -> tuple[str, str]:
        """(left, right) = (motor2, motor1) words last sent."""
        return self.sent["motor2"], self.sent["motor1"]
