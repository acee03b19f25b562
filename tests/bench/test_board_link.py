"""The board link over real serial I/O: the emulator runs as its own process on a pty or TCP port."""

from __future__ import annotations

import csv
import subprocess
import time

import numpy as np
import pytest

from firmware_cpl import protocol as p
from firmware_cpl.errors import BoardError
from firmware_cpl.host import BoardLink, UploadError

from ..conftest import appendix_b_path, gapbench_cmd, stop_process

MOVE = """; drive: left wheel fast forward, right wheel slow reverse, forever
(team Move (config {stdcpl.cnf} (fact (int (MUL 100)))) (cp main () (env (local (int (x 0))))
  (while true (send motor2 fastforward) (send motor1 slowreverse) (send main 10))))
"""


def serve(*args: str):
    """Start `gapbench board serve ARGS` and return (process, port URL)."""
    proc = subprocess.Popen(gapbench_cmd() + ["board", "serve", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    url = proc.stdout.readline().strip()
    assert url, proc.stderr.read()
    return proc, url


@pytest.fixture(params=["pty", "tcp"])
def board(request):
    proc, url = serve("--pty") if request.param == "pty" else serve("--tcp", "127.0.0.1:0")
    yield url
    stop_process(proc)


def run(*args):
    return subprocess.run(gapbench_cmd() + list(args), capture_output=True, text=True, timeout=120)


def test_upload_is_confirmed_and_a_bad_program_leaves_the_old_one(board, tmp_path):
    prog = appendix_b_path().read_bytes()
    with BoardLink(board, timeout=1.0) as link:
        res = link.upload(prog)
        assert res.crc32 == p.crc32(prog)
        assert link.info()[1] == p.crc32(prog)
        with pytest.raises(UploadError, match=r"refused the program: \d+:\d+"):
            link.upload(MOVE.replace("motor1", "motor9").encode())
        assert link.info()[1] == p.crc32(prog)  # the stored program is untouched
    bad = tmp_path / "bad.cpl"
    bad.write_text("(def main ()\n  (loop (send main 1)\n")
    r = run("upload", board, str(bad))
    assert r.returncode == 1 and "refused the program: " in r.stderr and r.stderr.count("\n") == 1


def _run_and_monitor(url, tmp_path, program, seconds, period_ms):
    """Upload `program` with the CLI, run it, and return `board monitor`'s telemetry rows."""
    prog = tmp_path / "prog.cpl"
    prog.write_text(program)
    assert run("upload", url, str(prog)).returncode == 0
    assert run("run", url).returncode == 0
    out = tmp_path / "telemetry.csv"
    r = run("board", "monitor", url, "--duration", f"{seconds}", "--period-ms", f"{period_ms}", "--out", str(out))
    assert r.returncode == 0, r.stderr
    return list(csv.DictReader(out.open()))


def test_a_running_program_drives_the_motors_and_telemetry_shows_it(board, tmp_path):
    rows = _run_and_monitor(board, tmp_path, MOVE, seconds=1.0, period_ms=50)
    assert len(rows) >= 10 and [int(x["seq"]) for x in rows] == list(range(int(rows[0]["seq"]),
                                                                          int(rows[0]["seq"]) + len(rows)))
    assert {(x["motor_left"], x["motor_right"]) for x in rows[2:]} == {("fastforward", "slowreverse")}
    assert list(rows[0]) == ["t", "robot", "board_ms", "seq", "ir1", "ir2", "ir3", "ir4", "b1", "b2", "b3", "b4",
                             "hall", "motor_left", "motor_right"]
    assert run("stop", board).returncode == 0


def test_the_watchdog_stops_the_motors_when_the_host_goes_silent(board, tmp_path):
    seen = []
    with BoardLink(board, on_line=seen.append) as link:
        link.upload(MOVE.encode())
        link.ok(p.Watchdog(0.3), "WATCHDOG")
        link.ok(p.Run(), "RUN")
        assert link.info()[0] == "running"
        time.sleep(1.0)  # silence is the condition under test: more than 3 watchdog periods of it
        assert link.info()[0] == "idle"


def test_scripted_sensors_reach_the_program(tmp_path):
    script = tmp_path / "s.csv"
    script.write_text("t_ms,ir1,ir2,ir3,ir4,b1,b2,b3,b4,hall\n0,10,20,30,40,1,0,0,1,0\n")
    proc, url = serve("--pty", "--sensors", str(script))
    try:
        seen: list = []
        with BoardLink(url, on_line=seen.append) as link:
            link.ok(p.Telemetry(20), "TELEMETRY")
            deadline = time.monotonic() + 1
            while time.monotonic() < deadline and not seen:
                line = link.read_line(time.monotonic() + 0.2)
                if line is not None:
                    seen.append(line)
        assert seen and seen[0].ir == (10, 20, 30, 40) and seen[0].brush == (1, 0, 0, 1)
    finally:
        stop_process(proc)


def upload_series(url: str, n: int, *, timeout: float = 0.3) -> int:
    """Upload n variants of Appendix B and check each outcome on a fresh link's INFO (truth: the
    board process's own stored-program CRC, not the host's): a reported success must be stored
    exactly; a failure must leave exactly the previous program or the new one. Returns the
    successes. Only the board link's own errors count as failures: any other exception is a bug."""
    base = appendix_b_path().read_bytes()
    with BoardLink(url, timeout=timeout, retries=40) as check:
        previous = check.info()[1]
    ok = 0
    for i in range(n):
        text = base + f"; upload {i}\n".encode()
        t0 = time.monotonic()
        try:
            with BoardLink(url, timeout=timeout, retries=8) as link:
                res = link.upload(text)
            success = True
        except BoardError as exc:  # UploadError, LinkError (a dropped port included), ProtocolError
            success = False
            assert "holds" in str(exc) or "refused" in str(exc) or "cannot open" in str(exc), exc
        assert time.monotonic() - t0 < 120  # nothing hangs
        with BoardLink(url, timeout=timeout, retries=40) as check:
            stored = check.info()[1]
        if success:
            assert res.crc32 == p.crc32(text) and stored == p.crc32(text), (i, stored)
            ok += 1
        else:
            assert stored in (previous, p.crc32(text)), (i, stored)
        previous = stored
    return ok


@pytest.mark.parametrize("faults", ["corrupt=0.002", "drop=0.05", "latency=0.05", "reset=0.05"])
def test_faulty_lines_never_give_a_false_success(faults):
    proc, url = serve("--pty", "--faults", faults, "--seed", "3")
    try:
        assert upload_series(url, 4) >= 2
    finally:
        stop_process(proc)


def test_a_dropped_port_is_reopened_and_the_upload_restarted():
    """A TCP board that cuts its first two connections after 1500 bytes (a cable pulled twice,
    mid-upload): the host reopens, says HELLO again and restarts from BEGIN; every upload is
    verified by a fresh INFO. A board that cuts every connection fails cleanly, saying what it holds."""
    proc, url = serve("--tcp", "127.0.0.1:0", "--faults", "disconnect=1500,disconnects=2")
    try:
        with BoardLink(url, timeout=0.5) as link:
            res = link.upload(appendix_b_path().read_bytes())
            assert res.reopened >= 1
        assert upload_series(url, 2) == 2
    finally:
        stop_process(proc)
    proc, url = serve("--tcp", "127.0.0.1:0", "--faults", "disconnect=1500")
    try:
        r = run("upload", url, str(appendix_b_path()))
        assert r.returncode == 1 and r.stderr.count("\n") == 1, r.stderr
        assert "the port dropped" in r.stderr and "still holds its previous program (CRC none)" in r.stderr
    finally:
        stop_process(proc)


def test_bad_ports_and_arguments_are_one_line_errors(tmp_path):
    r = run("upload", str(tmp_path / "no-such-port"), str(appendix_b_path()))
    assert r.returncode == 1 and "cannot open port" in r.stderr and r.stderr.count("\n") == 1
    r = run("board", "serve", "--faults", "melt=1")
    assert r.returncode == 1 and "unknown fault" in r.stderr


def test_a_program_compiled_for_another_board_is_refused_before_upload(tmp_path):
    from tests.conftest import DATA

    proc, url = serve("--pty", "--int-bits", "16")
    try:
        prog = tmp_path / "p.cpl"
        assert run("compile", str(DATA / "standard-predator-20.xml"), "--out", str(prog)).returncode == 0
        r = run("upload", url, str(prog))
        assert r.returncode == 1 and "compiled for 32-bit integers" in r.stderr and "int_bits 16" in r.stderr
        assert "nothing was sent to the board" in r.stderr
        with BoardLink(url) as link:
            assert link.info()[1] is None  # nothing was sent
    finally:
        stop_process(proc)


def test_a_network_program_drives_the_motors_as_the_interpreter_says(tmp_path):
    from firmware_cpl.devices import StaticDevices
    from firmware_cpl.interpreter import Machine
    from tests.conftest import DATA

    prog = tmp_path / "p.cpl"
    assert run("compile", str(DATA / "standard-predator-20.xml"), "--out", str(prog)).returncode == 0
    text = prog.read_text()
    outcomes = set()
    # readings for which the standard predator's network gives three different motor pairs
    for readings in ([217, 163, 130, 69, 0, 0, 0, 0, 0], [20, 76, 123, 108, 0, 0, 0, 0, 0],
                     [110, 223, 247, 36, 1, 1, 0, 0, 0]):
        ir, brush, hall = tuple(readings[:4]), tuple(readings[4:8]), readings[8]
        dev = StaticDevices(ir, brush, hall)
        Machine(text, dev).run_until_pause()
        expect = dev.motors  # (left, right) after one loop iteration
        outcomes.add(expect)
        script = tmp_path / "s.csv"
        script.write_text("t_ms,ir1,ir2,ir3,ir4,b1,b2,b3,b4,hall\n0," + ",".join(map(str, readings)) + "\n")
        proc, url = serve("--pty", "--sensors", str(script))
        try:
            seen: list = []
            with BoardLink(url, on_line=seen.append) as link:
                link.upload(prog.read_bytes())
                link.ok(p.Run(), "RUN")
                link.ok(p.Telemetry(20), "TELEMETRY")
                deadline = time.monotonic() + 1.0
                while time.monotonic() < deadline:
                    line = link.read_line(deadline)
                    if line is not None:
                        seen.append(line)
            tel = [x for x in seen if isinstance(x, p.TelemetryLine)]
            assert len(tel) > 5 and {(t.motor_left, t.motor_right) for t in tel[2:]} == {expect}
            assert tel[-1].ir == ir
        finally:
            stop_process(proc)
    assert len(outcomes) == 3


@pytest.mark.slow
@pytest.mark.parametrize("faults", ["corrupt=0.001", "corrupt=0.003", "drop=0.05", "drop=0.15", "latency=0.1",
                                    "reset=0.02", "reset=0.1", "tcp:disconnect=2500,disconnects=6",
                                    "tcp:disconnect=2500,drop=0.05,disconnects=6"])
def test_fault_matrix_many_uploads(faults):
    """Every reported success is the board's stored program; every failure leaves the old or the new one."""
    tcp = faults.startswith("tcp:")
    spec = faults.removeprefix("tcp:")
    proc, url = serve("--tcp", "127.0.0.1:0", "--faults", spec, "--seed", "11") if tcp else \
        serve("--pty", "--faults", spec, "--seed", "11")
    try:
        upload_series(url, 10)
    finally:
        stop_process(proc)


@pytest.mark.parametrize(("hall", "verdict", "code"), [(0, "moved", 0), (1, "still", 1)])
def test_selftest_reads_the_sensors_and_watches_the_wheels(tmp_path, hall, verdict, code):
    """SELFTEST (the firmware's extension): the IR ranges and switches come from the scripted
    sensors; a wheel counts as moved when the Hall sensor reports motion while it runs. The Python
    emulator, which has no self-test, is refused in one line."""
    script = tmp_path / "s.csv"
    script.write_text(f"t_ms,ir1,ir2,ir3,ir4,b1,b2,b3,b4,hall\n0,10,20,30,40,1,0,0,1,{hall}\n")
    proc, url = serve("--pty", "--sensors", str(script))
    try:
        r = run("board", "selftest", url)
        assert r.returncode == code, r.stderr
        assert "IR ranges 10-10,20-20,30-30,40-40, brushes 1001" in r.stdout and f"left wheel {verdict}" in r.stdout
    finally:
        stop_process(proc)
    proc, url = serve("--pty", "--runtime", "emulator")
    try:
        r = run("board", "selftest", url)
        assert r.returncode == 1 and "has no self-test" in r.stderr and r.stderr.count("\n") == 1
    finally:
        stop_process(proc)


@pytest.mark.parametrize("runtime", ["default", "emulator"])
def test_lights_reports_every_change_with_its_board_time(runtime):
    """LIGHTS ON (the extension `camera latency` uses), on the firmware and on the Python
    emulator: the first L line gives the lights as they stand, then one per change, alternating,
    at the blink program's pauses (BLINK_TICKS x 10 ms) on the board's tick grid: most changes
    within 3 ms of it, none more than 60 ms late (a board process held up by a busy host);
    LIGHTS OFF stops them. Truth: the program text's own pauses."""
    from bench.latency import BLINK_TICKS, blink_program

    proc, url = serve("--pty", *(() if runtime == "default" else ("--runtime", "emulator")))
    lines: list[p.LightLine] = []
    try:
        with BoardLink(url, timeout=1.0, on_line=lambda ln: lines.append(ln) if isinstance(ln, p.LightLine)
                       else None) as link:
            link.upload(blink_program(1).encode())
            assert isinstance(link.request(p.Lights(True), "LIGHTS", extension=True), p.Ok)
            link.ok(p.Run(), "RUN")
            end = time.monotonic() + 2.5
            while time.monotonic() < end:
                ln = link.read_line(end)
                if isinstance(ln, p.LightLine):
                    lines.append(ln)
            link.ok(p.Stop(), "STOP")
            link.request(p.Lights(False), "LIGHTS", extension=True)
            n = len(lines)
            t = time.monotonic() + 0.5
            while time.monotonic() < t:
                link.read_line(t)
            assert len(lines) == n  # no more after LIGHTS OFF
    finally:
        stop_process(proc)
    assert lines[0].lights == "00000000"
    changes = lines[1:]
    assert len(changes) >= 8
    states = [c.on(1) for c in changes]
    assert states[::2] == [True] * len(states[::2]) and states[1::2] == [False] * len(states[1::2])
    # the pauses run on the board's tick grid: change k is due sum(pauses before it) x 10 ms after
    # the first. A board process the host holds up a moment makes that one change late, not the
    # ones after it (on a loaded host: 0, 0, 0, 2, 2, 7, 0 ms, the fifth held up), and never early
    due = np.cumsum([0] + [10 * BLINK_TICKS[k % len(BLINK_TICKS)] for k in range(len(changes) - 1)])
    off = np.array([c.board_ms - changes[0].board_ms for c in changes]) - due
    late = off - off.min()
    assert np.median(late) <= 3 and late.max() <= 60, off.tolist()


BLINK = """; motor1 flips every tick
(team Flip (config {stdcpl.cnf} (fact (int (MUL 100)))) (cp main () (env (local (int (x 0))))
  (while true (send motor1 fastforward) (send main 1) (send motor1 stop) (send main 1))))
"""


@pytest.mark.parametrize("runtime", ["emulator", "micropython"])
def test_a_slow_boards_step_cost_slows_the_loop(runtime, tmp_path):
    """`--step-cost-ms 40` on 10 ms ticks: each step takes its tick plus 40 ms of compute time,
    so the motor word the telemetry shows flips every 50 ms instead of every 10 (the contract,
    docs/board.md). The emulator and the firmware implement it separately; both must agree."""
    from firmware_cpl.runtime import micropython_exe

    if runtime == "micropython" and micropython_exe() is None:
        pytest.skip("no micropython executable")
    proc, url = serve("--pty", "--runtime", runtime, "--step-cost-ms", "40")
    try:
        rows = _run_and_monitor(url, tmp_path, BLINK, seconds=2.0, period_ms=10)
        flips = [int(b["board_ms"]) for a, b in zip(rows, rows[1:], strict=False)
                 if a["motor_right"] != b["motor_right"]]
        assert len(flips) >= 20, flips
        period = float(np.median(np.diff(flips)))
        assert 40 <= period <= 60, (period, flips[:20])
    finally:
        stop_process(proc)
