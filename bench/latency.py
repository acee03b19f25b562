"""Camera latency from a blinking light: the board says when its light changed, the camera shows when.

The robot's board runs a program that switches one light on and off with irregular pauses (so
that the changes fall at every phase of the camera's frame period), and reports each change
with its board time (`LIGHTS ON`, an extension: docs/board.md). Pings place the board's clock
on the host's (`calibration.clock`). The camera's frames are timestamped as a trial records
them. The lamp is found in the picture as the spot whose brightness varies most, and each frame
is read as lit or dark.

For a latency L, a frame grabbed at host time t shows the world at t - L. A change at host time
e is therefore seen first by a frame grabbed at t_k with t_{k-1} - L < e <= t_k - L, so each
change bounds L to [t_{k-1} - e, t_k - e). The estimate is the middle of the latencies that
the most changes agree on, and its interval comes from a bootstrap over the changes. The spread
is what is left of the changes' delays once the frame period's own spread (uniform phases)
is taken out.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from bench.errors import BenchError

# on/off pauses in board ticks (10 ms): distinct, and no common period with common frame rates
BLINK_TICKS = (23, 31, 17, 29, 37, 19, 41, 27, 13, 33, 43, 21)
LOCATE_FRAMES = 60  # frames kept whole to find the lamp in
PING_S = 0.2
MIN_CHANGES = 12


class LatencyError(BenchError):
    """The light could not be found or does not follow the board."""


def blink_program(light: int = 1) -> str:
    """CPL that switches `light` on and off forever with the pauses of BLINK_TICKS (motors stopped)."""
    steps = []
    for k, ticks in enumerate(BLINK_TICKS):
        steps.append(f"   (send light{light} {'on' if k % 2 == 0 else 'off'})")
        steps.append(f"   (send main {ticks})")
    return "\n".join([
        "; gapbench camera latency: a light blinking with irregular pauses",
        "(team latency",
        " (config {latency.cfg} (fact (int (MUL 1))))",
        " (cp main () (env (local (int (k 0))))",
        "  (send motor1 stop) (send motor2 stop)",
        "  (while true",
        *steps,
        "  )))",
    ]) + "\n"


@dataclass
class Frames:
    t: np.ndarray  # host grab times (s)
    level: np.ndarray  # the lamp's brightness
    roi: tuple[int, int, int, int]  # x, y, w, h (px) where the lamp was found
    contrast: float  # grey levels between lit and dark
    exposure_latency: list[float]  # grab minus the camera's own exposure stamp, where it sends one


def locate_lamp(grey: list[np.ndarray], min_std: float = 12.0) -> tuple[np.ndarray, tuple[int, int, int, int]]:
    """The pixels of the spot whose brightness varies most over the frames (a mask and its box)."""
    stack = np.stack([g.astype(np.float32) for g in grey])
    sd = cv2.GaussianBlur(stack.std(axis=0), (0, 0), 1.0)
    peak = float(sd.max())
    if peak < min_std:
        raise LatencyError(f"no blinking light in view (the most varying spot changes by {peak:.1f} grey levels "
                           f"only): is the robot's light in the camera's picture?")
    y, x = np.unravel_index(int(np.argmax(sd)), sd.shape)
    mask = (sd > peak / 2).astype(np.uint8)
    n, labels = cv2.connectedComponents(mask)
    blob = labels == labels[y, x]
    ys, xs = np.nonzero(blob)
    return blob, (int(xs.min()), int(ys.min()), int(xs.max() - xs.min() + 1), int(ys.max() - ys.min() + 1))


def two_levels(v: np.ndarray) -> tuple[float, float, float]:
    """Dark level, lit level and the threshold between them (two-means)."""
    thr = float(np.mean(v))
    for _ in range(50):
        lo, hi = v[v <= thr], v[v > thr]
        if len(lo) == 0 or len(hi) == 0:
            break
        new = (float(lo.mean()) + float(hi.mean())) / 2
        if abs(new - thr) < 1e-6:
            break
        thr = new
    lo, hi = v[v <= thr], v[v > thr]
    return float(lo.mean()) if len(lo) else thr, float(hi.mean()) if len(hi) else thr, thr


def estimate(frame_t: np.ndarray, lit: np.ndarray, change_t: np.ndarray, change_on: np.ndarray,
             rng: np.random.Generator | None = None, max_s: float = 1.0) -> dict[str, Any]:
    """The latency from frames (grab times, lit or not) and the light's changes (host times, on
    after the change), as the module doc says."""
    lo, hi, delays = [], [], []
    for e, on in zip(change_t, change_on):
        k = int(np.searchsorted(frame_t, e, side="right"))
        # the first frame after e showing the new state, within max_s
        while k < len(frame_t) and frame_t[k] - e <= max_s and bool(lit[k]) != bool(on):
            k += 1
        if k >= len(frame_t) or k == 0 or frame_t[k] - e > max_s:
            continue
        if bool(lit[k - 1]) == bool(on):  # the new state shown before the change: not a clean change
            continue
        lo.append(frame_t[k - 1] - e)
        hi.append(frame_t[k] - e)
        delays.append(frame_t[k] - e)
    if len(lo) < MIN_CHANGES:
        raise LatencyError(f"only {len(lo)} light changes were seen by the camera (needs {MIN_CHANGES}): "
                           f"run longer, or check that the lamp is in view and not flickering")
    a, b = np.array(lo), np.array(hi)

    def deepest(idx: np.ndarray) -> float:
        ev = sorted([(float(x), 1) for x in a[idx]] + [(float(x), -1) for x in b[idx]], key=lambda p: (p[0], p[1]))
        depth = best = 0
        start = end = 0.0
        for k, (x, d) in enumerate(ev):
            depth += d
            if d == 1 and depth > best:
                best, start = depth, x
                end = ev[k + 1][0] if k + 1 < len(ev) else x
        return (start + end) / 2

    est = deepest(np.arange(len(a)))
    rng = rng or np.random.default_rng(0)
    boot = [deepest(rng.integers(0, len(a), len(a))) for _ in range(200)]
    widths = b - a
    d = np.array(delays)
    # delay = L + phase, the phase uniform over the frame interval: its variance is width^2 / 12
    spread = math.sqrt(max(0.0, float(np.var(d - widths / 2)) - float(np.mean(widths ** 2)) / 12))
    agree = int(np.sum((a <= est) & (est < b)))
    return {
        "latency_s": round(est, 5),
        "latency_sd_s": round(spread, 5),
        "ci95_s": [round(float(np.percentile(boot, 2.5)), 5), round(float(np.percentile(boot, 97.5)), 5)],
        "changes": len(a),
        "changes_agreeing": agree,
        "frame_period_s": round(float(np.median(np.diff(frame_t))), 5),
    }


def record_frames(source: Any, stop: threading.Event, out: dict[str, Any]) -> None:
    """Grab frames (timestamps at the read) until `stop`; a second thread decodes them. The lamp
    is located on the first LOCATE_FRAMES frames and only its brightness kept after that. A
    failure is left in out["error"] for the caller."""
    try:
        _record(source, stop, out)
    except LatencyError as exc:
        out["error"] = exc
        stop.set()


def _record(source: Any, stop: threading.Event, out: dict[str, Any]) -> None:
    from bench.capture import FrameQueue

    frames = FrameQueue(source, name="latency-grab", stop=stop)
    kept: list[tuple[float, np.ndarray]] = []  # whole frames, until the lamp is found in them
    times: list[float] = []
    levels: list[float] = []
    exposure: list[float] = []
    mask = None

    def locate() -> np.ndarray:
        found, box = locate_lamp([g for _, g in kept])
        out["roi"] = box
        times.extend(t for t, _ in kept)
        levels.extend(float(g[found].mean()) for _, g in kept)
        kept.clear()
        return found

    while True:
        fr = frames.get()
        if fr is None:
            break
        data = fr.data
        img = (cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE) if isinstance(data, bytes)
               else cv2.cvtColor(data, cv2.COLOR_BGR2GRAY))
        if img is None:
            continue
        if fr.exposure_t is not None:
            exposure.append(fr.t - fr.exposure_t)
        if mask is None:
            kept.append((fr.t, img))
            if len(kept) >= LOCATE_FRAMES:
                mask = locate()
            continue
        times.append(fr.t)
        levels.append(float(img[mask].mean()))
    frames.close(timeout_s=2.0)
    if mask is None and kept:
        mask = locate()
    out["dropped"] = frames.dropped
    out["t"], out["level"], out["exposure_latency"] = times, levels, exposure


def measure(camera: str, port: str, *, seconds: float = 20.0, light: int = 1,
            say: Any = print) -> tuple[dict[str, Any], dict[str, Any]]:
    """Upload the blink program to the board on `port`, record the camera for `seconds` while it
    runs, and estimate the latency (see the module doc). Returns the figures and the series
    behind them (for `plot`)."""
    from bench.capture import open_source
    from calibration.clock import fit_clock
    from firmware_cpl import protocol as p
    from firmware_cpl.host import BoardLink

    changes: list[tuple[int, str]] = []

    def on_line(line: object) -> None:
        if isinstance(line, p.LightLine):
            changes.append((line.board_ms, line.lights))

    pings: list[tuple[float, int, float]] = []

    def ping(link: BoardLink) -> None:
        sent = time.monotonic()
        ans = link.request(p.Ping(), "PONG")
        got = time.monotonic()
        if isinstance(ans, p.Ok) and ans.fields and ans.fields[0].isdigit():
            pings.append((sent, int(ans.fields[0]), got))

    src = open_source(camera)
    stop = threading.Event()
    got: dict[str, Any] = {}
    try:
        with BoardLink(port, timeout=1.0, on_line=on_line) as link:
            info = link.hello()
            ans = link.request(p.Lights(True), "LIGHTS", extension=True)
            if isinstance(ans, p.Err):
                raise LatencyError(f"{port}: the board ({info.board_id} {info.fw_version}) does not report its "
                                   f"lights (LIGHTS: ERR {ans.code}); install the current firmware "
                                   "(gapbench firmware install)")
            res = link.upload(blink_program(light).encode())
            say(f"{port}: blink program uploaded ({res.nbytes} bytes, CRC-32 {res.crc32:08X}); recording {seconds:g} s")
            for _ in range(12):
                ping(link)
            cam = threading.Thread(target=record_frames, args=(src, stop, got), daemon=True, name="latency-camera")
            cam.start()
            try:
                link.ok(p.Run(), "RUN")
                end = time.monotonic() + seconds
                next_ping = time.monotonic() + PING_S
                while time.monotonic() < end and "error" not in got:
                    line = link.read_line(min(next_ping, end))
                    if line is not None:
                        on_line(line)
                    if time.monotonic() >= next_ping:
                        ping(link)
                        next_ping = time.monotonic() + PING_S
            finally:
                stop.set()
                link.request(p.Stop(), "STOP", retries=3)
                link.request(p.Lights(False), "LIGHTS", extension=True, retries=3)
                for _ in range(12):
                    ping(link)
                src.interrupt()
                cam.join(timeout=10.0)
    finally:
        src.close()

    if "error" in got:
        raise got["error"]
    if "t" not in got or len(got["t"]) < LOCATE_FRAMES // 2:
        raise LatencyError(f"camera {camera}: too few frames ({len(got.get('t', []))}) in {seconds:g} s")
    pa = np.array(pings, float)
    clock = fit_clock(pa[:, 0], pa[:, 1], pa[:, 2])
    if clock is None:
        raise LatencyError(f"{port}: no clock pings answered")
    states = [(ms, lights[light - 1] == "1") for ms, lights in changes]
    edges = [(ms, on) for (ms, on), prev in zip(states[1:], states[:-1]) if on != prev[1]]
    if len(edges) < MIN_CHANGES:
        raise LatencyError(f"{port}: the board reported {len(edges)} changes of light{light} in {seconds:g} s "
                           f"(needs {MIN_CHANGES})")
    t = np.array(got["t"])
    level = np.array(got["level"])
    order = np.argsort(t)
    t, level = t[order], level[order]
    dark, bright, thr = two_levels(level)
    if bright - dark < 10:
        raise LatencyError(f"camera {camera}: the lamp's lit and dark levels differ by {bright - dark:.1f} only")
    change_t = clock.to_host(np.array([ms for ms, _ in edges], float))
    result = estimate(t, level > thr, change_t, np.array([on for _, on in edges]))
    result.update({
        "frames": len(t),
        "frames_dropped": got.get("dropped", 0),
        "lamp_roi_px": list(got.get("roi", ())),
        "lamp_levels": [round(dark, 1), round(bright, 1)],
        "clock_sd_s": round(clock.sd_s, 6),
        "light": light,
    })
    if got["exposure_latency"]:  # the camera stamps its exposures (the twin does): a cross-check
        result["camera_stamped_latency_s"] = round(float(np.median(got["exposure_latency"])), 5)
    series = {"t": t, "level": level, "threshold": thr, "change_t": change_t,
              "change_on": np.array([on for _, on in edges])}
    return result, series


def plot(series: dict[str, Any], result: dict[str, Any], path: Any, span_s: float = 3.0) -> None:
    """The lamp's brightness frame by frame over `span_s` seconds, the board's light state as it
    reported it, and that state shifted by the measured latency (what the camera should show)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t, level = series["t"], series["level"]
    t0 = float(t[0]) + 1.0
    sel = (t >= t0) & (t <= t0 + span_s)
    ct, con = series["change_t"], series["change_on"]
    lo, hi = float(level.min()), float(level.max())

    def steps(shift: float) -> tuple[np.ndarray, np.ndarray]:
        before = np.flatnonzero(ct + shift < t0)
        xs, ys = [t0], [hi if len(before) and con[before[-1]] else lo]
        for e, on in zip(ct, con):
            x = float(e) + shift
            if t0 <= x <= t0 + span_s:
                xs += [x, x]
                ys += [ys[-1], hi if on else lo]
        xs.append(t0 + span_s)
        ys.append(ys[-1])
        return np.array(xs) - t0, np.array(ys)

    fig, ax = plt.subplots(figsize=(8, 3.2), dpi=100)
    ax.plot(t[sel] - t0, level[sel], "o", ms=3, color="k", label="lamp brightness, per frame (grab time)")
    x, y = steps(0.0)
    ax.plot(x, y, color="tab:orange", lw=1, label="light as the board reported it")
    x, y = steps(result["latency_s"])
    ax.plot(x, y, color="tab:blue", lw=1.5, ls="--",
            label=f"shifted by the latency, {1000 * result['latency_s']:.0f} ms")
    ax.axhline(series["threshold"], color="grey", lw=0.5)
    ax.set_xlabel("s")
    ax.set_ylabel("grey level")
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
