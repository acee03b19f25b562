# Runs on MicroPython: `micropython mp_hal_check.py FIRMWARE_DIR FAKE_MACHINE_DIR BOARD` builds the
# board's HAL on the recording `machine` stand-in, runs a program on the firmware's Board that
# drives each wheel from IR1's reading, and prints what the pins saw as JSON.
import json
import sys

sys.path.insert(0, sys.argv[1])
sys.path.insert(0, sys.argv[2])
import cplrun as cpl  # noqa: E402
import hal_machine  # noqa: E402
import machine  # noqa: E402
from board import Board  # noqa: E402

PROG = """(team T (config {x} (fact (int (MUL 100)))) (cp main () (env (local (int (x 0))))
  (while true
    (cond ((> (receive infra1) 100) (send motor2 fastforward) (send motor1 slowreverse))
          (true (send motor2 stop) (send motor1 stop)))
    (cond ((receive switch1) (send light3 on)) (true (send light3 off)))
    (send main 1))))
"""

board = sys.argv[3]
hal = hal_machine.Hal(board)
cfg = hal_machine.CONFIGS[board]
machine.INPUTS[cfg["ir"][0]] = 200 << 8  # IR1 reads 200
machine.INPUTS[cfg["switch"][0]] = 0  # switch 1 closed (active low)
machine.INPUTS[cfg["hall"]] = 1
s = hal.sensors()
b = Board(hal, flash="/tmp")
b.stored = (0, cpl.Program(PROG, 32, ticks_ms=hal.ticks_ms))
b.answer("RUN", ())
machine.LOG.clear()
b.poll(b.next_run)
print(json.dumps({"sensors": s, "log": machine.LOG}))
