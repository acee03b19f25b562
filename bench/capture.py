"""Camera capture for trials: one thread grabs and timestamps frames, another writes them.

The grab thread does nothing but read a frame, take `time.monotonic()` and hand the frame to a
bounded queue, so a busy host delays the writing, never the timestamps. A camera that already
sends JPEG frames (an MJPEG stream over HTTP, as IP cameras, USB cameras behind a streamer and
the twin serve them; or a V4L2 device in MJPG mode) is recorded as it comes: the JPEG bytes are
appended to the video file without being decoded or encoded again. Other sources (a video file,
RTSP, a device that only gives raw frames) are decoded by OpenCV in the grab thread and
JPEG-encoded in the writer thread. Either way the video is a Motion-JPEG stream (`video.mjpeg`):
every frame is a whole JPEG, so a file cut short by a killed host is readable up to its last
frame, and OpenCV's FFmpeg backend reads it as any video.

A frame is dropped only when the writer has fallen a whole queue behind; every drop is counted.

Timestamps (frames.csv `t`): the host's monotonic clock when the frame was read. For V4L2
devices OpenCV's `CAP_PROP_POS_MSEC` is the driver's buffer timestamp on the same monotonic
clock; where it lies within a second before the read, it is used instead (it is when the frame
reached the driver, before any buffering). A camera's own stamps (MJPEG part headers `X-Frame`,
a frame counter, and `X-Timestamp`) are kept in `frames_source.csv` for diagnosis; they are on
the camera's clock and never replace the host's.
"""

from __future__ import annotations

import contextlib
import http.client
import math
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any
from urllib.parse import urlparse

import cv2
import numpy as np

from bench.errors import BenchError
from calibration.timing import LONG_GAP_PERIODS, window_gaps

VIDEO_NAME = "video.mjpeg"
SOURCE_STAMPS_NAME = "frames_source.csv"
QUEUE_FRAMES = 90  # about 3 s at 30 fps before a frame is dropped
JPEG_QUALITY = 95  # for sources that give decoded frames
BACKEND_STAMP_WINDOW_S = 1.0


class CaptureError(BenchError):
    """The camera cannot be opened or stopped giving frames."""


@dataclass
class Frame:
    data: bytes | np.ndarray  # JPEG bytes as the camera sent them, or a decoded BGR image
    t: float  # host monotonic time of the grab (or the driver's buffer time, see the module doc)
    source_seq: int | None = None
    source_t: float | None = None
    exposure_t: float | None = None  # the camera's stamp of the moment the frame shows (X-Exposure), if it sends one


def _stamp(text: str | None) -> float | None:
    """A part header's time stamp (s), None when absent or not a finite number."""
    try:
        v = float(text) if text is not None else None
    except ValueError:
        return None
    return v if v is not None and math.isfinite(v) else None


class MjpegHttpSource:
    """A `multipart/x-mixed-replace` JPEG stream over HTTP, read part by part without decoding."""

    def __init__(self, url: str, timeout_s: float = 5.0):
        u = urlparse(url)
        self.url = url
        conn_cls = http.client.HTTPSConnection if u.scheme == "https" else http.client.HTTPConnection
        self.conn = conn_cls(u.hostname or "localhost", u.port, timeout=timeout_s)
        path = (u.path or "/") + (f"?{u.query}" if u.query else "")
        try:
            self.conn.request("GET", path)
            self.resp = self.conn.getresponse()
        except (OSError, http.client.HTTPException) as exc:
            raise CaptureError(f"camera {url}: cannot connect: {exc}") from None
        ctype = self.resp.getheader("Content-Type", "")
        if self.resp.status != 200 or "multipart" not in ctype or "boundary=" not in ctype:
            self.conn.close()
            raise CaptureError(f"camera {url}: not an MJPEG stream (HTTP {self.resp.status}, {ctype or 'no type'})")
        boundary = ctype.split("boundary=", 1)[1].split(";")[0].strip().strip('"')
        self.boundary = b"--" + boundary.removeprefix("--").encode()
        self.nominal_fps: float | None = None

    def read(self) -> Frame | None:
        fp = self.resp
        while True:  # up to the next boundary
            line = fp.readline(1024)
            if not line:
                return None
            if line.strip() == self.boundary:
                break
        headers: dict[str, str] = {}
        while True:
            line = fp.readline(1024)
            if not line:
                return None
            if not line.strip():
                break
            k, _, v = line.decode("latin-1").partition(":")
            headers[k.strip().lower()] = v.strip()
        n = headers.get("content-length")
        if n is not None and n.isdigit():
            data = fp.read(int(n))
            if len(data) < int(n):
                return None
        else:  # no length: the part runs to the end of the JPEG (EOI marker)
            buf = bytearray()
            while not buf.endswith(b"\xff\xd9"):
                chunk = fp.readline(65536)
                if not chunk:
                    return None
                buf += chunk
                if buf.endswith(b"\xff\xd9\r\n"):
                    del buf[-2:]
            data = bytes(buf)
        t = time.monotonic()
        seq = headers.get("x-frame")
        st, ex = _stamp(headers.get("x-timestamp")), _stamp(headers.get("x-exposure"))
        return Frame(data, t, int(seq) if seq is not None and seq.isdigit() else None, st, ex)

    def interrupt(self) -> None:
        """Wake a read blocked on the socket (from another thread)."""
        with contextlib.suppress(OSError):
            if self.conn.sock is not None:
                self.conn.sock.shutdown(2)

    def close(self) -> None:
        self.interrupt()
        self.conn.close()


class OpenCvSource:
    """Any source OpenCV opens (device index, file, RTSP...). V4L2 devices are asked for MJPG and
    undecoded buffers, which are then recorded as they come."""

    def __init__(self, source: int | str):
        self.cap = cv2.VideoCapture(source)
        if not self.cap.isOpened():
            raise CaptureError(f"camera {source}: OpenCV cannot open it")
        self.cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)  # the newest frame, where the backend honours it
        self.v4l2 = self.cap.getBackendName() == "V4L2"
        self.raw = False
        if self.v4l2:
            self.cap.set(cv2.CAP_PROP_FOURCC, cv2.VideoWriter_fourcc(*"MJPG"))  # type: ignore[attr-defined]
            self.raw = bool(self.cap.set(cv2.CAP_PROP_CONVERT_RGB, 0))
        fps = self.cap.get(cv2.CAP_PROP_FPS)
        self.nominal_fps: float | None = float(fps) if isinstance(fps, float) and 1 <= fps <= 1000 else None

    def read(self) -> Frame | None:
        ok, img = self.cap.read()
        t = time.monotonic()
        if not ok or img is None:
            return None
        if self.v4l2:
            bt = self.cap.get(cv2.CAP_PROP_POS_MSEC) / 1000.0
            if 0 <= t - bt <= BACKEND_STAMP_WINDOW_S:
                t = bt
        if self.raw and img.ndim <= 2 and img.size > 4 and img.reshape(-1)[0] == 0xFF and img.reshape(-1)[1] == 0xD8:
            return Frame(img.reshape(-1).tobytes(), t)
        if img.ndim == 2 or (img.ndim == 3 and img.shape[2] == 1):
            img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
        return Frame(img, t)

    def interrupt(self) -> None:
        """Nothing to do: a camera read returns within a frame period."""

    def close(self) -> None:
        self.cap.release()


class FrameQueue:
    """Frames grabbed on their own thread (the timestamp taken at the read, as a trial takes it)
    and handed to one consumer through a bounded queue: a busy consumer delays the processing,
    never the timestamps. A frame that finds the queue full is dropped and counted. Grabbing
    ends at `stop`, after `seconds` (if given) or when the camera gives no more; `get()` then
    returns None."""

    def __init__(self, source: Any, *, name: str, stop: threading.Event | None = None,
                 seconds: float | None = None, maxsize: int = 300):
        self.q: queue.Queue[Frame | None] = queue.Queue(maxsize=maxsize)
        self.stop = stop or threading.Event()
        self.dropped = 0
        self.thread = threading.Thread(target=self._run, args=(source, seconds), daemon=True, name=name)
        self.thread.start()

    def _run(self, source: Any, seconds: float | None) -> None:
        end = math.inf if seconds is None else time.monotonic() + seconds
        while not self.stop.is_set() and time.monotonic() < end:
            fr = source.read()
            if fr is None:
                break
            try:
                self.q.put_nowait(fr)
            except queue.Full:
                self.dropped += 1
        self.q.put(None)

    def get(self) -> Frame | None:
        return self.q.get()

    def close(self, timeout_s: float = 5.0) -> None:
        self.stop.set()
        self.thread.join(timeout=timeout_s)


def open_source(text: str, timeout_s: float = 5.0) -> MjpegHttpSource | OpenCvSource:
    """A camera: a device index, an MJPEG URL over HTTP, or anything OpenCV opens."""
    if text.isdigit():
        return OpenCvSource(int(text))
    if urlparse(text).scheme in ("http", "https"):
        try:
            return MjpegHttpSource(text, timeout_s)
        except CaptureError as exc:
            if "not an MJPEG stream" not in str(exc):
                raise
    return OpenCvSource(text)


@dataclass
class CaptureStats:
    grabbed: int = 0
    written: int = 0
    dropped: int = 0
    grab_t: list[float] = field(default_factory=list)  # every grabbed frame's time, dropped ones too
    source_seq: list[int] = field(default_factory=list)
    size_px: tuple[int, int] | None = None

    def figures(self, nominal_fps: float | None, window: tuple[float, float] | None = None) -> dict[str, Any]:
        """recording.json's `trial.timing.camera`: over the frames grabbed inside `window` (host
        times: while the programs ran) when given, else over all. With a window, `max_gap_s`,
        `intervals` and `long_gaps` count its edges too (`calibration.timing.window_gaps`)."""
        t_all = np.asarray(self.grab_t, float)
        inside = np.ones(len(t_all), bool) if window is None else (t_all >= window[0]) & (t_all <= window[1])
        t = t_all[inside]
        seqs = np.asarray(self.source_seq, float)
        if len(seqs) == len(t_all):
            seqs = seqs[inside]
        d = np.diff(t) if len(t) > 1 else np.zeros(0)
        # the gaps over the window include its edges: a camera that stalls for the rest of the run
        # (or a host frozen through it) leaves no long interval between the frames inside it
        gaps = window_gaps(t_all, window) if window is not None else d
        fps = (len(t) - 1) / (t[-1] - t[0]) if len(t) > 1 and t[-1] > t[0] else 0.0
        served = None
        nominal_from = "lab" if nominal_fps else None
        if len(seqs) > 1 and len(seqs) == len(t):
            span = int(seqs[-1] - seqs[0])
            served = span + 1
            if not nominal_fps and t[-1] > t[0] and span > 0:
                nominal_fps, nominal_from = span / (t[-1] - t[0]), "camera frame counter"
        if not nominal_fps and len(d):
            nominal_fps, nominal_from = 1.0 / float(np.median(d)), "median grab interval"
        written_fps = fps * self.written / self.grabbed if self.grabbed else 0.0

        def r(v: float) -> float:
            return round(float(v), 6)

        return {
            "nominal_fps": r(nominal_fps) if nominal_fps else None,
            "nominal_from": nominal_from,
            "fps": r(written_fps),
            "grabbed": self.grabbed,
            "written": self.written,
            "dropped": self.dropped,
            "served": served,
            "missed": None if served is None else max(0, served - len(t)),
            "window_s": None if window is None else [r(window[0]), r(window[1])],
            "grab_interval_s": {
                "median": r(np.median(d)) if len(d) else None,
                "p95": r(np.percentile(d, 95)) if len(d) else None,
                "max": r(d.max()) if len(d) else None,
            },
            "max_gap_s": r(gaps.max()) if len(gaps) else None,
            "intervals": len(gaps),
            "long_gaps": int((gaps > LONG_GAP_PERIODS / nominal_fps).sum()) if nominal_fps and len(gaps) else 0,
            "size_px": list(self.size_px) if self.size_px else None,
        }


class CameraRecorder:
    """Grab frames on one thread, write them on another, until `stop()`.

    Args:
        source: an opened camera (`open_source`).
        video: the Motion-JPEG file to write.
        on_frame: called by the writer with (frame number, t) after the frame is in the file.
        on_source_stamp: called with (frame number, camera seq, camera t) when the camera stamps it.
        on_error: called with a message when the camera stops giving frames or fails.
    """

    def __init__(
        self,
        source: MjpegHttpSource | OpenCvSource,
        video: Path,
        on_frame: Callable[[int, float], None],
        on_error: Callable[[str], None],
        on_source_stamp: Callable[[int, int | None, float | None], None] | None = None,
        queue_frames: int = QUEUE_FRAMES,
        name: str = "camera",
    ):
        self.source, self.video, self.name = source, video, name
        self.on_frame, self.on_error, self.on_source_stamp = on_frame, on_error, on_source_stamp
        self.q: queue.Queue[Frame | None] = queue.Queue(maxsize=queue_frames)
        self.stats = CaptureStats()
        self.first = threading.Event()
        self._stop = threading.Event()
        self._fh: IO[bytes] = video.open("wb", buffering=0)
        self._grab = threading.Thread(target=self._grab_loop, daemon=True, name=f"{name}-grab")
        self._write = threading.Thread(target=self._write_loop, daemon=True, name=f"{name}-write")

    def start(self) -> None:
        self._grab.start()
        self._write.start()

    def _grab_loop(self) -> None:
        try:
            while not self._stop.is_set():
                f = self.source.read()
                if f is None:
                    if not self._stop.is_set():
                        self.on_error(f"{self.name}: no more frames after {self.stats.grabbed}")
                    break
                self.stats.grabbed += 1
                self.stats.grab_t.append(f.t)
                if f.source_seq is not None:
                    self.stats.source_seq.append(f.source_seq)
                try:
                    self.q.put_nowait(f)
                except queue.Full:
                    self.stats.dropped += 1
        except Exception as exc:  # noqa: BLE001 - reported in the recording and the CLI
            if not self._stop.is_set():
                self.on_error(f"{self.name}: {exc}")
        finally:
            self.first.set()
            with contextlib.suppress(queue.Full):
                self.q.put(None, timeout=5)

    def _write_loop(self) -> None:
        try:
            while True:
                f = self.q.get()
                if f is None:
                    break
                if isinstance(f.data, bytes):
                    data = f.data
                    if self.stats.size_px is None:  # the one frame decoded: it must be an image
                        img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE)
                        if img is None:
                            raise CaptureError("the camera sent a frame that is not a JPEG image")
                        self.stats.size_px = (img.shape[1], img.shape[0])
                else:
                    ok, buf = cv2.imencode(".jpg", f.data, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
                    if not ok:
                        raise CaptureError("OpenCV cannot encode the frame as JPEG")
                    data = buf.tobytes()
                    self.stats.size_px = (f.data.shape[1], f.data.shape[0])
                self._fh.write(data)
                k = self.stats.written
                self.stats.written += 1
                self.on_frame(k, f.t)
                if self.on_source_stamp is not None and (f.source_seq is not None or f.source_t is not None):
                    self.on_source_stamp(k, f.source_seq, f.source_t)
                self.first.set()
        except Exception as exc:  # noqa: BLE001
            self.on_error(f"{self.name}: {exc}")
            self._stop.set()
            while self.q.get() is not None:  # let the grabber finish
                pass
        finally:
            self._fh.close()

    def stop(self, timeout_s: float = 5.0) -> None:
        """Stop grabbing, write what is queued, close the file."""
        self._stop.set()
        self.source.interrupt()
        self._grab.join(timeout_s)
        self._write.join(timeout_s)
        self.source.close()
