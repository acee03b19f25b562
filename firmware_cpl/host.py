"""The host side of `gapbench.board/1`: requests with timeouts and retries, verified uploads.

Ports are opened with `serial.serial_for_url`: `/dev/ttyUSB0`, a pty path, `socket://host:port`.
"""

from __future__ import annotations

import contextlib
import dataclasses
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


class LinkDropped(LinkError):
    """The port went away mid-exchange (a cable pulled, a USB adapter reset, a socket closed);
    the link has been reopened (or says it could not be) when this is raised."""


@dataclass(frozen=True)
class UploadResult:
    crc32: int
    nbytes: int
    seconds: float
    retries: int
    reopened: int = 0  # times the port dropped and was reopened during the upload


class BoardLink:
    """A connection to one board.

    Args:
        url: a device path or pyserial URL.
        baud: line speed.
        timeout: seconds to wait for each answer.
        retries: how often a request is re-sent after a timeout or a garbled answer.
        on_line: called with every unsolicited board line (telemetry, program errors).
        reconnects: how often a dropped port is reopened (per drop, with backoff) before the
            link gives up; each reopening counts in `reopened`.
        backoff_s: the first wait before reopening; it doubles per attempt, up to 2 s.
    """

    def __init__(self, url: str, *, baud: int = 115200, timeout: float = 1.0, retries: int = 5,
                 on_line: Callable[[p.BoardLine], None] | None = None, reconnects: int = 5,
                 backoff_s: float = 0.1):
        self.url, self.timeout, self.retries, self.baud = url, timeout, retries, baud
        self.on_line = on_line
        self.retried = 0
        self.reconnects, self.backoff_s = reconnects, backoff_s
        self.reopened = 0
        try:
            self.port = serial.serial_for_url(url, baudrate=baud, timeout=timeout)
        except (serial.SerialException, ValueError, OSError) as exc:
            raise LinkError(f"{url}: cannot open port: {exc}") from None
        self._discard_stale()

    def _discard_stale(self) -> None:
        """Drop what arrived before this link existed: none of it answers our requests."""
        with contextlib.suppress(serial.SerialException, OSError, AttributeError):
            self.port.reset_input_buffer()

    def close(self) -> None:
        with contextlib.suppress(serial.SerialException, OSError):
            self.port.close()

    def reopen(self, why: str) -> None:
        """Close the port and open it again, up to `reconnects` attempts with doubling waits.

        Raises:
            LinkError: it could not be reopened (naming why it was dropped and the last error).
        """
        self.close()
        delay, last = self.backoff_s, ""
        for _ in range(max(self.reconnects, 1)):
            time.sleep(delay)
            delay = min(2 * delay, 2.0)
            try:
                self.port = serial.serial_for_url(self.url, baudrate=self.baud, timeout=self.timeout)
            except (serial.SerialException, ValueError, OSError) as exc:
                last = str(exc)
                continue
            self.reopened += 1
            self._discard_stale()
            return
        raise LinkError(f"{self.url}: the port dropped ({why}) and could not be reopened after "
                        f"{max(self.reconnects, 1)} attempts: {last}")

    def dropped(self, exc: BaseException) -> LinkDropped:
        """Reopen after a drop and return the LinkDropped to raise (LinkError if reopening failed)."""
        why = str(exc) or type(exc).__name__
        if self.reopened >= self.reconnects * 4:  # a port that keeps dropping: stop trying
            raise LinkError(f"{self.url}: the port keeps dropping ({self.reopened} times; last: {why})")
        self.reopen(why)
        return LinkDropped(f"{self.url}: the port dropped ({why}); reopened")

    def __enter__(self) -> BoardLink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def read_line(self, deadline: float) -> p.BoardLine | None:
        """The next well-formed board line before the deadline, or None (garbled lines are skipped)."""
        while time.monotonic() < deadline:
            try:
                self.port.timeout = max(0.001, deadline - time.monotonic())
                raw = self.port.readline()
            except (serial.SerialException, OSError) as exc:
                raise self.dropped(exc) from None
            if not raw:
                return None
            if not raw.endswith(b"\n"):
                continue
            try:
                return p.parse_board(p.unframe(raw))
            except p.ProtocolError:
                continue
        return None

    def request(self, req: p.Request, expect: str, retries: int | None = None,
                resend_on_drop: bool = True, extension: bool = False) -> p.Ok | p.Err:
        """Send a request and return its answer (`OK <expect>` or an `ERR` other than CRC).

        Re-sends after a timeout or an `ERR CRC` (the board saw a corrupted line), at most
        `retries` times. A dropped port is reopened; the request is then sent again when
        `resend_on_drop` (requests that are safe to repeat), else LinkDropped is raised so the
        caller can start its exchange over (an upload restarts from HELLO). For an `extension`
        request (not in the contract), `ERR REQUEST` is the answer: a board without it.

        Raises:
            LinkError: no usable answer after all retries, or the port could not be reopened.
            LinkDropped: the port dropped and `resend_on_drop` is false.
        """
        line = p.format_request(req)
        retries = self.retries if retries is None else retries
        drops = 0
        attempt = 0
        while attempt <= retries:
            if attempt:
                self.retried += 1
            attempt += 1
            try:
                try:
                    self.port.write(line)
                    self.port.flush()
                except (serial.SerialException, OSError) as exc:
                    raise self.dropped(exc) from None
                ans = self._answer(expect, extension)
            except LinkDropped:
                drops += 1
                if not resend_on_drop or drops > self.reconnects:
                    raise
                attempt -= 1  # a drop is not a lost answer: the retry budget is for the line
                continue
            if ans is not None:
                return ans
        raise LinkError(f"{self.url}: no answer to {p.request_text(req).split(' ')[0]} after "
                        f"{retries + 1} attempts ({self.timeout:g} s each)")

    def _answer(self, expect: str, extension: bool = False) -> p.Ok | p.Err | None:
        """The answer to the request just sent, or None when it must be sent again."""
        deadline = time.monotonic() + self.timeout
        while True:
            ans = self.read_line(deadline)
            if ans is None:
                return None  # timeout: send again
            if isinstance(ans, (p.TelemetryLine, p.ProgramError, p.LightLine)):
                if self.on_line:
                    self.on_line(ans)
                continue
            if isinstance(ans, p.Err) and (ans.code == "CRC" or (ans.code == "REQUEST" and not extension)):
                return None  # our line arrived garbled: send again
            if isinstance(ans, p.Ok) and ans.what != expect:
                continue  # a late answer to an earlier attempt
            return ans

    def ok(self, req: p.Request, expect: str, resend_on_drop: bool = True) -> p.Ok:
        """`request`, refusing an ERR answer."""
        ans = self.request(req, expect, resend_on_drop=resend_on_drop)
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

    def info(self, retries: int | None = None) -> tuple[str, int | None, int]:
        """(state, stored program CRC-32 or None, uptime ms)."""
        ans = self.request(p.Info(), "INFO", retries=retries)
        if isinstance(ans, p.Err):
            raise UploadError(f"{self.url}: INFO refused: ERR {ans.code} {ans.detail}".rstrip())
        if len(ans.fields) != 3:
            raise LinkError(f"{self.url}: bad INFO answer {p.board_text(ans)!r}")
        state, crc, up = ans.fields
        return state, None if crc == "none" else int(crc, 16), int(up)

    def heap(self) -> tuple[int, int] | None:
        """(bytes in use, bytes free) of the board's heap after a collection (the `HEAP`
        extension), or None from a board without it."""
        ans = self.request(p.Heap(), "HEAP", extension=True)
        if isinstance(ans, p.Err):
            return None
        if len(ans.fields) != 2 or not all(f.isdigit() for f in ans.fields):
            raise LinkError(f"{self.url}: bad HEAP answer {p.board_text(ans)!r}")
        return int(ans.fields[0]), int(ans.fields[1])

    def upload(self, program: bytes) -> UploadResult:
        """HELLO, BEGIN, DATA..., COMMIT, then INFO to confirm the stored CRC.

        A port that drops on the way is reopened and the upload starts over from HELLO (at most
        `reconnects` times). A failure says what the board holds now, asked with INFO when it
        can be reached: its previous program, the new one (committed but not confirmed), or
        unknown.

        Raises:
            UploadError: the board refused (compile error with line:col, size) or did not
                confirm; the previously stored program is untouched unless the message says so.
            LinkError: the board stopped answering or the port could not be reopened.
        """
        t0 = time.monotonic()
        self.retried = 0
        crc = p.crc32(program)
        before: list[int | None] = []  # the stored program's CRC when the upload began
        drops = 0
        reopened0 = self.reopened
        while True:
            try:
                res = self._upload_once(program, crc, t0, before)
                return dataclasses.replace(res, reopened=self.reopened - reopened0)
            except LinkDropped:
                drops += 1
                if drops > self.reconnects:
                    raise LinkError(f"{self.url}: the port dropped {drops} times during the upload; "
                                    f"{self._holds(crc, before)}") from None
            except UploadError as exc:
                raise UploadError(f"{exc}; {self._holds(crc, before)}") from None
            except LinkError as exc:
                raise LinkError(f"{exc}; {self._holds(crc, before)}") from None

    def _holds(self, crc: int, before: list[int | None]) -> str:
        """What the board holds after a failed upload, asked with INFO if it answers."""
        def name(c: int | None) -> str:
            return "none" if c is None else f"{c:08X}"
        if not before:
            return "nothing was sent to the board"
        try:
            _, stored, _ = self.info(retries=1)
        except (LinkError, UploadError):
            return "the board could not be asked what it holds now"
        if stored == crc and (not before or before[0] != crc):
            return f"the board holds the new program (CRC {name(crc)}), committed but not confirmed"
        if before and stored == before[0]:
            return f"the board still holds its previous program (CRC {name(stored)})"
        return f"the board holds program CRC {name(stored)}"

    def _upload_once(self, program: bytes, crc: int, t0: float, before: list[int | None]) -> UploadResult:
        info = self.hello()
        if len(program) > info.max_program_bytes:
            raise UploadError(f"program of {len(program)} bytes exceeds the board's {info.max_program_bytes}")
        target = _TARGET.search(program[:2000])
        if target:  # the compiler's header names the board it bounded the arithmetic and timing for
            bits, tick = int(target.group(1)), int(target.group(2))
            if bits > info.int_bits or tick != info.tick_ms:
                raise UploadError(f"the program was compiled for {bits}-bit integers and {tick} ms ticks; the board "
                                  f"has {info.int_bits}-bit integers and {info.tick_ms} ms ticks (compile it again for "
                                  f"int_bits {info.int_bits}, tick_ms {info.tick_ms})")
        state, stored, _ = self.info()
        if not before:
            before.append(stored)
        if state == "running":
            self.ok(p.Stop(), "STOP")
        size = p.MAX_DATA  # shrinks while lines get damaged (shorter lines survive noise better), grows back
        for _round in range(self.retries + 1):
            self.ok(p.Begin(len(program), crc), "BEGIN", resend_on_drop=False)
            offset = 0
            restart = False
            good = 0
            failures = 0
            while offset < len(program):
                chunk = program[offset:offset + size]
                try:  # one attempt at a time: a damaged line is sent again shorter
                    ans = self.request(p.Data(offset, chunk), "DATA", retries=0, resend_on_drop=False)
                except LinkDropped:
                    raise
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
            ans = self.request(p.Commit(), "COMMIT", resend_on_drop=False)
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
