"""The threshold-network controller in two semantics, vectorised over batches with numpy.

`float`: the thesis's equations on inputs in [0, 1].
`cpl`: the exact integer arithmetic of the CPL program the compiler emits (spec/cpl.md):
weights and thresholds stored as round(value * 100) (ties away from zero), inputs scaled to
0..100, hidden sums truncated toward zero when divided by 100. Both take the raw channel
values a board delivers: IR 0..255, brushes and Hall 0/1, in the channel order CHANNELS.
"""

from __future__ import annotations

from dataclasses import dataclass
from decimal import ROUND_HALF_UP, Decimal

import numpy as np

from sim.genome.model import INPUT_NAMES, Controller

MUL = 100
CHANNELS = INPUT_NAMES  # IR1..IR4, Brush1..Brush4, Hall: column order of raw input arrays
IR_MAPPINGS = ("linear", "three-level")
SEMANTICS = ("cpl", "float")

# Motor command codes (int8) and the CPL words for them.
FASTREVERSE, SLOWREVERSE, STOP, SLOWFORWARD, FASTFORWARD = -2, -1, 0, 1, 2
COMMAND_WORDS = {FASTREVERSE: "fastreverse", SLOWREVERSE: "slowreverse", STOP: "stop",
                 SLOWFORWARD: "slowforward", FASTFORWARD: "fastforward"}
WORD_COMMANDS = {w: c for c, w in COMMAND_WORDS.items()}
IR_THREE_LEVEL_BANDS = (50, 150)  # raw < 50 -> 0; 50..149 -> 50; >= 150 -> 100 (Table 3.2)


def quantize(value: float, mul: int = MUL) -> int:
    """round(value * mul) with ties away from zero, on the value's decimal representation."""
    return int((Decimal(repr(float(value))) * mul).quantize(Decimal(1), rounding=ROUND_HALF_UP))


def scale_inputs_cpl(raw: np.ndarray, ir: str = "linear") -> np.ndarray:
    """Raw channels (..., 9) -> the program's integer inputs 0..100 (int64)."""
    raw = np.asarray(raw, dtype=np.int64)
    out = np.empty_like(raw)
    irs = raw[..., :4]
    if ir == "linear":
        out[..., :4] = irs * MUL // 255
    elif ir == "three-level":
        lo, hi = IR_THREE_LEVEL_BANDS
        out[..., :4] = np.where(irs < lo, 0, np.where(irs < hi, MUL // 2, MUL))
    else:
        raise ValueError(f"ir mapping must be one of {IR_MAPPINGS}, got {ir!r}")
    out[..., 4:] = np.where(raw[..., 4:] != 0, MUL, 0)
    return out


def scale_inputs_float(raw: np.ndarray, ir: str = "linear") -> np.ndarray:
    """Raw channels (..., 9) -> network inputs in [0, 1] (float64)."""
    raw = np.asarray(raw, dtype=np.float64)
    out = np.empty_like(raw)
    irs = raw[..., :4]
    if ir == "linear":
        out[..., :4] = irs / 255.0
    elif ir == "three-level":
        lo, hi = IR_THREE_LEVEL_BANDS
        out[..., :4] = np.where(irs < lo, 0.0, np.where(irs < hi, 0.5, 1.0))
    else:
        raise ValueError(f"ir mapping must be one of {IR_MAPPINGS}, got {ir!r}")
    out[..., 4:] = (raw[..., 4:] != 0).astype(np.float64)
    return out


def _trunc_div(a: np.ndarray, b: int) -> np.ndarray:
    """Integer division truncating toward zero (C and CPL semantics), b > 0."""
    return np.sign(a) * (np.abs(a) // b)


@dataclass(frozen=True)
class NetworkArrays:
    """Weights of a batch of B networks over the 9 channels (unused channels weigh 0).

    Shapes: w_in (B, H, 9), thr (B, H), w_out (B, 2, H), lower/upper (B, 2); output row 0 is
    the left motor, row 1 the right. `h_mask` (B, H) marks real hidden nodes (networks of
    different sizes are padded).
    """

    w_in: np.ndarray
    thr: np.ndarray
    w_out: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    h_mask: np.ndarray


def network_arrays(controllers: list[Controller], semantics: str = "cpl") -> NetworkArrays:
    """Stack controllers into arrays: quantised ints for `cpl`, floats for `float`."""
    if semantics not in SEMANTICS:
        raise ValueError(f"semantics must be one of {SEMANTICS}, got {semantics!r}")
    q = quantize if semantics == "cpl" else float
    dtype = np.int64 if semantics == "cpl" else np.float64
    b = len(controllers)
    h = max(len(c.hidden) for c in controllers)
    w_in = np.zeros((b, h, len(CHANNELS)), dtype)
    thr = np.zeros((b, h), dtype)
    w_out = np.zeros((b, 2, h), dtype)
    lower = np.zeros((b, 2), dtype)
    upper = np.zeros((b, 2), dtype)
    mask = np.zeros((b, h), bool)
    for i, c in enumerate(controllers):
        index = {node.name: j for j, node in enumerate(c.hidden)}
        for j, node in enumerate(c.hidden):
            mask[i, j] = True
            thr[i, j] = q(node.threshold)
            for src, w in node.weights:
                w_in[i, j, CHANNELS.index(src)] = q(w)
        for k, name in enumerate(("left", "right")):
            out = c.output(name)
            lower[i, k], upper[i, k] = q(out.lower), q(out.upper)
            for src, w in out.weights:
                w_out[i, k, index[src]] = q(w)
    return NetworkArrays(w_in, thr, w_out, lower, upper, mask)


def evaluate(nets: NetworkArrays, raw: np.ndarray, *, semantics: str = "cpl", ir: str = "linear") -> np.ndarray:
    """Motor commands (B, 2) [left, right] as int8 codes for raw inputs (B, 9).

    `nets` must have been built with the same `semantics`.
    """
    if semantics == "cpl":
        x = scale_inputs_cpl(raw, ir)
        total = np.einsum("bhi,bi->bh", nets.w_in, x)
        hidden = (_trunc_div(total, MUL) >= nets.thr) & nets.h_mask
        out = np.einsum("bkh,bh->bk", nets.w_out, hidden.astype(np.int64))
    elif semantics == "float":
        xf = scale_inputs_float(raw, ir)
        totalf = np.einsum("bhi,bi->bh", nets.w_in, xf)
        hidden = (totalf >= nets.thr) & nets.h_mask
        out = np.einsum("bkh,bh->bk", nets.w_out, hidden.astype(np.float64))
    else:
        raise ValueError(f"semantics must be one of {SEMANTICS}, got {semantics!r}")
    cmd = np.where(out < nets.lower, SLOWREVERSE, np.where(out > nets.upper, FASTFORWARD, STOP))
    return cmd.astype(np.int8)


class ControllerBatch:
    """B controllers evaluated together each control step (the simulator's hot path)."""

    def __init__(self, controllers: list[Controller], *, semantics: str = "cpl", ir: str = "linear"):
        if ir not in IR_MAPPINGS:
            raise ValueError(f"ir mapping must be one of {IR_MAPPINGS}, got {ir!r}")
        self.semantics = semantics
        self.ir = ir
        self.nets = network_arrays(controllers, semantics)

    def __call__(self, raw: np.ndarray) -> np.ndarray:
        """raw (B, 9) -> commands (B, 2) [left, right]."""
        return evaluate(self.nets, raw, semantics=self.semantics, ir=self.ir)


def commands_for(controller: Controller, raw: np.ndarray, *, semantics: str = "cpl",
                 ir: str = "linear") -> np.ndarray:
    """One controller over many raw input rows (N, 9) -> commands (N, 2)."""
    raw = np.atleast_2d(np.asarray(raw))
    nets = network_arrays([controller], semantics)
    tiled = NetworkArrays(*(np.broadcast_to(a, (raw.shape[0],) + a.shape[1:]) for a in (
        nets.w_in, nets.thr, nets.w_out, nets.lower, nets.upper, nets.h_mask)))
    return evaluate(tiled, raw, semantics=semantics, ir=ir)

