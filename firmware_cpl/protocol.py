"""The board serial protocol `gapbench.board/1` (spec/board-protocol.md) as pure functions.

Framing: ASCII lines `<text> *XXXX\\n`, XXXX the CRC-16/CCITT-FALSE of the text. Requests
(host -> board), answers and unsolicited lines (board -> host) are small frozen
dataclasses; `format_*` turns them into framed bytes and `parse_*` back, refusing anything
malformed with a `ProtocolError`.
"""

from __future__ import annotations

import base64
import binascii
import re
import zlib
from dataclasses import dataclass

from firmware_cpl.devices import MOTOR_WORDS
from firmware_cpl.errors import BoardError

PROTOCOL = "gapbench.board/1"
MAX_LINE = 512  # bytes, including the terminator
MAX_DATA = 192  # decoded bytes per DATA chunk
STATES = ("idle", "upload", "running")


class ProtocolError(BoardError):
    """A line that does not follow the protocol."""


class FrameError(ProtocolError):
    """A line too long, not ASCII, or without its CRC suffix."""


class CrcError(ProtocolError):
    """The CRC suffix does not match the line."""


def _crc16_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return tuple(table)


_TABLE = _crc16_table()


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, no final xor."""
    crc = 0xFFFF
    for b in data:
        crc = ((crc << 8) & 0xFFFF) ^ _TABLE[((crc >> 8) ^ b) & 0xFF]
    return crc


def crc32(data: bytes) -> int:
    """CRC-32 (IEEE), as zlib.crc32."""
    return zlib.crc32(data) & 0xFFFFFFFF


def frame(text: str) -> bytes:
    """`text *XXXX\\n` as bytes."""
    raw = text.encode("ascii")
    line = raw + b" *%04X\n" % crc16(raw)
    if len(line) > MAX_LINE:
        raise FrameError(f"line of {len(line)} bytes exceeds {MAX_LINE}")
    return line


_SUFFIX = re.compile(rb"^(.*) \*([0-9A-F]{4})$", re.S)


def unframe(line: bytes) -> str:
    """The text of a framed line as read from the port (ending in a newline; a carriage
    return before it is ignored), CRC checked."""
    if len(line) > MAX_LINE:
        raise FrameError(f"line of {len(line)} bytes exceeds {MAX_LINE}")
    if not line.endswith(b"\n"):
        raise FrameError("line does not end with a newline")
    body = line[:-1]
    if body.endswith(b"\r"):
        body = body[:-1]
    m = _SUFFIX.match(body)
    if m is None:
        raise FrameError("missing CRC suffix")
    text, crc = m.group(1), int(m.group(2), 16)
    if crc16(text) != crc:
        raise CrcError(f"CRC {crc:04X} does not match {crc16(text):04X}")
    try:
        return text.decode("ascii")
    except UnicodeDecodeError:
        raise FrameError("line is not ASCII") from None


# --- requests (host -> board) ------------------------------------------------------------------
@dataclass(frozen=True)
class Hello:
    pass


@dataclass(frozen=True)
class Begin:
    nbytes: int
    crc32: int


@dataclass(frozen=True)
class Data:
    offset: int
    payload: bytes


@dataclass(frozen=True)
class Commit:
    pass


@dataclass(frozen=True)
class Abort:
    pass


@dataclass(frozen=True)
class Run:
    pass


@dataclass(frozen=True)
class Stop:
    pass


@dataclass(frozen=True)
class Info:
    pass


@dataclass(frozen=True)
class Telemetry:
    period_ms: int | None  # None: OFF


@dataclass(frozen=True)
class Ping:
    pass


@dataclass(frozen=True)
class Watchdog:
    seconds: float  # 0: off


@dataclass(frozen=True)
class SelfTest:
    """`SELFTEST` (extension, docs/board.md): an idle board reads its sensors and runs each motor."""


@dataclass(frozen=True)
class Heap:
    """`HEAP` (extension, docs/board.md): the board collects its garbage and answers
    `OK HEAP <bytes in use> <bytes free>` of its heap."""


@dataclass(frozen=True)
class Lights:
    """`LIGHTS ON|OFF` (extension, docs/board.md): report every change of the lights as an `L` line."""

    on: bool


Request = (Hello | Begin | Data | Commit | Abort | Run | Stop | Info | Telemetry | Ping | Watchdog | SelfTest | Lights
           | Heap)
_SIMPLE = {"HELLO": Hello, "COMMIT": Commit, "ABORT": Abort, "RUN": Run, "STOP": Stop, "INFO": Info,
           "PING": Ping, "SELFTEST": SelfTest, "HEAP": Heap}


def request_text(req: Request) -> str:
    """The request's text (without framing)."""
    if isinstance(req, Begin):
        return f"BEGIN {req.nbytes} {req.crc32:08X}"
    if isinstance(req, Data):
        return f"DATA {req.offset} {base64.b64encode(req.payload).decode('ascii')}"
    if isinstance(req, Telemetry):
        return "TELEMETRY OFF" if req.period_ms is None else f"TELEMETRY {req.period_ms}"
    if isinstance(req, Watchdog):
        return f"WATCHDOG {req.seconds:g}"
    if isinstance(req, Lights):
        return "LIGHTS ON" if req.on else "LIGHTS OFF"
    for word, cls in _SIMPLE.items():
        if isinstance(req, cls):
            return word
    raise ProtocolError(f"not a request: {req!r}")


def format_request(req: Request) -> bytes:
    """A framed request line."""
    return frame(request_text(req))


def _int(word: str, what: str, lo: int = 0, hi: int | None = None) -> int:
    if not re.fullmatch(r"\d+", word):
        raise ProtocolError(f"{what} must be a non-negative integer, got {word!r}")
    v = int(word)
    if v < lo or (hi is not None and v > hi):
        raise ProtocolError(f"{what} out of range: {v}")
    return v


def _hex32(word: str, what: str) -> int:
    if not re.fullmatch(r"[0-9A-Fa-f]{8}", word):
        raise ProtocolError(f"{what} must be 8 hex digits, got {word!r}")
    return int(word, 16)


def parse_request(text: str) -> Request:
    """A request from its (unframed) text."""
    words = text.split(" ")
    head, args = words[0], words[1:]
    if head in _SIMPLE:
        if args:
            raise ProtocolError(f"{head} takes no arguments")
        simple: Request = _SIMPLE[head]()  # type: ignore[assignment]
        return simple
    if head == "BEGIN" and len(args) == 2:
        return Begin(_int(args[0], "BEGIN size"), _hex32(args[1], "BEGIN crc32"))
    if head == "DATA" and len(args) == 2:
        try:
            payload = base64.b64decode(args[1], validate=True)
        except (binascii.Error, ValueError):
            raise ProtocolError("DATA payload is not base64") from None
        if len(payload) > MAX_DATA:
            raise ProtocolError(f"DATA chunk of {len(payload)} bytes exceeds {MAX_DATA}")
        return Data(_int(args[0], "DATA offset"), payload)
    if head == "TELEMETRY" and len(args) == 1:
        return Telemetry(None if args[0] == "OFF" else _int(args[0], "TELEMETRY period", 1))
    if head == "LIGHTS" and len(args) == 1 and args[0] in ("ON", "OFF"):
        return Lights(args[0] == "ON")
    if head == "WATCHDOG" and len(args) == 1:
        try:
            seconds = float(args[0])
        except ValueError:
            raise ProtocolError(f"WATCHDOG seconds must be a number, got {args[0]!r}") from None
        if not 0 <= seconds < 1e6:
            raise ProtocolError(f"WATCHDOG seconds out of range: {args[0]}")
        return Watchdog(seconds)
    raise ProtocolError(f"unknown request {text[:40]!r}")


# --- board -> host -----------------------------------------------------------------------------
@dataclass(frozen=True)
class Ok:
    """`OK <what> [fields...]`; fields as text."""

    what: str
    fields: tuple[str, ...] = ()


@dataclass(frozen=True)
class Err:
    """`ERR <code> [detail]`: CRC, OFFSET, COMPILE, INCOMPLETE, CHECKSUM, and the extensions
    STATE (request not valid now), SIZE (program too large), REQUEST (malformed or unknown)."""

    code: str
    detail: str = ""


@dataclass(frozen=True)
class TelemetryLine:
    board_ms: int
    seq: int
    ir: tuple[int, int, int, int]
    brush: tuple[int, int, int, int]
    hall: int
    motor_left: str
    motor_right: str


@dataclass(frozen=True)
class ProgramError:
    board_ms: int
    message: str


@dataclass(frozen=True)
class LightLine:
    """`L <board-ms> <lights>` (extension, after `LIGHTS ON`): the lights changed at that board
    time; `lights` is eight characters 0/1, light1 first."""

    board_ms: int
    lights: str

    def on(self, n: int) -> bool:
        """Whether light n (1..8) is on."""
        return self.lights[n - 1] == "1"


BoardLine = Ok | Err | TelemetryLine | ProgramError | LightLine


def board_text(line: BoardLine) -> str:
    """The text of a board line (without framing)."""
    if isinstance(line, Ok):
        return " ".join(("OK", line.what) + line.fields)
    if isinstance(line, Err):
        return f"ERR {line.code}" + (f" {line.detail}" if line.detail else "")
    if isinstance(line, TelemetryLine):
        vals = [line.board_ms, line.seq, *line.ir, *line.brush, line.hall]
        return "T " + " ".join(str(v) for v in vals) + f" {line.motor_left} {line.motor_right}"
    if isinstance(line, ProgramError):
        return f"E {line.board_ms} {line.message}"
    if isinstance(line, LightLine):
        return f"L {line.board_ms} {line.lights}"
    raise ProtocolError(f"not a board line: {line!r}")


def format_board(line: BoardLine) -> bytes:
    """A framed board line; over-long details are cut to fit."""
    text = board_text(line)
    room = MAX_LINE - 7  # " *XXXX\n"
    if len(text) > room:
        text = text[:room]
    return frame(text.encode("ascii", "replace").decode("ascii"))


def parse_board(text: str) -> BoardLine:
    """A board line from its (unframed) text."""
    words = text.split(" ")
    if words[0] == "OK" and len(words) >= 2:
        return Ok(words[1], tuple(words[2:]))
    if words[0] == "ERR" and len(words) >= 2:
        return Err(words[1], " ".join(words[2:]))
    if words[0] == "T":
        if len(words) != 14:
            raise ProtocolError(f"telemetry line needs 13 fields, got {len(words) - 1}")
        n = [_int(w, "telemetry field") for w in words[1:12]]
        if any(v > 255 for v in n[2:6]) or any(v > 1 for v in n[6:11]):
            raise ProtocolError("telemetry value out of range")
        for w in words[12:]:
            if w not in MOTOR_WORDS:
                raise ProtocolError(f"unknown motor word {w!r}")
        return TelemetryLine(n[0], n[1], (n[2], n[3], n[4], n[5]), (n[6], n[7], n[8], n[9]), n[10],
                             words[12], words[13])
    if words[0] == "L" and len(words) == 3:
        if not re.fullmatch(r"[01]{8}", words[2]):
            raise ProtocolError(f"light states must be 8 characters 0/1, got {words[2][:12]!r}")
        return LightLine(_int(words[1], "light time"), words[2])
    if words[0] == "E" and len(words) >= 2:
        return ProgramError(_int(words[1], "error time"), " ".join(words[2:]))
    raise ProtocolError(f"unknown board line {text[:40]!r}")


def hello_answer(board_id: str, fw: str, int_bits: int, tick_ms: int, max_bytes: int) -> Ok:
    """The board's answer to HELLO."""
    return Ok("HELLO", (PROTOCOL, board_id, fw, str(int_bits), str(tick_ms), str(max_bytes)))


@dataclass(frozen=True)
class BoardInfo:
    """What HELLO tells the host."""

    protocol: str
    board_id: str
    fw_version: str
    int_bits: int
    tick_ms: int
    max_program_bytes: int


def parse_hello(ok: Ok) -> BoardInfo:
    """The fields of an `OK HELLO` answer."""
    if ok.what != "HELLO" or len(ok.fields) != 6:
        raise ProtocolError(f"bad HELLO answer: {board_text(ok)!r}")
    p, bid, fw, bits, tick, size = ok.fields
    return BoardInfo(p, bid, fw, _int(bits, "int-bits", 8, 64), _int(tick, "tick-ms", 1), _int(size, "max bytes"))
