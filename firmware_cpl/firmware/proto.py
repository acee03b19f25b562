# gapbench.board/1 framing and requests, board side (MicroPython and CPython).
# Lines are `text *XXXX\n` with CRC-16/CCITT-FALSE of the text (spec/board-protocol.md).

import binascii
from array import array

PROTOCOL = "gapbench.board/1"
MAX_LINE = 512
MAX_DATA = 192


def _table():
    t = array("H", bytes(512))  # 512 bytes; a list of 256 ints would take 2 KB of a 64-bit heap
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
        t[byte] = crc & 0xFFFF
    return t


_T = _table()


def crc16(data):
    crc = 0xFFFF
    for b in data:
        crc = ((crc << 8) & 0xFFFF) ^ _T[((crc >> 8) ^ b) & 0xFF]
    return crc


def crc32(data, crc=0):
    """CRC-32 of `data`, continuing from `crc` (the CRC of what came before it)."""
    return binascii.crc32(data, crc) & 0xFFFFFFFF


def file_crc32(path, chunk=256):
    """CRC-32 of a file read a chunk at a time."""
    crc = 0
    with open(path, "rb") as f:
        while True:
            b = f.read(chunk)
            if not b:
                return crc
            crc = crc32(b, crc)


def frame(text):
    raw = text.encode()
    return raw + (" *%04X\n" % crc16(raw)).encode()


class Refused(Exception):
    """A request answered with ERR <code> <detail>."""

    def __init__(self, code, detail=""):
        super().__init__(code)
        self.code = code
        self.detail = detail


def unframe(line):
    """The text of a line without its newline; Refused("CRC") when damaged."""
    if len(line) > MAX_LINE:
        raise Refused("CRC", "frame")
    body = line[:-1] if line.endswith(b"\n") else line
    if body.endswith(b"\r"):
        body = body[:-1]
    if len(body) < 6 or body[-6:-4] != b" *":
        raise Refused("CRC", "frame")
    text, tail = body[:-6], body[-4:]
    try:
        want = int(tail.decode(), 16)
    except (ValueError, UnicodeError):
        raise Refused("CRC", "frame")
    if tail.upper() != tail or crc16(text) != want:
        raise Refused("CRC")
    try:
        return text.decode()
    except UnicodeError:
        raise Refused("CRC", "frame")


def _int(word, what, lo=0, hi=None):
    if not word or len(word) > 12 or not word.isdigit():
        raise Refused("REQUEST", what + " must be a number")
    v = int(word)
    if v < lo or (hi is not None and v > hi):
        raise Refused("REQUEST", what + " out of range")
    return v


def _hex32(word, what):
    if len(word) != 8:
        raise Refused("REQUEST", what + " must be 8 hex digits")
    try:
        return int(word, 16)
    except ValueError:
        raise Refused("REQUEST", what + " must be 8 hex digits")


SIMPLE = ("HELLO", "COMMIT", "ABORT", "RUN", "STOP", "INFO", "PING", "SELFTEST", "HEAP")


def parse_request(text):
    """(head, args) of a request; Refused("REQUEST") when malformed."""
    words = text.split(" ")
    head, args = words[0], words[1:]
    if head in SIMPLE:
        if args:
            raise Refused("REQUEST", head + " takes no arguments")
        return head, ()
    if head == "BEGIN" and len(args) == 2:
        return head, (_int(args[0], "BEGIN size"), _hex32(args[1], "BEGIN crc32"))
    if head == "DATA" and len(args) == 2:
        try:
            payload = binascii.a2b_base64(args[1])
        except ValueError:
            raise Refused("REQUEST", "DATA payload is not base64")
        if len(payload) > MAX_DATA:
            raise Refused("REQUEST", "DATA chunk too long")
        return head, (_int(args[0], "DATA offset"), payload)
    if head == "TELEMETRY" and len(args) == 1:
        return head, (None if args[0] == "OFF" else _int(args[0], "TELEMETRY period", 1, 3600000),)
    if head == "LIGHTS" and len(args) == 1 and args[0] in ("ON", "OFF"):
        return head, (args[0] == "ON",)
    if head == "WATCHDOG" and len(args) == 1:
        try:
            s = float(args[0])
        except ValueError:
            raise Refused("REQUEST", "WATCHDOG seconds must be a number")
        if not 0 <= s < 1e6:
            raise Refused("REQUEST", "WATCHDOG seconds out of range")
        return head, (s,)
    raise Refused("REQUEST", "unknown request")


def read_ready(poller, stream, timeout_ms):
    """The bytes `stream` has within timeout_ms (at most 256; b"" when none, None at end of input),
    read one at a time while `poller` says more are ready (a HAL's serial line on stdio)."""
    got = bytearray()
    ev = poller.poll(timeout_ms)
    while ev:
        ch = stream.read(1)
        if not ch:  # end of input (a board's stdio never ends; a test's does)
            return None if not got else bytes(got)
        got.extend(ch)
        if len(got) >= 256:
            break
        ev = poller.poll(0)
    return bytes(got)
