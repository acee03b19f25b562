"""Build guides: bill of materials, assembly steps and a top-view picture per level."""

from __future__ import annotations

import html
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import FancyArrow, Polygon, Rectangle  # noqa: E402

from sim import chassis as ch  # noqa: E402
from sim.genome.model import Genome  # noqa: E402
from sim.phenotype import Phenotype, PlacedBrick, PlacedSensor, phenotype  # noqa: E402

LEFT_COLOR = "#3b7dd8"
RIGHT_COLOR = "#e08a2c"
SENSOR_COLORS = {"IR": "#c0262d", "Brush": "#2a9d4b"}


def _span(word: str, values: list[int]) -> str:
    lo, hi = min(values), max(values)
    return f"{word} {lo}" if lo == hi else f"{word}s {lo} to {hi}"


def _cells_text(b_cells: tuple[tuple[int, int], ...]) -> str:
    rows = [r for r, _ in b_cells]
    cols = [c for _, c in b_cells]
    text = f"{_span('row', rows)}, {_span('column', cols)}"
    if min(rows) < 1 or max(rows) > ch.PLANE_ROWS or min(cols) < 1 or max(cols) > ch.PLANE_COLUMNS:
        text += " (overhangs the plane)"
    return text


def _level_text(level: int) -> str:
    return f"level {level}" + (" (on the chassis plane)" if level == 1 else "")


def brick_step_text(b: PlacedBrick, by_step: dict[int, PlacedBrick]) -> str:
    """One assembly instruction for a brick."""
    direction = "left-right" if b.orientation == "X" else "front-back"
    head = f"1x{b.size} brick, {direction}, {_level_text(b.level)}"
    r, c = b.on_cell
    if b.parent_step is None:
        where = f"its peg {b.parent_peg} on plane peg row {r}, column {c}"
    else:
        parent = by_step[b.parent_step]
        rel = "on top of" if b.level > parent.level else "under"
        ref = parent.duplicate_of or parent.step
        where = f"{rel} brick {ref}, its peg {b.parent_peg} at row {r}, column {c}"
    text = f"{head}: {where}; it covers {_cells_text(b.cells)}."
    if b.duplicate_of is not None:
        text += f" Same place as brick {b.duplicate_of}: already built, skip."
    return text


def sensor_step_text(s: PlacedSensor, by_step: dict[int, PlacedBrick]) -> str:
    """One assembly instruction for a sensor and its base."""
    facing = {0.0: "forward", 180.0: "backward", 90.0: "to the robot's left", -90.0: "to the robot's right"}
    kind = "IR sensor" if s.type == "IR" else "brush sensor (20 cm wire)"
    host = by_step[s.host_step].duplicate_of or s.host_step
    return (f"{s.id}: {kind} on a 1x6 base brick, level {s.base_level}, on brick {host} "
            f"(base peg {s.base_peg} over its peg {s.host_peg}); the base covers "
            f"{_cells_text(s.base_cells)}; the sensor faces {facing.get(s.yaw_deg, f'{s.yaw_deg:g} deg')}.")


def _to_plot(x: float, y: float) -> tuple[float, float]:
    """Robot frame -> picture: front at the top, robot's left on the picture's left."""
    return -y, x


def _rect(box: tuple, **kw: Any) -> Rectangle:
    (x0, y0, _), (x1, y1, _) = box
    px0, py0 = _to_plot(x1, y1)
    px1, py1 = _to_plot(x0, y0)
    return Rectangle((min(px0, px1), min(py0, py1)), abs(px1 - px0), abs(py1 - py0), **kw)


def draw_level(p: Phenotype, level: int, out: Path, title: str) -> None:
    """Top view of one level: lower levels faded, this level's bricks and sensors labelled."""
    fig, ax = plt.subplots(figsize=(8.5, 7.5), dpi=110)
    parts = sorted(p.chassis_parts, key=lambda nb: nb[0] == "plane")  # the plane covers the rest
    for name, box in parts:
        plane = name == "plane"
        ax.add_patch(_rect(box, facecolor="#ececec" if plane else "#d2d2d2", edgecolor="#888",
                           lw=0.8, alpha=0.75 if plane else 1.0, ls="-" if plane else "--", zorder=0))
    # Peg grid of the plane.
    for row in range(1, ch.PLANE_ROWS + 1):
        for col in range(1, ch.PLANE_COLUMNS + 1):
            px, py = _to_plot(*ch.cell_center_xy(row, col))
            ax.plot(px, py, ".", color="#b5b5b5", ms=2, zorder=1)
    for col in range(1, ch.PLANE_COLUMNS + 1, 1):
        px, py = _to_plot(*ch.cell_center_xy(0.0, col))
        ax.text(px, py + 0.3, str(col), ha="center", va="bottom", fontsize=5.5, color="#555")
    for row in range(1, ch.PLANE_ROWS + 1):
        px, py = _to_plot(*ch.cell_center_xy(row, 0.0))
        ax.text(px - 0.4, py, str(row), ha="right", va="center", fontsize=5.5, color="#555")
    ax.axvline(0, color="#999", lw=0.6, ls="--", zorder=1)
    for b in p.unique_bricks:
        color = LEFT_COLOR if b.half == "left" else RIGHT_COLOR
        if b.level < level:
            ax.add_patch(_rect(b.box, facecolor="#bfbfbf", edgecolor="#9a9a9a", lw=0.5, alpha=0.6, zorder=2))
        elif b.level == level:
            ax.add_patch(_rect(b.box, facecolor=color, edgecolor="black", lw=1.0, alpha=0.85, zorder=3))
            cx = (b.box[0][0] + b.box[1][0]) / 2
            cy = (b.box[0][1] + b.box[1][1]) / 2
            ax.text(*_to_plot(cx, cy), str(b.step), ha="center", va="center", fontsize=7,
                    color="white", weight="bold", zorder=4)
    for s in p.sensors:
        if s.base_level != level:
            continue
        color = SENSOR_COLORS[s.type]
        ax.add_patch(_rect(s.base_box, facecolor="white", edgecolor=color, lw=1.5, hatch="///", zorder=5))
        x, y, _ = s.position
        dx, dy = s.direction
        length = ch.BRUSH_LENGTH_CM if s.type == "Brush" else 8.0
        px, py = _to_plot(x, y)
        pdx, pdy = -dy * length, dx * length
        if s.type == "Brush":
            ax.plot([px, px + pdx], [py, py + pdy], color=color, lw=2.0, zorder=6)
        else:
            ax.add_patch(FancyArrow(px, py, pdx, pdy, width=0.35, head_width=1.6, head_length=1.6,
                                    color=color, zorder=6, length_includes_head=True))
        ax.text(px + pdx * 1.08, py + pdy * 1.08, s.id, color=color, fontsize=8, weight="bold",
                ha="center", va="center", zorder=7)
    ax.add_patch(Polygon([_to_plot(x, y) for x, y in p.footprint], closed=True, fill=False,
                         edgecolor="#777", lw=0.6, ls=":", zorder=1))
    ax.annotate("front", xy=(0, ch.BOX_LENGTH_CM / 2 + 6), ha="center", fontsize=9, color="#333")
    ax.set_title(title, fontsize=10)
    ax.set_aspect("equal")
    handles = [Rectangle((0, 0), 1, 1, facecolor=LEFT_COLOR), Rectangle((0, 0), 1, 1, facecolor=RIGHT_COLOR),
               Rectangle((0, 0), 1, 1, facecolor="#bfbfbf"),
               Rectangle((0, 0), 1, 1, facecolor="white", edgecolor=SENSOR_COLORS["IR"], hatch="///"),
               Rectangle((0, 0), 1, 1, facecolor="white", edgecolor=SENSOR_COLORS["Brush"], hatch="///")]
    ax.legend(handles, ["left half (step no.)", "right half (mirror)", "lower levels",
                        "IR base (arrow: beam)", "brush base (line: 20 cm wire)"],
              loc="upper left", fontsize=7, framealpha=0.9)
    (x0, y0, _), (x1, y1, _) = p.bbox
    for s in p.sensors:
        if s.type == "Brush":
            (_, _), (bx, by) = s.brush_segment
            x0, x1, y0, y1 = min(x0, bx), max(x1, bx), min(y0, by), max(y1, by)
    ax.set_xlim(min(-y1, -ch.PLANE_COLUMNS / 2) - 4, max(-y0, ch.PLANE_COLUMNS / 2) + 4)
    ax.set_ylim(min(x0, -ch.BOX_LENGTH_CM / 2) - 4, max(x1, ch.BOX_LENGTH_CM / 2) + 12)
    ax.set_xlabel("cm (robot's left <-> right)")
    ax.set_ylabel("cm (rear <-> front)")
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)


def write_guide(genome: Genome, out_dir: Path, source: str = "") -> list[Path]:
    """Write guide.md, index.html and one PNG per level into `out_dir`; return the files."""
    p = phenotype(genome)
    out_dir.mkdir(parents=True, exist_ok=True)
    by_step = {b.step: b for b in p.bricks}
    written: list[Path] = []
    images: list[tuple[int, str]] = []
    for level in p.levels:
        name = f"level-{level}.png"
        label = f"{genome.species} {genome.name}" if genome.name else genome.species
        draw_level(p, level, out_dir / name, f"{label} - level {level} (top view, front up)")
        images.append((level, name))
        written.append(out_dir / name)
    n_left = sum(1 for b in p.bricks if b.half == "left")
    lines = [f"# Build guide: {genome.species} {genome.name or ''}".rstrip(), ""]
    if source:
        lines += [f"From `{source}`.", ""]
    lines += ["Build the chassis first (two driven wheels, dolly tail, 8 x 16 x 6 cm box, 28 x 16 peg "
              "plane on top; plane rows 1-16 run front to rear, columns 1-28 from the robot's left "
              "to its right). Then place the bricks in order, then the sensors (they need the "
              "sensor board cabling, so they go on last). Each brick's box on the pictures carries "
              "its step number; lower levels are drawn in grey.", "", "## Bill of materials", ""]
    lines += [f"- {count} x {part}" for part, count in p.bill_of_materials().items()]
    lines += ["", f"## Bricks ({len(p.unique_bricks)} to build)", ""]
    lines += [f"Steps 1-{n_left} are the left half; steps {n_left + 1}-{len(p.bricks)} mirror them on "
              "the right half.", ""]
    lines += [f"{b.step}. {brick_step_text(b, by_step)}" for b in p.bricks]
    if p.conflicts:
        pairs: dict[tuple[int, int, int], int] = {}
        for a, b, lvl, _ in p.conflicts:
            pairs[(a, b, lvl)] = pairs.get((a, b, lvl), 0) + 1
        lines += ["", "## Warnings", ""]
        lines += [f"- bricks {a} and {b} claim {n} common cell(s) on level {lvl}: build brick {a}; "
                  f"brick {b} cannot sit there as specified (the simulator lets them overlap)."
                  for (a, b, lvl), n in pairs.items()]
    lines += ["", "## Sensors", ""]
    lines += [f"- {sensor_step_text(s, by_step)}" for s in p.sensors]
    lines += ["", "## Pictures", ""]
    lines += [f"![level {lvl}]({name})" for lvl, name in images]
    md = "\n".join(lines) + "\n"
    (out_dir / "guide.md").write_text(md, encoding="utf-8")
    written.append(out_dir / "guide.md")
    body = []
    for line in lines:
        if line.startswith("# "):
            body.append(f"<h1>{html.escape(line[2:])}</h1>")
        elif line.startswith("## "):
            body.append(f"<h2>{html.escape(line[3:])}</h2>")
        elif line.startswith("!["):
            name = line[line.index("(") + 1:-1]
            body.append(f'<p><img src="{html.escape(name)}" alt="{html.escape(name)}" width="760"></p>')
        elif line:
            body.append(f"<p>{html.escape(line)}</p>")
    page = ("<!DOCTYPE html><html><head><meta charset='utf-8'><title>Build guide</title>"
            "<style>body{font-family:sans-serif;max-width:60em;margin:2em auto}p{margin:.3em 0}</style>"
            "</head><body>" + "\n".join(body) + "</body></html>\n")
    (out_dir / "index.html").write_text(page, encoding="utf-8")
    written.append(out_dir / "index.html")
    return written
