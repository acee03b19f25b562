"""The host side of `gapbench.board/1`: requests with timeouts and retries, verified uploads.

Ports are opened with `serial.serial_for_url`: `/dev/ttyUSB0`, a pty path, `socket://host:port`.
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable
from dataclasses import dataclass

import serial

from firmware_cpl import protocol as p
from firmware_cpl.errors import BoardError

_TARGET = re.compile(rb"; target: (\d+)-bit integers, board tick (\d+) ms")


class UploadError(BoardError):
    """The board did not confirm an upload (the stored program is whatever it was before)."""


class LinkError(BoardError):
    """The port cannot be opened, or the board does not answer."""


@dataclass(frozen=True)
class UploadResult:
    crc32: int
    nbytes: int
    seconds: float
    retries: int


class BoardLink:
    """A connection to one board.

    Args:
        url: a device path or pyserial URL.
        baud: line speed.
        timeout: seconds to wait for each answer.
        retries: how often a request is re-sent after a timeout or a garbled answer.
        on_line: called with every unsolicited board line (telemetry, program errors).
    """

    def __init__(self, url: str, *, baud: int = 115200, timeout: float = 1.0, retries: int = 5,
                 on_line: Callable[[p.BoardLine], None] | None = None):
        self.url, self.timeout, self.retries = url, timeout, retries
        self.on_line = on_line
        self.retried = 0
        try:
            self.port = serial.serial_for_url(url, baudrate=baud, timeout=timeout)
        except (serial.SerialException, ValueError, OSError) as exc:
            raise LinkError(f"{url}: cannot open port: {exc}") from None

    def close(self) -> None:
        self.port.close()

    def __enter__(self) -> BoardLink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def read_line(self, deadline: float) -> p.BoardLine | None:
        """The next well-formed board line before the deadline, or None (garbled lines are skipped)."""
        while time.monotonic() < deadline:
            self.port.timeout = max(0.001, deadline - time.monotonic())
            raw = self.port.readline()
            if not raw:
                return None
            if not raw.endswith(b"\n"):
                continue
            try:
                return p.parse_board(p.unframe(raw))
            except p.ProtocolError:
                continue
        return None

    def request(self, req: p.Request, expect: str, retries: int | None = None) -> p.Ok | p.Err:
        """Send a request and return its answer (`OK <expect>` or an `ERR` other than CRC).

        Re-sends after a timeout or an `ERR CRC` (the board saw a corrupted line), at most
        `retries` times.

        Raises:
            LinkError: no usable answer after all retries.
        """
        line = p.format_request(req)
        retries = self.retries if retries is None else retries
        for attempt in range(retries + 1):
            if attempt:
                self.retried += 1
            try:
                self.port.write(line)
                self.port.flush()
            except (serial.SerialException, OSError) as exc:
                raise LinkError(f"{self.url}: write failed: {exc}") from None
            deadline = time.monotonic() + self.timeout
            while True:
                ans = self.read_line(deadline)
                if ans is None:
                    break  # timeout: send again
                if isinstance(ans, (p.TelemetryLine, p.ProgramError)):
                    if self.on_line:
                        self.on_line(ans)
                    continue
                if isinstance(ans, p.Err) and ans.code in ("CRC", "REQUEST"):
                    break  # our line arrived garbled: send again
                if isinstance(ans, p.Ok) and ans.what != expect:
                    continue  # a late answer to an earlier attempt
                return ans
        raise LinkError(f"{self.url}: no answer to {p.request_text(req).split(' ')[0]} after "
                        f"{retries + 1} attempts ({self.timeout:g} s each)")

    def ok(self, req: p.Request, expect: str) -> p.Ok:
        """`request`, refusing an ERR answer."""
        ans = self.request(req, expect)
        if isinstance(ans, p.Err):
            raise UploadError(f"{self.url}: {p.request_text(req).split(' ')[0]} refused: ERR {ans.code} {ans.detail}"
                              .rstrip())
        return ans

    def hello(self) -> p.BoardInfo:
        """Identify the board; refuses another protocol."""
        info = p.parse_hello(self.ok(p.Hello(), "HELLO"))
        if info.protocol != p.PROTOCOL:
            raise LinkError(f"{self.url}: board speaks {info.protocol}, not {p.PROTOCOL}")
        return info

    def info(self) -> tuple[str, int | None, int]:
        """(state, stored program CRC-32 or None, uptime ms)."""
        ans = self.ok(p.Info(), "INFO")
        if len(ans.fields) != 3:
            raise LinkError(f"{self.url}: bad INFO answer {p.board_text(ans)!r}")
        state, crc, up = ans.fields
        return state, None if crc == "none" else int(crc, 16), int(up)

    def upload(self, program: bytes) -> UploadResult:
        """HELLO, BEGIN, DATA..., COMMIT, then INFO to confirm the stored CRC.

        Raises:
            UploadError: the board refused (compile error with line:col, size) or did not
                confirm; the previously stored program is untouched.
        """
        t0 = time.monotonic()
        self.retried = 0
        info = self.hello()
        if len(program) > info.max_program_bytes:
            raise UploadError(f"program of {len(program)} bytes exceeds the board's {info.max_program_bytes}")
        target = _TARGET.search(program[:2000])
        if target:  # the compiler's header names the board it bounded the arithmetic and timing for
            bits, tick = int(target.group(1)), int(target.group(2))
            if bits > info.int_bits or tick != info.tick_ms:
                raise UploadError(f"the program was compiled for {bits}-bit integers and {tick} ms ticks; the board "
                                  f"has {info.int_bits}-bit integers and {info.tick_ms} ms ticks (compile again "
                                  f"with --int-bits {info.int_bits} --tick-ms {info.tick_ms})")
        crc = p.crc32(program)
        state, _, _ = self.info()
        if state == "running":
            self.ok(p.Stop(), "STOP")
        size = p.MAX_DATA  # shrinks while lines get damaged (shorter lines survive noise better), grows back
        for _round in range(self.retries + 1):
            self.ok(p.Begin(len(program), crc), "BEGIN")
            offset = 0
            restart = False
            good = 0
            failures = 0
            while offset < len(program):
                chunk = program[offset:offset + size]
                try:  # one attempt at a time: a damaged line is sent again shorter
                    ans = self.request(p.Data(offset, chunk), "DATA", retries=0)
                except LinkError:
                    failures += 1
                    self.retried += 1
                    if failures > self.retries:
                        raise
                    size, good = max(16, size // 2), 0
                    continue
                failures = 0
                good += 1
                if good >= 8 and size < p.MAX_DATA:
                    size, good = min(p.MAX_DATA, size * 2), 0
                if isinstance(ans, p.Err):
                    if ans.code == "OFFSET":
                        offset = int(ans.detail)  # the board tells where it is
                        continue
                    if ans.code == "STATE":  # the board lost the upload (reset): start again
                        restart = True
                        break
                    raise UploadError(f"{self.url}: DATA refused: ERR {ans.code} {ans.detail}".rstrip())
                offset = int(ans.fields[0])
            if restart:
                continue
            ans = self.request(p.Commit(), "COMMIT")
            if isinstance(ans, p.Err):
                if ans.code == "COMPILE":
                    raise UploadError(f"{self.url}: the board refused the program: {ans.detail}")
                if ans.code in ("STATE", "INCOMPLETE", "CHECKSUM"):
                    continue  # lost or damaged on the way: upload again
                raise UploadError(f"{self.url}: COMMIT refused: ERR {ans.code} {ans.detail}".rstrip())
            if ans.fields != (f"{crc:08X}",):
                raise UploadError(f"{self.url}: COMMIT answered CRC {' '.join(ans.fields)}, expected {crc:08X}")
            _, stored, _ = self.info()
            if stored != crc:
                raise UploadError(f"{self.url}: the board reports stored program "
                                  f"{'none' if stored is None else f'{stored:08X}'}, expected {crc:08X}")
            return UploadResult(crc, len(program), time.monotonic() - t0, self.retried)
        raise UploadError(f"{self.url}: the upload did not complete after {self.retries + 1} attempts")
