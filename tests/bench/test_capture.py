"""Camera capture (bench.capture): MJPEG frames recorded as sent, timestamps at the grab, drops counted.

Truth: a small multipart HTTP server written here (not the twin's) serves JPEG frames made with
OpenCV, numbered in their pixels; the recorded file is compared byte for byte with what was
served, and OpenCV's own decoder reads it back.
"""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import pytest

from bench.capture import CameraRecorder, CaptureError, MjpegHttpSource, open_source


def numbered_jpegs(n: int) -> list[bytes]:
    out = []
    for i in range(n):
        img = np.full((48, 64, 3), 4 * i, np.uint8)
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 100])
        assert ok
        out.append(buf.tobytes())
    return out


class StreamServer:
    """Serves `frames` as multipart/x-mixed-replace at `fps` to one client, then closes."""

    def __init__(self, frames: list[bytes], fps: float = 100.0, lengths: bool = True, ctype: str = "image/jpeg"):
        self.frames, self.fps, self.lengths, self.ctype = frames, fps, lengths, ctype
        self.sock = socket.create_server(("127.0.0.1", 0))
        self.url = f"http://127.0.0.1:{self.sock.getsockname()[1]}/video"
        self.sent_t: list[float] = []
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self) -> None:
        conn, _ = self.sock.accept()
        with conn:
            conn.recv(4096)
            conn.sendall(b"HTTP/1.0 200 OK\r\nContent-Type: multipart/x-mixed-replace; boundary=xyz\r\n\r\n")
            for i, jpeg in enumerate(self.frames):
                head = f"--xyz\r\nContent-Type: {self.ctype}\r\nX-Frame: {i + 1}\r\n"
                if self.lengths:
                    head += f"Content-Length: {len(jpeg)}\r\n"
                self.sent_t.append(time.monotonic())
                conn.sendall(head.encode() + b"\r\n" + jpeg + b"\r\n")
                time.sleep(1.0 / self.fps)
        self.sock.close()


def frame_levels(video: Path) -> list[int]:
    """The median grey level of every frame OpenCV reads back from a video."""
    cap = cv2.VideoCapture(str(video))
    levels = []
    while True:
        ok, img = cap.read()
        if not ok:
            return levels
        levels.append(int(np.median(img)))


@pytest.fixture
def served() -> Iterator[list[bytes]]:
    yield numbered_jpegs(40)


def record(url: str, tmp: Path, queue_frames: int = 90, slow_s: float = 0.0) -> tuple[CameraRecorder, list, list]:
    rows: list[tuple[int, float]] = []
    errors: list[str] = []

    def on_frame(k: int, t: float) -> None:
        rows.append((k, t))
        time.sleep(slow_s)

    rec = CameraRecorder(open_source(url), tmp / "video.mjpeg", on_frame, errors.append, queue_frames=queue_frames)
    rec.start()
    rec.first.wait(5)
    deadline = time.monotonic() + 10
    while rec._grab.is_alive() and time.monotonic() < deadline:
        time.sleep(0.02)
    rec.stop()
    return rec, rows, errors


def test_mjpeg_frames_are_recorded_byte_for_byte(tmp_path: Path, served: list[bytes]) -> None:
    srv = StreamServer(served)
    rec, rows, errors = record(srv.url, tmp_path)
    assert (tmp_path / "video.mjpeg").read_bytes() == b"".join(served)  # not decoded, not re-encoded
    assert [k for k, _ in rows] == list(range(len(served)))
    assert rec.stats.dropped == 0 and rec.stats.grabbed == len(served)
    assert rec.stats.source_seq == list(range(1, len(served) + 1))
    assert errors == [f"camera: no more frames after {len(served)}"]  # the server closed the stream
    # grab times follow the server's send times, each after its own
    t = np.array([t for _, t in rows])
    sent = np.array(srv.sent_t)
    assert (t >= sent).all() and np.median(t - sent) < 0.05
    assert frame_levels(tmp_path / "video.mjpeg") == [4 * i for i in range(len(served))]


def test_parts_without_a_length_are_read_to_the_end_of_the_jpeg(tmp_path: Path, served: list[bytes]) -> None:
    srv = StreamServer(served, lengths=False)
    rec, rows, _ = record(srv.url, tmp_path)
    assert (tmp_path / "video.mjpeg").read_bytes() == b"".join(served)
    assert len(rows) == len(served)


def test_a_writer_that_cannot_keep_up_drops_frames_and_counts_every_one(tmp_path: Path, served: list[bytes]) -> None:
    srv = StreamServer(served, fps=200.0)
    rec, rows, _ = record(srv.url, tmp_path, queue_frames=2, slow_s=0.03)
    assert rec.stats.dropped > 0
    assert rec.stats.grabbed == len(served) == rec.stats.written + rec.stats.dropped
    assert len(rows) == rec.stats.written
    figures = rec.stats.figures(200.0)
    assert figures["dropped"] == rec.stats.dropped and figures["served"] == len(served)


def test_a_part_that_is_not_an_image_stops_the_recording_with_a_message(tmp_path: Path) -> None:
    srv = StreamServer([b"\xff\xd8 not really a jpeg \xff\xd9"] * 3)
    _, rows, errors = record(srv.url, tmp_path)
    assert rows == []
    assert any("not a JPEG image" in e for e in errors)


def test_a_url_that_is_no_stream_is_a_one_line_error(tmp_path: Path) -> None:
    sock = socket.create_server(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    sock.close()
    with pytest.raises(CaptureError, match="cannot connect"):
        MjpegHttpSource(f"http://127.0.0.1:{port}/x", timeout_s=1.0)
    with pytest.raises(CaptureError, match="OpenCV cannot open it"):
        open_source(str(tmp_path / "missing.avi"))


def test_a_video_file_is_decoded_and_written_as_jpeg(tmp_path: Path) -> None:
    src = tmp_path / "src.avi"
    w = cv2.VideoWriter(str(src), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (64, 48))  # type: ignore[attr-defined]
    for i in range(12):
        w.write(np.full((48, 64, 3), 20 * i, np.uint8))
    w.release()
    out = tmp_path / "o"
    out.mkdir()
    rec, rows, errors = record(str(src), out)
    assert len(rows) == 12 and rec.stats.size_px == (64, 48)
    assert frame_levels(out / "video.mjpeg") == pytest.approx([20 * i for i in range(12)], abs=3)


def test_the_twins_frame_counter_survives_jpeg() -> None:
    """The counter the twin draws (`twin up --stamp-frames`) is read back from a JPEG-compressed,
    noisy frame: what the trial_load benchmark uses to tell which frame a decoder got."""
    from bench.twin.camera import draw_counter, read_counter

    rng = np.random.default_rng(0)
    for n in (1, 2, 1799, 123456, 2**24 - 1):
        img = np.clip(rng.normal(128, 40, (72, 320, 3)), 0, 255).astype(np.uint8)
        draw_counter(img, n)
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 90])
        assert ok
        assert read_counter(cv2.imdecode(buf, cv2.IMREAD_COLOR)) == n
