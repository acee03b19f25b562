# Board firmware entry: `micropython main.py [--board-id ID] [--int-bits N] [--tick-ms N]
# [--sensors FILE] [--flash DIR] [--hal emulated|rp2040|esp32|ev3dev]`. On a MicroPython board
# main.py runs at boot with no arguments: the board's HAL comes from hal.txt in the flash root
# (one word: rp2040 or esp32), written when the firmware is installed.

import sys

from board import Board

MAX_LINE = 512
# Ctrl-C three times in a row, which no protocol line holds (and line noise that replaces bytes
# at random hardly makes): stop the motors and leave the firmware for the REPL (how `gapbench
# firmware install` and mpremote reach a board that runs it)
INTERRUPT = b"\x03\x03\x03"


def board_error(now, exc):
    import proto

    return proto.frame("E %d internal: %s" % (now, type(exc).__name__))


def serve(board, hal):
    """The real-time loop: answer lines, run due program steps, send due telemetry."""
    buf = bytearray()
    while True:
        try:
            for out in board.poll(hal.ticks_ms()):
                hal.write(out)
        except Exception as exc:  # noqa: BLE001 - a HAL fault stops the program, never the firmware
            board.gen = None
            try:
                hal.motors("stop", "stop")
            except Exception:  # noqa: BLE001
                pass
            hal.write(board_error(hal.ticks_ms(), exc))
        data = hal.read(board.wakeup(hal.ticks_ms()))
        if data is None:
            return  # the line is gone (emulated: end of input)
        if not data:
            continue
        buf.extend(data)
        if INTERRUPT in buf:
            board.stop()
            return
        while True:
            i = buf.find(b"\n")
            if i < 0:
                if len(buf) > 4 * MAX_LINE:
                    buf = bytearray()  # garbage without a newline: drop it
                break
            raw = bytes(buf[:i + 1])
            buf = buf[i + 1:]
            if len(raw) <= 4096:
                hal.write(board.line(raw))


def _opts(argv):
    opts = {"--board-id": "fw-1", "--int-bits": "32", "--tick-ms": "10", "--sensors": None, "--flash": ".",
            "--hal": "emulated", "--link": None, "--step-cost-ms": "0"}
    i = 0
    while i < len(argv):
        if argv[i] in opts and i + 1 < len(argv):
            opts[argv[i]] = argv[i + 1]
            i += 2
        else:
            sys.stderr.write("unknown argument %s\n" % argv[i])
            sys.exit(2)
    return opts


def _ctrl_c(char):
    try:
        import micropython

        micropython.kbd_intr(char)
    except (ImportError, AttributeError):
        pass


def run(argv=None, hal=None):
    _ctrl_c(-1)  # 0x03 on the line is data, not Ctrl-C: serve looks for INTERRUPT itself
    o = _opts(sys.argv[1:] if argv is None else argv)
    if argv is None and len(sys.argv) <= 1:  # booted on a board: the installed HAL choice
        try:
            with open("hal.txt") as f:
                o["--hal"] = f.read().strip() or "emulated"
        except OSError:
            pass
    if hal is None:
        if o["--hal"] == "emulated":
            import hal_emulated

            hal = hal_emulated.Hal(o["--sensors"])
        elif o["--hal"] in ("rp2040", "esp32"):
            import hal_machine

            hal = hal_machine.Hal(o["--hal"])
        elif o["--hal"] == "twin":
            import hal_twin

            hal = hal_twin.Hal(o["--link"])
        elif o["--hal"] == "ev3dev":
            import hal_ev3dev

            hal = hal_ev3dev.Hal()
        else:
            sys.stderr.write("unknown HAL %s (emulated, rp2040, esp32, ev3dev)\n" % o["--hal"])
            sys.exit(2)
    board = Board(hal, board_id=o["--board-id"], int_bits=int(o["--int-bits"]), tick_ms=int(o["--tick-ms"]),
                  flash=o["--flash"], step_cost_ms=int(float(o["--step-cost-ms"]) + 0.5))
    serve(board, hal)
    _ctrl_c(3)  # back to the REPL's own Ctrl-C


if __name__ == "__main__":
    run()
