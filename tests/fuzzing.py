"""Fuzzing the readers and the board: seeds, mutations, targets.

Each input kind has a target that feeds one input to the code users feed files to (the genome
reader and validator, the envelope reader, lab.toml, a recording directory, the CPL compiler and
interpreter, the board's line handler). A target may refuse an input only with the project's
own errors (`sim.errors.GapbenchError`): any other exception is a crash, the bug fuzzing looks
for. Inputs are real files mutated: the thesis's genomes and CPL program (tests/data), a shipped
envelope, a lab file and a short synthetic recording, with byte flips, cuts, repeats and nasty
tokens (huge numbers, deep nesting, NaN, non-UTF-8 bytes) spliced in.

Used by `tests/test_fuzz.py` (Hypothesis, small, in the default suite) and
`benchmarks/fuzz.py` (`make fuzz`: 10,000 cases per kind).
"""

from __future__ import annotations

import random
import re
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

from sim.errors import GapbenchError

DATA = Path(__file__).parent / "data"

NASTY = [
    b"9" * 5001, b"-" + b"9" * 400, b"1e309", b"-1e400", b"1e-400", b"NaN", b"Infinity", b"-0", b"0x7fffffff",
    b"[" * 3000, b"{\"a\":" * 3000, b"(" * 3000, b"<a>" * 3000, b"\xff\xfe\x00", b"\x00", b"\r\n", b"\"",
    b"18446744073709551616", b"-9223372036854775809", b"1" * 30, b"'", b"]]]]", b"}}}", b")))", b"</", b"&lt;",
    b"\xc3\x28", b"\xed\xa0\x80", b" " * 4000, b"\n" * 2000, b"true", b"null", b"[]", b"{}", b"0.0000001",
]


_NUMBER = re.compile(rb"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")


def mutate(seed: bytes, rng: random.Random, rounds: int | None = None) -> bytes:
    """A few random edits of `seed`."""
    data = bytearray(seed)
    for _ in range(rounds or rng.randint(1, 4)):
        op = rng.choice((0, 1, 2, 2, 2, 3, 4, 5))
        pos = rng.randrange(len(data) + 1)
        if op == 0 and data:  # flip bytes
            for _ in range(rng.randint(1, 8)):
                data[rng.randrange(len(data))] = rng.randrange(256)
        elif op == 1:  # splice a nasty token
            data[pos:pos] = rng.choice(NASTY)
        elif op == 2:  # replace one of the numbers with a nasty token (the document stays well-formed)
            spans = [m.span() for m in _NUMBER.finditer(bytes(data))]
            if spans:
                a, b = rng.choice(spans)
                data[a:b] = rng.choice(NASTY)
        elif op == 3:  # cut a span
            data[pos:pos + rng.randint(1, 200)] = b""
        elif op == 4:  # repeat a span
            span = bytes(data[pos:pos + rng.randint(1, 100)])
            data[pos:pos] = span * rng.randint(2, 50)
        else:  # truncate
            data = data[:pos]
    return bytes(data)


# --- seeds --------------------------------------------------------------------------------------
def seeds() -> dict[str, list[bytes]]:
    from bench.realities import reality_path

    return {
        "genome": [(DATA / n).read_bytes() for n in ("standard-predator-20.xml", "standard-prey-20.xml",
                                                       "example-predator.xml")],
        "envelope": [reality_path("thesis-like").read_bytes()],
        "lab": [lab_seed().encode()],
        "cpl": [(DATA / "appendix-b.cpl").read_bytes()],
        "protocol": [line.encode() for line in PROTOCOL_LINES],
    }


def lab_seed() -> str:
    """A lab file as `gapbench twin up` writes it."""
    from bench.lab import Lab, LabRobot, lab_toml
    from calibration.synth import arena_markers

    lab = Lab(K=[[700.0, 0.0, 640.0], [0.0, 700.0, 360.0], [0.0, 0.0, 1.0]], dist=[0.0] * 5,
              dictionary="DICT_4X4_50", arena_markers=arena_markers((325.0, 280.0)),
              robots={"pred": LabRobot(marker_id=10), "prey": LabRobot(marker_id=11)}, latency_s=0.07, fps=30.0)
    return lab_toml(lab)


PROTOCOL_LINES = ["HELLO", "INFO", "BEGIN 30 1A2B3C4D", "DATA 0 KHRlYW0gVCAoY29uZmlnIHt4fSkp", "COMMIT", "ABORT",
                  "RUN", "STOP", "TELEMETRY 50", "TELEMETRY OFF", "PING", "WATCHDOG 2", "WATCHDOG 0"]


# --- targets ------------------------------------------------------------------------------------
def genome_target(data: bytes) -> None:
    from sim.genome.xmlio import parse_genome
    from sim.phenotype import phenotype

    g = parse_genome(data, "fuzz.xml")
    phenotype(g)  # validate: the body must build or be refused


def envelope_target(data: bytes) -> None:
    from sim.envelope import parse_envelope

    parse_envelope(data, "fuzz.json")


def lab_target(data: bytes) -> None:
    from bench.lab import read_lab

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "lab.toml"
        p.write_bytes(data)
        read_lab(p)


def cpl_target(data: bytes) -> None:
    from firmware_cpl.devices import StaticDevices
    from firmware_cpl.interpreter import Machine, check_program

    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        return  # the board and `cpl` refuse non-UTF-8 before parsing (tested separately)
    prog = check_program(text, int_bits=32)
    m = Machine(prog, StaticDevices((120, 30, 0, 255), (1, 0, 0, 1), 0), int_bits=32, max_seconds=0.5)
    for _ in range(3):
        if m.run_until_pause() is None:
            break


def protocol_target(data: bytes) -> None:
    """Lines at a board (CRC-framed and raw): it must answer every one, and never raise."""
    from firmware_cpl import protocol as p
    from firmware_cpl.board import Board

    board = _BOARD.setdefault("b", Board(board_id="fuzz"))
    for raw in data.split(b"\n")[:20]:
        for line in (raw + b"\n", _reframe(raw)):
            out = board.receive(line)
            assert out and all(o.endswith(b"\n") for o in out), (line, out)
        board.poll()
    _ = p


_BOARD: dict[str, object] = {}


def _reframe(raw: bytes) -> bytes:
    from firmware_cpl import protocol as p

    try:
        return p.frame(raw.decode("utf-8", "replace"))
    except Exception:  # noqa: BLE001 - framing itself is not under test here
        return raw + b"\n"


def recording_target(data: bytes, which: str, base: Path) -> None:
    """A copy of the seed recording with one of its files replaced by `data`, read as a recording."""
    from calibration.recording import read_recording

    with tempfile.TemporaryDirectory() as d:
        rec = Path(d) / "rec"
        shutil.copytree(base, rec)
        (rec / which).write_bytes(data)
        read_recording(rec)


TARGETS: dict[str, Callable[[bytes], None]] = {
    "genome": genome_target,
    "envelope": envelope_target,
    "lab": lab_target,
    "cpl": cpl_target,
    "protocol": protocol_target,
}
RECORDING_FILES = ("recording.json", "frames.csv", "telemetry.csv")


def seed_recording(root: Path) -> Path:
    """A 2 s synthetic recording (the seed of the recording kind)."""
    from calibration.synth import write_synthetic
    from tests.calibration.synthetic import small_scene

    out = root / "seed-rec"
    if not out.exists():
        write_synthetic(small_scene(seconds=2.0), out)
    return out


def run_case(target: Callable[[bytes], None], data: bytes) -> str | None:
    """None when the target took the input or refused it with a project error; else the crash."""
    try:
        target(data)
    except GapbenchError:
        return None
    except Exception as exc:  # noqa: BLE001 - that is what fuzzing reports
        return f"{type(exc).__name__}: {str(exc)[:200]}"
    return None
