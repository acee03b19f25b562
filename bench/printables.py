"""Printables at true scale: the ChArUco board for camera calibration and the lab's markers.

`board_pdf` draws the board OpenCV's `CharucoBoard` defines (square and marker positions, ids
in order), so the detector `camera calibrate` builds from the same four numbers finds exactly
the corners printed. `markers_pdf` prints every floor and robot marker of a lab file at its
size (the side of its black square, OpenCV's convention), each on a white quiet zone with cut
marks and its id as selectable text, packed onto as many pages as needed (a marker larger than a
page is split into tiles), then a page with the arena layout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from bench.errors import CliError
from bench.lab import Lab
from bench.pdf import PAPER_MM, Document, Page, marker_cells, scale_bar

MARGIN_MM = 12.0  # unprinted border most printers need
FOOTER_MM = 24.0  # the parameters and the scale bar under the board
LABEL_MM = 7.0  # the id label under a marker's quiet zone
CUT_MM = 4.0  # length of a cut mark
GAP_MM = 8.0  # between two markers on a page


def dictionary(name: str, field: str = "--dictionary") -> cv2.aruco.Dictionary:
    """OpenCV's predefined ArUco dictionary `name` (e.g. DICT_5X5_100); a one-line error otherwise."""
    if not name.startswith("DICT_") or not isinstance(getattr(cv2.aruco, name, None), int):
        raise CliError(f"{field} = {name!r}: not an OpenCV ArUco dictionary (e.g. DICT_4X4_50, DICT_5X5_100)")
    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))


def marker_bits(d: cv2.aruco.Dictionary, marker_id: int) -> list[list[int]]:
    """The marker's cells with its one-cell black border: 1 white, 0 black, rows top to bottom."""
    n = d.markerSize + 2
    img = cv2.aruco.generateImageMarker(d, marker_id, n, borderBits=1)
    return [[1 if v > 127 else 0 for v in row] for row in img]


@dataclass(frozen=True, kw_only=True)
class BoardSpec:
    """A ChArUco board: squares across x down, square and marker sides (mm), dictionary name."""

    squares: tuple[int, int]
    square_mm: float
    marker_mm: float
    dictionary: str

    def check(self) -> None:
        sx, sy = self.squares
        if sx < 3 or sy < 3 or sx > 40 or sy > 40:
            raise CliError(f"--squares = {sx}x{sy}: needs 3 to 40 squares each way")
        if not 0 < self.marker_mm < self.square_mm:
            raise CliError(f"--marker-mm = {self.marker_mm:g}: must be smaller than --square-mm = {self.square_mm:g}")
        d = dictionary(self.dictionary)
        need = (sx * sy) // 2
        have = int(d.bytesList.shape[0])
        if need > have:
            raise CliError(f"--dictionary = {self.dictionary}: has {have} markers, a {sx}x{sy} board needs {need}")

    def board(self) -> cv2.aruco.CharucoBoard:
        return cv2.aruco.CharucoBoard(self.squares, self.square_mm, self.marker_mm, dictionary(self.dictionary))

    @property
    def size_mm(self) -> tuple[float, float]:
        return self.squares[0] * self.square_mm, self.squares[1] * self.square_mm

    def args(self) -> str:
        sx, sy = self.squares
        return (f"--squares {sx}x{sy} --square-mm {self.square_mm:g} --marker-mm {self.marker_mm:g} "
                f"--dictionary {self.dictionary}")


def parse_squares(text: str) -> tuple[int, int]:
    """'7x5' -> (7, 5)."""
    parts = text.lower().split("x")
    if len(parts) != 2 or not all(p.strip().isdigit() for p in parts):
        raise CliError(f"--squares = {text!r}: must be COLSxROWS, e.g. 7x5")
    return int(parts[0]), int(parts[1])


def choose_paper(w_mm: float, h_mm: float) -> tuple[str, float, float]:
    """The smallest standard sheet (either way round) holding a w x h drawing within the margins;
    a custom sheet of exactly that size plus margins when none does."""
    for name in ("a4", "letter", "a3", "a2"):
        pw, ph = PAPER_MM[name]
        for a, b in ((pw, ph), (ph, pw)):
            if w_mm + 2 * MARGIN_MM <= a and h_mm + 2 * MARGIN_MM <= b:
                return name, a, b
    return "custom", w_mm + 2 * MARGIN_MM, h_mm + 2 * MARGIN_MM


def board_pdf(spec: BoardSpec) -> tuple[bytes, str]:
    """The board as a one-page PDF, and the sheet it needs (a4, a3, ... or custom)."""
    spec.check()
    board = spec.board()
    d = board.getDictionary()
    bw, bh = spec.size_mm
    paper, pw, ph = choose_paper(bw, bh + FOOTER_MM)
    doc = Document(title=f"ChArUco board {spec.args()}")
    page = doc.page(pw, ph)
    x0, y0 = (pw - bw) / 2, MARGIN_MM
    corners = board.getObjPoints()
    ids = np.asarray(board.getIds()).ravel()
    sq = spec.square_mm
    white = set()
    for c in corners:  # a marker sits in a white square
        cx, cy = np.asarray(c).reshape(4, 3)[:, :2].mean(axis=0)
        white.add((int(cx // sq), int(cy // sq)))
    page.grey(0)
    for r in range(spec.squares[1]):
        for col in range(spec.squares[0]):
            if (col, r) not in white:
                page.rect(x0 + col * sq, y0 + r * sq, sq, sq)
    for c, mid in zip(corners, ids):
        tl = np.asarray(c).reshape(4, 3)[0]
        marker_cells(page, x0 + float(tl[0]), y0 + float(tl[1]), marker_bits(d, int(mid)), spec.marker_mm)
    page.rect(x0, y0, bw, bh, fill=False, line_mm=0.1)
    ty = y0 + bh + 7
    page.text(x0, ty, f"ChArUco board: {spec.squares[0]}x{spec.squares[1]} squares of {sq:g} mm, markers "
                      f"{spec.marker_mm:g} mm, {spec.dictionary}. Print at 100 % (no fit to page); {paper} sheet.", 8)
    page.text(x0, ty + 5, f"gapbench camera calibrate SOURCE {spec.args()} --out CAMERA.toml", 8)
    scale_bar(page, x0, ty + 8, min(100.0, bw))
    return doc.to_bytes(), paper


# --- markers ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class _Item:
    """One marker to print: its id, side (mm) and the label under it."""

    marker_id: int
    side_mm: float
    label: str
    cells: int  # across the marker, its black border included

    @property
    def quiet_mm(self) -> float:
        """The white quiet zone on each side: one cell of the marker."""
        return self.side_mm / self.cells

    @property
    def box_mm(self) -> tuple[float, float]:
        """Width and height with the cut marks and the label."""
        q = self.side_mm + 2 * self.quiet_mm
        return q + 2 * CUT_MM, q + 2 * CUT_MM + LABEL_MM


def _draw_item(page: Page, x: float, y: float, item: _Item, bits: list[list[int]]) -> None:
    """The item with its top-left (cut marks included) at (x, y)."""
    q = item.side_mm + 2 * item.quiet_mm
    qx, qy = x + CUT_MM, y + CUT_MM
    page.grey(0.6)
    page.rect(qx, qy, q, q, fill=False, line_mm=0.1)  # the quiet zone's edge, faint
    page.grey(0)
    for cx, cy, sx, sy in ((qx, qy, -1, -1), (qx + q, qy, 1, -1), (qx, qy + q, -1, 1), (qx + q, qy + q, 1, 1)):
        page.line(cx + sx * 1.0, cy, cx + sx * CUT_MM, cy, 0.2)
        page.line(cx, cy + sy * 1.0, cx, cy + sy * CUT_MM, 0.2)
    marker_cells(page, qx + item.quiet_mm, qy + item.quiet_mm, bits, item.side_mm)
    page.text(qx, qy + q + CUT_MM + 3.5, item.label, 8)


def _items(lab: Lab, cells: int) -> list[_Item]:
    out = [_Item(m.id, m.size_cm * 10.0, f"id {m.id}  floor marker  {m.size_cm:g} cm  {lab.dictionary}", cells)
           for m in lab.arena_markers]
    out += [_Item(r.marker_id, r.marker_size_cm * 10.0,
                  f"id {r.marker_id}  robot {name}  {r.marker_size_cm:g} cm  {lab.dictionary}", cells)
            for name, r in lab.robots.items()]
    return out


def _new_page(doc: Document, paper: tuple[float, float], title: str) -> Page:
    page = doc.page(*paper)
    page.grey(0)
    page.text(MARGIN_MM, MARGIN_MM + 3, title, 9, bold=True)
    scale_bar(page, MARGIN_MM, page.height_mm - MARGIN_MM - 11, 100.0)
    return page


def markers_pdf(lab: Lab, paper: str = "a4", source: str = "lab.toml") -> tuple[bytes, int]:
    """Every marker of `lab` at true size, then the arena layout; the PDF and its page count."""
    d = dictionary(lab.dictionary, f"{source}: field markers.dictionary")
    count = int(d.bytesList.shape[0])
    items = _items(lab, d.markerSize + 2)
    for it in items:
        if not 0 <= it.marker_id < count:
            raise CliError(f"{source}: marker id {it.marker_id}: {lab.dictionary} has ids 0..{count - 1}")
    pw, ph = PAPER_MM[paper]
    doc = Document(title="gapbench markers")
    top, bottom = MARGIN_MM + 8, ph - MARGIN_MM - 16  # under the title, above the scale bar
    area_w, area_h = pw - 2 * MARGIN_MM, bottom - top
    page: Page | None = None
    x = y = row_h = 0.0
    for it in items:
        bits = marker_bits(d, it.marker_id)
        w, h = it.box_mm
        if w > area_w or h > area_h:  # larger than a sheet: tiles, each on its own page
            nx, ny = math.ceil(w / area_w), math.ceil(h / area_h)
            for r in range(ny):
                for c in range(nx):
                    tp = _new_page(doc, (pw, ph), f"{it.label}: tile row {r + 1} column {c + 1} of {ny}x{nx} "
                                                  f"(trim at the frame and butt the tiles edge to edge)")
                    tp.save()
                    tp.clip(MARGIN_MM, top, area_w, area_h)
                    tp.translate(MARGIN_MM - c * area_w, top - r * area_h)
                    _draw_item(tp, 0.0, 0.0, it, bits)
                    tp.restore()
                    tp.grey(0.5)
                    tp.rect(MARGIN_MM, top, min(area_w, w - c * area_w), min(area_h, h - r * area_h), False, 0.1)
            page = None
            continue
        if page is None or x + w > area_w:  # next row
            x, y, row_h = 0.0, y + row_h + (GAP_MM if row_h else 0.0), 0.0
        if page is None or y + h > area_h:  # next page
            page = _new_page(doc, (pw, ph), f"gapbench markers ({lab.dictionary}): each size is the side "
                                            f"of the black square; print at 100 %")
            x = y = row_h = 0.0
        _draw_item(page, MARGIN_MM + x, top + y, it, bits)
        x += w + GAP_MM
        row_h = max(row_h, h)
    _layout_page(doc, lab, (pw, ph))
    return doc.to_bytes(), len(doc.pages)


def _layout_page(doc: Document, lab: Lab, paper: tuple[float, float]) -> None:
    """The arena seen from above, to scale on the sheet: each floor marker where it goes, an arrow
    to its top edge (its x-axis), and a table of positions."""
    pw, ph = paper
    page = _new_page(doc, paper, "Arena layout: where each floor marker goes (seen from above; x right, y up)")
    ext_x = max(m.center_cm[0] + m.size_cm for m in lab.arena_markers)
    ext_y = max(m.center_cm[1] + m.size_cm for m in lab.arena_markers)
    lo_x = min(0.0, min(m.center_cm[0] - m.size_cm for m in lab.arena_markers))
    lo_y = min(0.0, min(m.center_cm[1] - m.size_cm for m in lab.arena_markers))
    n_rows = len(lab.arena_markers) + 2
    avail_w, avail_h = pw - 2 * MARGIN_MM - 10, ph - 2 * MARGIN_MM - 40 - 4.5 * n_rows
    s = min(avail_w / (ext_x - lo_x), avail_h / (ext_y - lo_y))  # mm on paper per cm on the floor
    ox, oy = MARGIN_MM + 10, MARGIN_MM + 12 + (ext_y - lo_y) * s  # page position of (lo_x, lo_y)

    def at(x_cm: float, y_cm: float) -> tuple[float, float]:
        return ox + (x_cm - lo_x) * s, oy - (y_cm - lo_y) * s

    page.grey(0.5)
    x0, y0 = at(0, 0)
    page.line(x0, y0, at(ext_x, 0)[0], y0, 0.3)
    page.line(x0, y0, x0, at(0, ext_y)[1], 0.3)
    page.grey(0)
    page.text(x0 - 2, y0 + 4, "(0, 0)", 7)
    page.text(at(ext_x, 0)[0] - 6, y0 + 4, "x (cm)", 7)
    page.text(x0 + 1, at(0, ext_y)[1] + 3, "y (cm)", 7)
    for m in lab.arena_markers:
        cx, cy = at(*m.center_cm)
        half = m.size_cm * s / 2
        a = math.radians(m.yaw_deg)
        corners = [(cx + (u * math.cos(a) - v * math.sin(a)) * half, cy - (u * math.sin(a) + v * math.cos(a)) * half)
                   for u, v in ((1, 1), (-1, 1), (-1, -1), (1, -1))]
        for (ax, ay), (bx, by) in zip(corners, corners[1:] + corners[:1]):
            page.line(ax, ay, bx, by, 0.3)
        tip = (cx + math.cos(a) * half * 1.6, cy - math.sin(a) * half * 1.6)
        page.line(cx, cy, tip[0], tip[1], 0.3)
        page.circle(tip[0], tip[1], 0.8, fill=True)
        page.text(cx + half + 1.5, cy + 1, f"id {m.id}", 7)
    ty = oy + 12
    page.text(MARGIN_MM, ty, f"1 cm on this sheet is {10 / s:.3g} cm on the floor. The dot marks each "
                             f"marker's top edge (the edge opposite its label when printed).", 8)
    for k, m in enumerate(lab.arena_markers):
        page.text(MARGIN_MM, ty + 5 + 4.5 * (k + 1),
                  f"id {m.id}: centre ({m.center_cm[0]:g}, {m.center_cm[1]:g}) cm, side {m.size_cm:g} cm, "
                  f"top edge towards {m.yaw_deg:g} deg", 8)
