"""A board's clock on the host's: offset and drift estimated from PING round trips.

Each `PING` gives three numbers: the host time the request was sent, the board time in the
answer (`OK PONG <board-ms>`) and the host time the answer was read. The board read its clock
somewhere between the two host times, so every ping bounds the offset (host time at a board
time) from both sides; telemetry lines bound it from above too, since a line arrives after it
is sampled. A busy host delays the reading of answers, which widens a ping's bounds but never
moves them to the wrong side: the estimate keeps the tightest bounds (a minimum-round-trip
filter) and is the middle of what they leave.

Drift (a board crystal off by some ppm) is fitted from the shortest round trip in each of
several stretches of the trial when the pings span long enough to see it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

MIN_DRIFT_SPAN_S = 20.0  # shorter spans fit the offset only
DRIFT_WINDOWS = 6
MAX_DRIFT_PPM = 1000.0  # a clock off by more is not a crystal: the drift is not fitted
BOARD_TICK_S = 0.001  # board times are whole milliseconds, truncated


@dataclass(frozen=True, kw_only=True)
class BoardClock:
    """host time (s) = offset_s + board_s + drift_ppm * 1e-6 * (board_s - ref_board_s).

    Attributes:
        offset_s: host time minus board time at `ref_board_s` (s).
        drift_ppm: how much faster the host clock runs than the board's (parts per million).
        ref_board_s: the board time the offset refers to (s).
        sd_s: standard uncertainty of a placed time (s).
        pings: round trips used.
        rtt_min_s: the shortest round trip (s).
        rtt_median_s: the median round trip (s).
        method: how it was estimated: `pings` or `arrivals` (lower envelope of telemetry
            arrival minus board time, when a recording has no pings).
    """

    offset_s: float
    drift_ppm: float = 0.0
    ref_board_s: float = 0.0
    sd_s: float = math.nan
    pings: int = 0
    rtt_min_s: float = math.nan
    rtt_median_s: float = math.nan
    method: str = "pings"

    def to_host(self, board_ms: np.ndarray | float) -> np.ndarray:
        b = np.asarray(board_ms, dtype=float) / 1000.0
        return self.offset_s + b + self.drift_ppm * 1e-6 * (b - self.ref_board_s)

    def to_json(self) -> dict[str, Any]:
        def num(v: float) -> float | None:
            return None if not math.isfinite(v) else round(v, 9)

        return {
            "offset_s": num(self.offset_s),
            "drift_ppm": num(self.drift_ppm),
            "ref_board_s": num(self.ref_board_s),
            "sd_s": num(self.sd_s),
            "pings": self.pings,
            "rtt_min_s": num(self.rtt_min_s),
            "rtt_median_s": num(self.rtt_median_s),
            "method": self.method,
        }


def from_arrivals(arrival_t: np.ndarray, board_ms: np.ndarray) -> BoardClock:
    """The offset from telemetry alone: the lower envelope of arrival minus board time (lines
    arrive after they are sampled, never before). Biased late by the fastest line's transit."""
    d = np.asarray(arrival_t, float) - np.asarray(board_ms, float) / 1000.0
    if len(d) == 0:
        return BoardClock(offset_s=0.0, method="arrivals")
    return BoardClock(offset_s=float(d.min()), sd_s=math.nan, method="arrivals")


def fit_clock(
    t_send: np.ndarray,
    board_ms: np.ndarray,
    t_recv: np.ndarray,
    arrival_t: np.ndarray | None = None,
    arrival_board_ms: np.ndarray | None = None,
) -> BoardClock | None:
    """Estimate the board clock from pings (and optionally telemetry arrivals); None without pings.

    Args:
        t_send: host time each PING was sent (s; the first attempt's, if it was re-sent).
        board_ms: the board time in each answer.
        t_recv: host time each answer was read (s).
        arrival_t, arrival_board_ms: telemetry lines' arrival host times and board times.
    """
    ts, bm, tr = (np.asarray(a, float) for a in (t_send, board_ms, t_recv))
    ok = np.isfinite(ts) & np.isfinite(bm) & np.isfinite(tr) & (tr >= ts)
    ts, bm, tr = ts[ok], bm[ok], tr[ok]
    if len(ts) == 0:
        return None
    bs = bm / 1000.0
    rtt = tr - ts
    # the board read its clock at a host time in [t_send, t_recv]; its answer truncates to the ms,
    # so at that moment its true time was in [bs, bs + 1 ms)
    lo = ts - bs - BOARD_TICK_S
    hi = tr - bs
    ref = float(np.median(bs))
    drift = 0.0
    span = float(bs.max() - bs.min())
    if span >= MIN_DRIFT_SPAN_S and len(ts) >= 2 * DRIFT_WINDOWS:
        edges = np.linspace(bs.min(), bs.max(), DRIFT_WINDOWS + 1)
        xs, ys = [], []
        for k in range(DRIFT_WINDOWS):
            inside = np.flatnonzero((bs >= edges[k]) & (bs <= edges[k + 1]))
            if len(inside):
                j = inside[np.argmin(rtt[inside])]
                xs.append(bs[j] - ref)
                ys.append((lo[j] + hi[j]) / 2)
        if len(xs) >= 3:
            slope = float(np.polyfit(np.array(xs), np.array(ys), 1)[0])
            if abs(slope) * 1e6 <= MAX_DRIFT_PPM:
                drift = slope
    corr = drift * (bs - ref)
    lower = float(np.max(lo - corr))
    upper = float(np.min(hi - corr))
    if arrival_t is not None and arrival_board_ms is not None and len(arrival_t):
        ab = np.asarray(arrival_board_ms, float) / 1000.0
        upper = min(upper, float(np.min(np.asarray(arrival_t, float) - ab - drift * (ab - ref))))
    if lower <= upper:
        offset = (lower + upper) / 2
        sd = (upper - lower) / math.sqrt(12)  # uniform inside the bounds
    else:  # inconsistent bounds (a clock that jumped): the shortest round trip's middle
        j = int(np.argmin(rtt))
        offset = float((lo[j] + hi[j]) / 2 - corr[j])
        sd = float(rtt[j]) / math.sqrt(12) + (lower - upper)
    # a telemetry line is sampled somewhere inside its board millisecond: place it in the middle
    return BoardClock(
        offset_s=offset + BOARD_TICK_S / 2,
        drift_ppm=drift * 1e6,
        ref_board_s=ref,
        sd_s=float(math.hypot(sd, BOARD_TICK_S / math.sqrt(12))),
        pings=len(ts),
        rtt_min_s=float(rtt.min()),
        rtt_median_s=float(np.median(rtt)),
    )


def clock_from_json(doc: Any) -> BoardClock | None:
    """A clock from recording.json's `trial.clocks.<robot>` (None if absent or unusable)."""
    if not isinstance(doc, dict):
        return None

    def num(key: str, default: float) -> float:
        v = doc.get(key, default)
        if v is None:
            return math.nan
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ValueError(f"{key} = {v!r}: must be a number")
        return float(v)

    off = num("offset_s", math.nan)
    drift = num("drift_ppm", 0.0)
    if not math.isfinite(off) or not math.isfinite(drift) or abs(drift) > MAX_DRIFT_PPM or abs(off) > 1e9:
        raise ValueError(f"offset_s = {doc.get('offset_s')!r}, drift_ppm = {doc.get('drift_ppm')!r}: not a clock")
    pings = doc.get("pings", 0)
    return BoardClock(
        offset_s=off,
        drift_ppm=drift,
        ref_board_s=num("ref_board_s", 0.0) if math.isfinite(num("ref_board_s", 0.0)) else 0.0,
        sd_s=num("sd_s", math.nan),
        pings=pings if isinstance(pings, int) and not isinstance(pings, bool) else 0,
        rtt_min_s=num("rtt_min_s", math.nan),
        rtt_median_s=num("rtt_median_s", math.nan),
        method=str(doc.get("method", "pings")),
    )
