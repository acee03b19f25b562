"""Bundling the board firmware for a board and installing it.

A bundle is the folder a board holds: the firmware modules, the board's HAL, `main.py` (which
runs at boot) and `hal.txt` naming the HAL. For MicroPython boards the modules other than
`main.py` are precompiled with mpy-cross (`.mpy`: less RAM at import, as docs/board.md
measures). Installing copies the bundle with mpremote (MicroPython boards over USB serial) or as
files (ev3dev: a directory, e.g. one mounted over sshfs, or `user@host:path` through scp).
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
from pathlib import Path

from firmware_cpl.errors import BoardError
from firmware_cpl.runtime import FIRMWARE, MPY_CROSS_FLAGS

BOARDS = ("rp2040", "esp32", "ev3dev")
COMMON = ("proto.py", "cplrun.py", "cpl.py", "board.py")
HAL_FILE = {"rp2040": "hal_machine.py", "esp32": "hal_machine.py", "ev3dev": "hal_ev3dev.py"}


def _tool(name: str) -> str | None:
    here = Path(sys.executable).with_name(name)
    return str(here) if here.exists() else shutil.which(name)


def bundle(board: str, out: Path, precompile: bool = True) -> list[Path]:
    """Write the bundle for `board` into `out` (created); returns the files written."""
    if board not in BOARDS:
        raise BoardError(f"board = {board!r}: expected one of {', '.join(BOARDS)}")
    out.mkdir(parents=True, exist_ok=True)
    files = [*COMMON, HAL_FILE[board]]
    micro = board != "ev3dev"
    cross = _tool("mpy-cross") if micro and precompile else None
    if micro and precompile and cross is None:
        raise BoardError("mpy-cross is not installed (pip install mpy-cross), or bundle without precompiling")
    written = []
    for name in files:
        src = FIRMWARE / name
        if cross is not None:
            dst = out / (src.stem + ".mpy")
            r = subprocess.run([cross, *MPY_CROSS_FLAGS, "-o", str(dst), str(src)], capture_output=True, text=True)
            if r.returncode != 0:
                raise BoardError(f"mpy-cross {src.name}: {r.stderr.strip().splitlines()[-1] if r.stderr else 'failed'}")
        else:
            dst = out / name
            shutil.copyfile(src, dst)
        written.append(dst)
    shutil.copyfile(FIRMWARE / "main.py", out / "main.py")
    (out / "hal.txt").write_text(board + "\n")
    written += [out / "main.py", out / "hal.txt"]
    return written


def _interrupt(port: str) -> None:
    """Send Ctrl-C three times: a board running the firmware (which takes a single 0x03 as data)
    stops its motors and leaves for the REPL, where mpremote can reach it; at a REPL already they
    are harmless KeyboardInterrupts."""
    import serial

    try:
        with serial.serial_for_url(port, baudrate=115200, timeout=0.2) as s:
            s.write(b"\r\x03\x03\x03")
            s.flush()
            time.sleep(0.5)  # the firmware leaves; the REPL prints its prompt
            s.reset_input_buffer()
    except (serial.SerialException, OSError, ValueError) as exc:
        raise BoardError(f"{port}: cannot open the port ({exc})") from None


def install(board: str, dest: str, work: Path) -> list[str]:
    """Bundle for `board` and copy it to `dest`: a serial port (MicroPython boards, through
    mpremote) or a directory / `user@host:path` (ev3dev). Returns what was copied."""
    files = bundle(board, work)
    if board == "ev3dev":
        if ":" in dest and not Path(dest).exists():
            scp = shutil.which("scp")
            if scp is None:
                raise BoardError(f"{dest}: copying to a host needs scp")
            r = subprocess.run([scp, "-q", *map(str, files), dest], capture_output=True, text=True)
            if r.returncode != 0:
                raise BoardError(f"{dest}: scp failed: {r.stderr.strip()[:200]}")
        else:
            d = Path(dest)
            if not d.is_dir():
                raise BoardError(f"{dest}: not a directory (give the brick's firmware directory)")
            for f in files:
                shutil.copyfile(f, d / f.name)
        return [f.name for f in files]
    mpremote = _tool("mpremote")
    if mpremote is None:
        raise BoardError("mpremote is not installed (pip install mpremote)")
    _interrupt(dest)
    # `resume`: no soft reset first (the firmware has left for the REPL already); `reset` at the
    # end boots the new firmware
    cmd = [mpremote, "connect", dest, "resume"]
    for f in files:
        cmd += ["fs", "cp", str(f), f":{f.name}", "+"]
    cmd += ["reset"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    if r.returncode != 0:
        lines = (r.stderr or r.stdout).strip().splitlines()
        raise BoardError(f"{dest}: mpremote failed: {lines[-1] if lines else 'exit ' + str(r.returncode)}")
    return [f.name for f in files]
