"""The board protocol's framing and messages: check values, round trips, corruption detection."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from firmware_cpl import protocol as p

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)


def test_crc_check_values():
    assert p.crc16(b"123456789") == 0x29B1  # CRC-16/CCITT-FALSE
    assert p.crc32(b"123456789") == 0xCBF43926


def test_frame_and_unframe():
    line = p.frame("PING")
    assert line == b"PING *%04X\n" % p.crc16(b"PING")
    assert p.unframe(line) == "PING"
    assert p.unframe(line[:-1] + b"\r\n") == "PING"  # a preceding CR is ignored
    with pytest.raises(p.CrcError):
        p.unframe(b"PING *0000\n")
    with pytest.raises(p.FrameError):
        p.unframe(b"PING\n")
    with pytest.raises(p.FrameError):
        p.unframe(line[:-1])  # no terminator
    with pytest.raises(p.FrameError):
        p.frame("X" * 600)


requests = st.one_of(
    st.sampled_from([p.Hello(), p.Commit(), p.Abort(), p.Run(), p.Stop(), p.Info(), p.Ping()]),
    st.builds(p.Begin, st.integers(0, 10 ** 7), st.integers(0, 2 ** 32 - 1)),
    st.builds(p.Data, st.integers(0, 10 ** 7), st.binary(max_size=p.MAX_DATA)),
    st.builds(p.Telemetry, st.one_of(st.none(), st.integers(1, 10 ** 5))),
    st.builds(p.Watchdog, st.sampled_from([0.0, 0.5, 1.0, 2.5, 30.0])),
)
board_lines = st.one_of(
    st.builds(p.Ok, st.sampled_from(["HELLO", "BEGIN", "DATA", "COMMIT", "INFO", "PONG", "RUN"]),
              st.lists(st.from_regex(r"[A-Za-z0-9_.:/-]{1,12}", fullmatch=True), max_size=6).map(tuple)),
    st.builds(p.Err, st.sampled_from(["CRC", "OFFSET", "COMPILE", "STATE"]),
              st.from_regex(r"[A-Za-z0-9:]{1,10}( [a-z]{1,8}){0,4}", fullmatch=True)),
    st.builds(p.TelemetryLine, st.integers(0, 10 ** 9), st.integers(0, 10 ** 9),
              st.tuples(*[st.integers(0, 255)] * 4), st.tuples(*[st.integers(0, 1)] * 4), st.integers(0, 1),
              st.sampled_from(p.MOTOR_WORDS), st.sampled_from(p.MOTOR_WORDS)),
    st.builds(p.ProgramError, st.integers(0, 10 ** 9), st.from_regex(r"[a-z]{1,10}( [a-z0-9:]{1,8}){0,5}",
                                                                      fullmatch=True)),
)


@given(requests)
def test_requests_round_trip(req):
    assert p.parse_request(p.unframe(p.format_request(req))) == req


@given(board_lines)
def test_board_lines_round_trip(line):
    assert p.parse_board(p.unframe(p.format_board(line))) == line


@given(requests, st.data())
def test_any_single_corrupted_byte_is_detected(req, data):
    line = bytearray(p.format_request(req))
    i = data.draw(st.integers(0, len(line) - 1))
    new = data.draw(st.integers(0, 255).filter(lambda b: b != line[i]))
    line[i] = new
    with pytest.raises(p.ProtocolError):
        p.unframe(bytes(line))


@pytest.mark.parametrize("text", ["BEGIN 12", "BEGIN x 00000000", "DATA 0 !!!", "TELEMETRY 0", "WATCHDOG x",
                                  "HELLO there", "FLY", "DATA 5 " + "A" * 300])
def test_malformed_requests_are_refused(text):
    with pytest.raises(p.ProtocolError):
        p.parse_request(text)


def test_hello_fields():
    ok = p.hello_answer("emu-1", "1.0", 32, 10, 65536)
    info = p.parse_hello(p.parse_board(p.unframe(p.format_board(ok))))  # type: ignore[arg-type]
    assert (info.protocol, info.board_id, info.int_bits, info.tick_ms, info.max_program_bytes) == (
        "gapbench.board/1", "emu-1", 32, 10, 65536)
