"""A small PDF writer for printables at true scale: pages in millimetres, filled rectangles, lines,
circles and selectable text in the standard Helvetica font (no font embedding needed).

Coordinates are millimetres from the page's top-left corner, y down (as on the printed sheet);
the writer turns them into PDF points (1/72 inch) with y up. Every page carries the same
MediaBox size it was created with, and nothing is scaled: a printer set to "actual size"
reproduces every length.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field

PT_PER_MM = 72.0 / 25.4
PAPER_MM = {"a4": (210.0, 297.0), "letter": (215.9, 279.4), "a3": (297.0, 420.0), "a2": (420.0, 594.0)}


def _n(v: float) -> str:
    """A number as PDF writes it: fixed point, trailing zeros dropped."""
    s = f"{v:.4f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def _text_literal(text: str) -> str:
    """A PDF string literal in WinAnsi (Latin-1 here); characters outside it become '?'."""
    raw = text.encode("latin-1", "replace").decode("latin-1")
    return "(" + raw.replace("\\", "\\\\").replace("(", "\\(").replace(")", "\\)") + ")"


@dataclass
class Page:
    """One page `width_mm` x `height_mm`; drawing calls append to its content stream."""

    width_mm: float
    height_mm: float
    ops: list[str] = field(default_factory=list)

    def _x(self, x: float) -> float:
        return x * PT_PER_MM

    def _y(self, y: float) -> float:
        return (self.height_mm - y) * PT_PER_MM

    def grey(self, level: float) -> None:
        """Fill and stroke colour: 0 black .. 1 white."""
        self.ops.append(f"{_n(level)} g {_n(level)} G")

    def rect(self, x: float, y: float, w: float, h: float, fill: bool = True, line_mm: float = 0.2) -> None:
        """A rectangle with its top-left corner at (x, y), filled or outlined."""
        r = f"{_n(self._x(x))} {_n(self._y(y + h))} {_n(w * PT_PER_MM)} {_n(h * PT_PER_MM)} re"
        self.ops.append(f"{r} f" if fill else f"{_n(line_mm * PT_PER_MM)} w {r} S")

    def line(self, x0: float, y0: float, x1: float, y1: float, line_mm: float = 0.2) -> None:
        self.ops.append(
            f"{_n(line_mm * PT_PER_MM)} w {_n(self._x(x0))} {_n(self._y(y0))} m "
            f"{_n(self._x(x1))} {_n(self._y(y1))} l S"
        )

    def circle(self, cx: float, cy: float, r: float, fill: bool = False, line_mm: float = 0.2) -> None:
        """A circle from four Bezier arcs."""
        k = 0.5523 * r
        x, y = cx, cy
        pts = [
            ((x + r, y), (x + r, y - k), (x + k, y - r), (x, y - r)),
            ((x, y - r), (x - k, y - r), (x - r, y - k), (x - r, y)),
            ((x - r, y), (x - r, y + k), (x - k, y + r), (x, y + r)),
            ((x, y + r), (x + k, y + r), (x + r, y + k), (x + r, y)),
        ]
        parts = [f"{_n(self._x(pts[0][0][0]))} {_n(self._y(pts[0][0][1]))} m"]
        for _, c1, c2, end in pts:
            parts.append(" ".join(f"{_n(self._x(px))} {_n(self._y(py))}" for px, py in (c1, c2, end)) + " c")
        self.ops.append(" ".join(parts) + (" f" if fill else f" {_n(line_mm * PT_PER_MM)} w S"))

    def text(self, x: float, y: float, text: str, size_pt: float = 9.0, bold: bool = False) -> None:
        """Text whose baseline starts at (x, y); selectable and searchable in any reader."""
        font = "/F2" if bold else "/F1"
        self.ops.append(f"BT {font} {_n(size_pt)} Tf {_n(self._x(x))} {_n(self._y(y))} Td {_text_literal(text)} Tj ET")

    def clip(self, x: float, y: float, w: float, h: float) -> None:
        """Clip what follows (until `restore`) to a rectangle; pairs with `save`."""
        self.ops.append(
            f"{_n(self._x(x))} {_n(self._y(y + h))} {_n(w * PT_PER_MM)} {_n(h * PT_PER_MM)} re W n"
        )

    def save(self) -> None:
        self.ops.append("q")

    def restore(self) -> None:
        self.ops.append("Q")

    def translate(self, dx_mm: float, dy_mm: float) -> None:
        """Move the origin of what follows by (dx, dy) mm on the sheet (inside save/restore)."""
        self.ops.append(f"1 0 0 1 {_n(dx_mm * PT_PER_MM)} {_n(-dy_mm * PT_PER_MM)} cm")


class Document:
    """Pages in order; `bytes()` gives the whole PDF file."""

    def __init__(self, title: str = "gapbench"):
        self.title = title
        self.pages: list[Page] = []

    def page(self, width_mm: float, height_mm: float) -> Page:
        p = Page(width_mm, height_mm)
        self.pages.append(p)
        return p

    def to_bytes(self) -> bytes:
        objs: list[bytes] = []

        def add(body: bytes) -> int:
            objs.append(body)
            return len(objs)

        catalog = add(b"")  # filled in below
        pages_id = add(b"")
        f1 = add(b"<< /Type /Font /Subtype /Type1 /BaseFont /Helvetica /Encoding /WinAnsiEncoding >>")
        f2 = add(b"<< /Type /Font /Subtype /Type1 /BaseFont /Helvetica-Bold /Encoding /WinAnsiEncoding >>")
        kids = []
        for p in self.pages:
            data = zlib.compress("\n".join(p.ops).encode("latin-1"))
            content = add(b"<< /Length %d /Filter /FlateDecode >>\nstream\n" % len(data) + data + b"\nendstream")
            kids.append(add(
                (f"<< /Type /Page /Parent {pages_id} 0 R /MediaBox [0 0 {_n(p.width_mm * PT_PER_MM)} "
                 f"{_n(p.height_mm * PT_PER_MM)}] /Resources << /Font << /F1 {f1} 0 R /F2 {f2} 0 R >> >> "
                 f"/Contents {content} 0 R >>").encode()
            ))
        objs[catalog - 1] = f"<< /Type /Catalog /Pages {pages_id} 0 R >>".encode()
        objs[pages_id - 1] = (
            f"<< /Type /Pages /Kids [{' '.join(f'{k} 0 R' for k in kids)}] /Count {len(kids)} >>".encode()
        )
        info = add(f"<< /Title {_text_literal(self.title)} /Producer (gapbench) >>".encode("latin-1"))
        out = bytearray(b"%PDF-1.4\n%\xe2\xe3\xcf\xd3\n")
        offsets = []
        for i, body in enumerate(objs, start=1):
            offsets.append(len(out))
            out += b"%d 0 obj\n" % i + body + b"\nendobj\n"
        xref = len(out)
        out += b"xref\n0 %d\n0000000000 65535 f \n" % (len(objs) + 1)
        for off in offsets:
            out += b"%010d 00000 n \n" % off
        out += (b"trailer\n<< /Size %d /Root %d 0 R /Info %d 0 R >>\nstartxref\n%d\n%%%%EOF\n"
                % (len(objs) + 1, catalog, info, xref))
        return bytes(out)


def scale_bar(page: Page, x: float, y: float, length_mm: float = 100.0) -> None:
    """A bar `length_mm` long with a tick every 10 mm (long every 50), labelled, to check a print."""
    page.grey(0)
    page.rect(x, y, length_mm, 1.2)
    for k in range(int(length_mm // 10) + 1):
        tick = 4.0 if k % 5 == 0 else 2.5
        page.line(x + 10 * k, y + 1.2, x + 10 * k, y + 1.2 + tick, 0.25)
    page.text(x, y + 9.0, f"scale check: this bar is {length_mm / 10:g} cm long when printed at 100 %", 7)


def marker_cells(page: Page, x: float, y: float, bits: list[list[int]], side_mm: float) -> None:
    """A square of `side_mm` with black cells where `bits` is 0 (rows top to bottom): the whole
    square black, then one white rectangle per run of white cells in a row."""
    n = len(bits)
    cell = side_mm / n
    page.grey(0)
    page.rect(x, y, side_mm, side_mm)
    page.grey(1)
    for r, row in enumerate(bits):
        c = 0
        while c < n:
            if not row[c]:
                c += 1
                continue
            c0 = c
            while c < n and row[c]:
                c += 1
            page.rect(x + c0 * cell, y + r * cell, (c - c0) * cell, cell)
    page.grey(0)
