"""The firmware's hardware HALs, on stand-ins for the hardware.

Truth: the documented wiring tables (docs/firmware.md, hal_machine.CONFIGS, hal_ev3dev.CONFIG)
and the H-bridge convention (forward: PWM on the first pin, reverse: on the second, duty from
the DUTY table); the `machine` stand-in only records what the HAL did to the pins."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from firmware_cpl.runtime import FIRMWARE, micropython_exe

HERE = Path(__file__).parent
MP = micropython_exe()


@pytest.mark.skipif(MP is None, reason="no micropython executable")
@pytest.mark.parametrize("board", ["rp2040", "esp32"])
def test_machine_hal_reads_the_pins_and_drives_the_bridges(board):
    r = subprocess.run([MP, str(HERE / "mp_hal_check.py"), str(FIRMWARE), str(HERE / "fake_machine"), board],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr
    doc = json.loads(r.stdout)
    s = doc["sensors"]
    assert s["infra1"] == 200 and s["switch1"] is True and s["switch2"] is False and s["hall1"] is False
    duties: dict[int, int] = {}
    outs: dict[int, int] = {}
    for entry in doc["log"]:
        if entry[0] == "duty":
            duties[entry[1]] = entry[2]
        elif entry[0] == "out":
            outs[entry[1]] = entry[2]
    cfg = {"rp2040": {"ml": (10, 11), "mr": (12, 13), "light3": 16},
           "esp32": {"ml": (16, 17), "mr": (18, 19), "light3": 23}}[board]
    # IR1 > 100: left (motor2) fastforward = full duty forward, right (motor1) slowreverse = 55 % reverse
    assert duties[cfg["ml"][0]] == 65535 and duties[cfg["ml"][1]] == 0
    assert duties[cfg["mr"][0]] == 0 and duties[cfg["mr"][1]] == int(0.55 * 65535)
    assert outs[cfg["light3"]] == 1


def test_ev3dev_hal_on_a_sysfs_tree(tmp_path):
    """ev3dev's sysfs classes as directories: the HAL finds devices by address, scales the IR
    proximity 0..100 to 0..255, reads touch sensors and sets signed duty cycles."""
    root = tmp_path / "sys"
    for i, addr in enumerate(("ev3-ports:outB", "ev3-ports:outC")):
        d = root / "tacho-motor" / f"motor{i}"
        d.mkdir(parents=True)
        (d / "address").write_text(addr + "\n")
        (d / "command").write_text("")
        (d / "duty_cycle_sp").write_text("0")
    for i, (addr, val) in enumerate((("ev3-ports:in1", "50"), ("ev3-ports:in2", "100"), ("ev3-ports:in3", "1"),
                                     ("ev3-ports:in4", "0"))):
        d = root / "lego-sensor" / f"sensor{i}"
        d.mkdir(parents=True)
        (d / "address").write_text(addr)
        (d / "value0").write_text(val)
    code = f"""
import sys, json
sys.path.insert(0, {str(FIRMWARE)!r})
import hal_ev3dev
h = hal_ev3dev.Hal({{"root": {str(root)!r}, "light": ()}})
s = h.sensors()
h.motors("fastforward", "slowreverse")
print(json.dumps(s))
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                       stdin=subprocess.DEVNULL)
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["infra1"] == 128 and s["infra2"] == 255 and s["switch1"] is True and s["hall1"] is False
    assert (root / "tacho-motor" / "motor0" / "command").read_text() == "run-direct"
    assert (root / "tacho-motor" / "motor0" / "duty_cycle_sp").read_text() == "100"
    assert (root / "tacho-motor" / "motor1" / "duty_cycle_sp").read_text() == "-55"


@pytest.mark.skipif(MP is None, reason="no micropython executable")
def test_a_bundle_boots_on_micropython_and_answers(tmp_path):
    """`gapbench firmware bundle --board rp2040`: the precompiled modules boot as a board boots
    them (main.py with no arguments, the HAL from hal.txt), here on the `machine` stand-in, and
    answer HELLO and INFO over the serial line."""
    import shutil

    from firmware_cpl import protocol as p

    from ..conftest import gapbench_cmd

    out = tmp_path / "bundle"
    r = subprocess.run(gapbench_cmd() + ["firmware", "bundle", "--board", "rp2040", "--out", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert {f.name for f in out.iterdir()} == {"proto.mpy", "cplrun.mpy", "cpl.mpy", "board.mpy", "hal_machine.mpy",
                                               "main.py", "hal.txt"}
    shutil.copy(HERE / "fake_machine" / "machine.py", out / "machine.py")
    lines = p.format_request(p.Hello()) + p.format_request(p.Info())
    r = subprocess.run([MP, "-X", "heapsize=192k", "main.py"], cwd=out, input=lines, capture_output=True, timeout=60)
    got = [p.parse_board(p.unframe(line + b"\n")) for line in r.stdout.splitlines()]
    assert isinstance(got[0], p.Ok) and got[0].fields[0] == p.PROTOCOL and got[1].fields[:2] == ("idle", "none")


def test_install_errors_are_one_line(tmp_path):
    from ..conftest import gapbench_cmd

    r = subprocess.run(gapbench_cmd() + ["firmware", "install", str(tmp_path / "no-such-port"), "--board", "esp32"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 1 and r.stderr.count("\n") == 1 and "no-such-port" in r.stderr, r.stderr
    r = subprocess.run(gapbench_cmd() + ["firmware", "install", str(tmp_path / "nowhere"), "--board", "ev3dev"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 1 and "not a directory" in r.stderr
    (tmp_path / "brick").mkdir()
    r = subprocess.run(gapbench_cmd() + ["firmware", "install", str(tmp_path / "brick"), "--board", "ev3dev"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    brick = tmp_path / "brick"
    assert (brick / "hal_ev3dev.py").exists() and (brick / "hal.txt").read_text() == "ev3dev\n"


@pytest.mark.skipif(MP is None, reason="no micropython executable")
def test_install_reaches_a_board_that_runs_the_firmware(tmp_path):
    """`gapbench firmware install PORT --board rp2040` against real MicroPython and real mpremote.
    The unix port on a pty (tests/firmware_cpl/pty_board.py) boots an rp2040 bundle (on the
    `machine` stand-in) from a folder that stands for its flash, and answers HELLO. The firmware
    takes a single 0x03 as data, so mpremote alone could not stop it: install sends Ctrl-C 3 times,
    and the firmware stops its motors and leaves for the REPL. mpremote then copies the new bundle
    and resets the board, which boots the new files and answers HELLO again. Truth: the files on
    the board's flash equal a fresh bundle's byte for byte (its main.py was made to differ before:
    mpremote copies a file only when its hash differs)."""
    import shutil
    import time

    from firmware_cpl import protocol as p
    from firmware_cpl.bundle import bundle
    from firmware_cpl.host import BoardLink

    from ..conftest import gapbench_cmd
    from .pty_board import PtyBoard

    if shutil.which("mpremote") is None and not (Path(sys.executable).parent / "mpremote").exists():
        pytest.skip("no mpremote")
    flash = tmp_path / "flash"
    flash.mkdir()
    bundle("rp2040", flash)
    shutil.copy(HERE / "fake_machine" / "machine.py", flash / "machine.py")
    with open(flash / "main.py", "a") as f:
        f.write("# an older version\n")  # mpremote skips files whose hash matches: this one differs
    fresh = tmp_path / "fresh"
    fresh.mkdir()
    names = [f.name for f in bundle("rp2040", fresh)]
    with PtyBoard(MP, flash) as board:
        time.sleep(1.0)
        with BoardLink(board.port, timeout=2.0) as link:
            assert link.hello().protocol == p.PROTOCOL
        r = subprocess.run(gapbench_cmd() + ["firmware", "install", board.port, "--board", "rp2040"],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stdout + r.stderr
        for name in names:
            assert (flash / name).read_bytes() == (fresh / name).read_bytes(), name
        deadline = time.monotonic() + 10
        while board.boots < 2 and time.monotonic() < deadline:
            time.sleep(0.1)
        assert board.boots == 2, "the board was not reset"
        time.sleep(1.0)
        with BoardLink(board.port, timeout=2.0) as link:
            assert link.hello().protocol == p.PROTOCOL
