"""Read, validate and write genotype (and mirrored phenotype) XML documents with lxml."""

from __future__ import annotations

import math
import re
from pathlib import Path

from lxml import etree

from sim.chassis import BRICK_SIZES, HALF_COLUMNS, PLANE_COLUMNS, PLANE_ROWS, SENSOR_BASE_SIZE
from sim.files import write_atomic
from sim.genome.errors import GenotypeError, describe
from sim.genome.model import (
    ALL_SENSOR_IDS,
    GENOTYPE_FORMAT,
    HALVES,
    INPUT_NAMES,
    LEFT_SENSOR_IDS,
    ORIENTATIONS,
    OUTPUT_NAMES,
    PHENOTYPE_FORMAT,
    SENSOR_ORIENTATIONS,
    SENSOR_TYPES,
    SIDES_OF_PARENT,
    SPECIES,
    THRESHOLD_RANGE,
    WEIGHT_RANGE,
    Brick,
    BrickConnection,
    ChassisConnection,
    Controller,
    Genome,
    HiddenNode,
    OutputNode,
    Sensor,
    SensorConnection,
    sensor_type_of,
)

KNOWN_FORMATS = (GENOTYPE_FORMAT, PHENOTYPE_FORMAT)
_INT_RE = re.compile(r"^\s*[+-]?\d+\s*$")
_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_REPEATED = {"ChassisConnection", "BrickConnection", "SensorConnection", "Hidden", "Output", "Input"}


class _Reader:
    """Walks one document, collecting every problem instead of stopping at the first."""

    def __init__(self, source: str):
        self.source = source
        self.problems: list[str] = []

    # -- helpers ---------------------------------------------------------------------
    def path(self, el: etree._Element) -> str:
        parts: list[str] = []
        node: etree._Element | None = el
        while node is not None:
            tag = str(node.tag)
            parent = node.getparent()
            if parent is not None and tag in _REPEATED:
                same = [c for c in parent if c.tag == tag]
                parts.append(f"{tag}[{same.index(node) + 1}]")
            else:
                parts.append(tag)
            node = parent
        return "/" + "/".join(reversed(parts))

    def problem(self, el: etree._Element, attr: str | None, value: object, reason: str) -> None:
        self.problems.append(describe(self.source, self.path(el), attr, value, reason))

    def int_attr(self, el: etree._Element, attr: str, lo: int, hi: int) -> int:
        raw = el.get(attr)
        if raw is None:
            self.problem(el, attr, None, "required attribute is missing")
            return lo
        if not _INT_RE.match(raw) or len(raw) > 20:
            self.problem(el, attr, raw[:40], "must be an integer" if len(raw) <= 20 else
                         f"an integer of {len(raw)} characters (at most 20)")
            return lo
        value = int(raw)
        if not lo <= value <= hi:
            self.problem(el, attr, raw, f"must be in {lo}..{hi}")
            return min(max(value, lo), hi)
        return value

    def float_attr(self, el: etree._Element, attr: str, lo: float, hi: float) -> float:
        raw = el.get(attr)
        if raw is None:
            self.problem(el, attr, None, "required attribute is missing")
            return 0.0
        if len(raw) > 40:
            self.problem(el, attr, raw[:40], f"a number of {len(raw)} characters (at most 40)")
            return 0.0
        try:
            value = float(raw)
        except ValueError:
            self.problem(el, attr, raw, "must be a number")
            return 0.0
        if not math.isfinite(value):
            self.problem(el, attr, raw, "must be a finite number")
            return 0.0
        if not lo <= value <= hi:
            self.problem(el, attr, raw, f"must be in [{lo:g}, {hi:g}]")
            return min(max(value, lo), hi)
        return value

    def choice_attr(self, el: etree._Element, attr: str, choices: tuple[str, ...]) -> str:
        raw = el.get(attr)
        if raw is None:
            self.problem(el, attr, None, "required attribute is missing")
            return choices[0]
        if raw not in choices:
            self.problem(el, attr, raw, "must be one of " + ", ".join(choices))
            return choices[0]
        return raw

    def children(self, el: etree._Element, allowed: tuple[str, ...]) -> list[etree._Element]:
        out = []
        for child in el:
            if not isinstance(child.tag, str):
                continue  # comments, processing instructions
            if child.tag not in allowed:
                self.problem(child, None, None,
                             f"unexpected element <{child.tag}> (allowed here: {', '.join(allowed)})")
                continue
            out.append(child)
        return out

    def single(self, el: etree._Element, tag: str, allowed: tuple[str, ...]) -> etree._Element | None:
        found = [c for c in self.children(el, allowed) if c.tag == tag]
        if not found:
            self.problem(el, None, None, f"missing required element <{tag}>")
            return None
        if len(found) > 1:
            self.problem(found[1], None, None, f"element <{tag}> may appear only once here")
        return found[0]

    # -- body ------------------------------------------------------------------------
    def brick(self, el: etree._Element) -> Brick:
        size = self.choice_attr(el, "size", tuple(str(s) for s in BRICK_SIZES))
        orientation = self.choice_attr(el, "orientation", ORIENTATIONS)
        n = int(size)
        allowed = ("ParentConnection", "BrickConnection", "SensorConnection")
        kids = self.children(el, allowed)
        parents = [k for k in kids if k.tag == "ParentConnection"]
        parent_peg = 1
        if not parents:
            self.problem(el, None, None, "missing required element <ParentConnection>")
        else:
            if len(parents) > 1:
                self.problem(parents[1], None, None, "element <ParentConnection> may appear only once here")
            parent_peg = self.int_attr(parents[0], "peg", 1, n)
        children: list[BrickConnection] = []
        sensors: list[SensorConnection] = []
        for k in kids:
            if k.tag == "BrickConnection":
                peg = self.int_attr(k, "peg", 1, n)
                side = self.choice_attr(k, "orientation", SIDES_OF_PARENT)
                inner = self.single(k, "Brick", ("Brick",))
                if inner is not None:
                    children.append(BrickConnection(peg=peg, side=side, brick=self.brick(inner)))
            elif k.tag == "SensorConnection":
                peg = self.int_attr(k, "peg", 1, n)
                sel = self.single(k, "Sensor", ("Sensor",))
                if sel is not None:
                    sensors.append(SensorConnection(peg=peg, sensor=self.sensor(sel)))
        return Brick(size=n, orientation=orientation, parent_peg=parent_peg,
                     children=tuple(children), sensors=tuple(sensors))

    def sensor(self, el: etree._Element) -> Sensor:
        stype = self.choice_attr(el, "type", SENSOR_TYPES)
        sid = self.choice_attr(el, "id", ALL_SENSOR_IDS)
        if el.get("type") in SENSOR_TYPES and el.get("id") in ALL_SENSOR_IDS and sensor_type_of(sid) != stype:
            self.problem(el, "id", sid, f"is not a sensor of type {stype}")
        orientation = self.choice_attr(el, "orientation", SENSOR_ORIENTATIONS)
        pc = self.single(el, "ParentConnection", ("ParentConnection",))
        base_peg = self.int_attr(pc, "peg", 1, SENSOR_BASE_SIZE) if pc is not None else 1
        return Sensor(type=stype, id=sid, orientation=orientation, base_peg=base_peg)

    def chassis(self, el: etree._Element, phenotype: bool) -> tuple[ChassisConnection, ...]:
        out: list[ChassisConnection] = []
        for cc in self.children(el, ("ChassisConnection",)):
            row = self.int_attr(cc, "row", 1, PLANE_ROWS)
            if phenotype:
                half = self.choice_attr(cc, "half", HALVES)
                lo, hi = (1, HALF_COLUMNS) if half == "left" else (HALF_COLUMNS + 1, PLANE_COLUMNS)
                column = self.int_attr(cc, "column", lo, hi)
            else:
                half = "left"
                column = self.int_attr(cc, "column", 1, HALF_COLUMNS)
            inner = self.single(cc, "Brick", ("Brick",))
            if inner is not None:
                out.append(ChassisConnection(row=row, column=column, half=half, brick=self.brick(inner)))
        if not out:
            self.problem(el, None, None, "the chassis carries no brick (sensors need one)")
        return tuple(out)

    def check_sensors(self, root: etree._Element, phenotype: bool) -> None:
        seen: dict[str, etree._Element] = {}
        for cc in root.iter("ChassisConnection"):
            half = cc.get("half", "left") if phenotype else "left"
            for sel in cc.iter("Sensor"):
                sid = sel.get("id")
                if sid is None or sid not in ALL_SENSOR_IDS:
                    continue
                if sid in seen:
                    self.problem(sel, "id", sid, "sensor id used more than once")
                seen[sid] = sel
                if not phenotype and sid not in LEFT_SENSOR_IDS:
                    self.problem(sel, "id", sid,
                                 "a genotype carries only the left half: " + ", ".join(LEFT_SENSOR_IDS))
                elif phenotype and half in HALVES and (sid in LEFT_SENSOR_IDS) != (half == "left"):
                    self.problem(sel, "id", sid, f"sensor does not belong on the {half} half")
        wanted = ALL_SENSOR_IDS if phenotype else LEFT_SENSOR_IDS
        missing = [s for s in wanted if s not in seen]
        if missing:
            self.problem(root, None, None, "missing sensor(s): " + ", ".join(missing))

    # -- controller --------------------------------------------------------------------
    def weights(self, el: etree._Element, known: tuple[str, ...]) -> tuple[tuple[str, float], ...]:
        out: list[tuple[str, float]] = []
        seen: set[str] = set()
        for inp in self.children(el, ("Input",)):
            src = inp.get("from")
            weight = self.float_attr(inp, "weight", *WEIGHT_RANGE)
            if src is None:
                self.problem(inp, "from", None, "required attribute is missing")
                continue
            if src not in known:
                self.problem(inp, "from", src, "unknown node (known: " + ", ".join(known) + ")")
                continue
            if src in seen:
                self.problem(inp, "from", src, "input listed more than once in this node")
                continue
            seen.add(src)
            out.append((src, weight))
        return tuple(out)

    def controller(self, el: etree._Element) -> Controller:
        kids = self.children(el, ("Hidden", "Output"))
        hidden: list[HiddenNode] = []
        hidden_els = [k for k in kids if k.tag == "Hidden"]
        names: set[str] = set()
        for h in hidden_els:
            name = h.get("name")
            if name is None:
                self.problem(h, "name", None, "required attribute is missing")
                name = f"_H{len(hidden)}"
            elif not _NAME_RE.match(name) or name in INPUT_NAMES or name in OUTPUT_NAMES:
                self.problem(h, "name", name, "must be an identifier distinct from input and output names")
            elif name in names:
                self.problem(h, "name", name, "hidden node name used more than once")
            names.add(name)
            threshold = self.float_attr(h, "threshold", *THRESHOLD_RANGE)
            hidden.append(HiddenNode(name=name, threshold=threshold, weights=self.weights(h, INPUT_NAMES)))
        if not hidden:
            self.problem(el, None, None, "the controller has no <Hidden> node")
        else:
            first = {n for n, _ in hidden[0].weights}
            if not first:
                self.problem(hidden_els[0], None, None, "hidden node has no <Input>")
            for h_el, node in zip(hidden_els[1:], hidden[1:]):
                got = {n for n, _ in node.weights}
                if got != first:
                    diff = sorted(first ^ got, key=INPUT_NAMES.index)
                    self.problem(h_el, None, None,
                                 "inputs differ from the first hidden node's: " + ", ".join(diff))
        outputs: list[OutputNode] = []
        hidden_names = tuple(n.name for n in hidden)
        for o in (k for k in kids if k.tag == "Output"):
            name = self.choice_attr(o, "name", OUTPUT_NAMES)
            inf = float("inf")
            lower = self.float_attr(o, "lowerThreshold", -inf, inf)
            upper = self.float_attr(o, "upperThreshold", -inf, inf)
            if lower > upper:
                self.problem(o, "lowerThreshold", o.get("lowerThreshold"),
                             f"must not exceed upperThreshold ({o.get('upperThreshold')})")
            if any(node.name == name for node in outputs):
                self.problem(o, "name", name, "output node listed more than once")
            ws = self.weights(o, hidden_names)
            missing = [n for n in hidden_names if n not in {w for w, _ in ws}]
            if missing:
                self.problem(o, None, None, "missing <Input> from hidden node(s): " + ", ".join(missing))
            outputs.append(OutputNode(name=name, lower=lower, upper=upper, weights=ws))
        for name in OUTPUT_NAMES:
            if not any(node.name == name for node in outputs):
                self.problem(el, None, None, f"missing <Output name=\"{name}\">")
        return Controller(hidden=tuple(hidden), outputs=tuple(outputs))

    # -- document ----------------------------------------------------------------------
    def document(self, root: etree._Element) -> Genome:
        if root.tag != "Agent":
            self.problem(root, None, None, f"root element must be <Agent>, not <{root.tag}>")
            raise GenotypeError(self.problems)
        fmt = root.get("format", GENOTYPE_FORMAT)
        if fmt not in KNOWN_FORMATS:
            self.problem(root, "format", fmt, "unknown format (known: " + ", ".join(KNOWN_FORMATS) + ")")
            raise GenotypeError(self.problems)
        phenotype = fmt == PHENOTYPE_FORMAT
        n_el = sum(1 for _ in root.iter())
        if n_el > MAX_ELEMENTS:  # before any building: a document this size is no robot
            self.problem(root, None, None, f"{n_el} elements (at most {MAX_ELEMENTS}): not a robot's genotype")
            raise GenotypeError(self.problems)
        species = self.choice_attr(root, "species", SPECIES)
        name = root.get("name")
        self.children(root, ("Chassis", "Controller"))  # report strangers once
        kids = [c for c in root if isinstance(c.tag, str) and c.tag in ("Chassis", "Controller")]
        ch = [c for c in kids if c.tag == "Chassis"]
        co = [c for c in kids if c.tag == "Controller"]
        for tag, found in (("Chassis", ch), ("Controller", co)):
            if not found:
                self.problem(root, None, None, f"missing required element <{tag}>")
            elif len(found) > 1:
                self.problem(found[1], None, None, f"element <{tag}> may appear only once here")
        chassis = self.chassis(ch[0], phenotype) if ch else ()
        self.check_sensors(root, phenotype)
        controller = self.controller(co[0]) if co else Controller(hidden=(), outputs=())
        if self.problems:
            raise GenotypeError(self.problems)
        return Genome(species=species, chassis=chassis, controller=controller, name=name, format=fmt)


MAX_ELEMENTS = 5000  # the thesis's robots have ~100; the evolver caps bodies at 40 bricks


def _parser() -> etree.XMLParser:
    return etree.XMLParser(resolve_entities=False, no_network=True, remove_blank_text=True,
                           huge_tree=False, load_dtd=False)


def parse_genome(data: bytes | str, source: str = "<string>") -> Genome:
    """Parse and validate a document.

    Args:
        data: the XML text.
        source: the name used in error messages (usually the file path).

    Raises:
        GenotypeError: with one line per problem.
    """
    if isinstance(data, str):
        data = data.encode("utf-8")
    try:
        root = etree.fromstring(data, _parser())
    except etree.XMLSyntaxError as exc:
        line = getattr(exc, "lineno", None) or "?"
        msg = str(exc.msg if hasattr(exc, "msg") else exc).splitlines()[0]
        raise GenotypeError([f"{source}:{line}: not well-formed XML: {msg}"]) from None
    return _Reader(source).document(root)


def read_genome(path: str | Path) -> Genome:
    """Read and validate a genotype or phenotype file.

    Raises:
        GenotypeError: naming the file, element path, attribute and value of each problem.
    """
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise GenotypeError([f"{p}: cannot read file: {exc.strerror or exc}"]) from None
    return parse_genome(data, str(p))


def _fmt(value: float) -> str:
    return repr(float(value))


def _brick_el(brick: Brick) -> etree._Element:
    el = etree.Element("Brick", size=str(brick.size), orientation=brick.orientation)
    etree.SubElement(el, "ParentConnection", peg=str(brick.parent_peg))
    for conn in brick.children:
        bc = etree.SubElement(el, "BrickConnection", peg=str(conn.peg), orientation=conn.side)
        bc.append(_brick_el(conn.brick))
    for sc in brick.sensors:
        s_el = etree.SubElement(el, "SensorConnection", peg=str(sc.peg))
        sen = etree.SubElement(s_el, "Sensor", type=sc.sensor.type, id=sc.sensor.id,
                               orientation=sc.sensor.orientation)
        etree.SubElement(sen, "ParentConnection", peg=str(sc.sensor.base_peg))
    return el


def genome_to_element(genome: Genome) -> etree._Element:
    """The document as an lxml element tree."""
    root = etree.Element("Agent", format=genome.format, species=genome.species)
    if genome.name is not None:
        root.set("name", genome.name)
    chassis = etree.SubElement(root, "Chassis")
    for cc in genome.chassis:
        attrs = {"row": str(cc.row), "column": str(cc.column)}
        if genome.is_phenotype:
            attrs["half"] = cc.half
        el = etree.SubElement(chassis, "ChassisConnection", attrs)
        el.append(_brick_el(cc.brick))
    ctrl = etree.SubElement(root, "Controller")
    for h in genome.controller.hidden:
        h_el = etree.SubElement(ctrl, "Hidden", name=h.name, threshold=_fmt(h.threshold))
        for src, w in h.weights:
            etree.SubElement(h_el, "Input", {"from": src, "weight": _fmt(w)})
    for o in genome.controller.outputs:
        o_el = etree.SubElement(ctrl, "Output", name=o.name, lowerThreshold=_fmt(o.lower),
                                upperThreshold=_fmt(o.upper))
        for src, w in o.weights:
            etree.SubElement(o_el, "Input", {"from": src, "weight": _fmt(w)})
    return root


def genome_to_xml(genome: Genome) -> bytes:
    """Stable, pretty-printed UTF-8 XML of the document.

    Written directly as text (the evolver writes thousands per minute); byte for byte what
    lxml's pretty printer makes of `genome_to_element` (tested).
    """
    out: list[str] = ["<?xml version='1.0' encoding='UTF-8'?>\n"]
    name = "" if genome.name is None else f' name="{_attr(genome.name)}"'
    out.append(f'<Agent format="{_attr(genome.format)}" species="{_attr(genome.species)}"{name}>\n')
    if genome.chassis:
        out.append("  <Chassis>\n")
        for cc in genome.chassis:
            half = f' half="{_attr(cc.half)}"' if genome.is_phenotype else ""
            out.append(f'    <ChassisConnection row="{cc.row}" column="{cc.column}"{half}>\n')
            _brick_text(cc.brick, "      ", out)
            out.append("    </ChassisConnection>\n")
        out.append("  </Chassis>\n")
    else:
        out.append("  <Chassis/>\n")
    ctrl = genome.controller
    if not ctrl.hidden and not ctrl.outputs:
        out.append("  <Controller/>\n")
    else:
        out.append("  <Controller>\n")
        for h in ctrl.hidden:
            _node_text("Hidden", f'name="{_attr(h.name)}" threshold="{_fmt(h.threshold)}"', h.weights, out)
        for o in ctrl.outputs:
            _node_text("Output", f'name="{_attr(o.name)}" lowerThreshold="{_fmt(o.lower)}" '
                       f'upperThreshold="{_fmt(o.upper)}"', o.weights, out)
        out.append("  </Controller>\n")
    out.append("</Agent>\n")
    return "".join(out).encode("utf-8")


_ESCAPES = {"&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "\n": "&#10;", "\r": "&#13;", "\t": "&#9;"}


def _attr(value: str) -> str:
    return "".join(_ESCAPES.get(ch, ch) for ch in value) if any(ch in _ESCAPES for ch in value) else value


def _node_text(tag: str, attrs: str, weights: tuple[tuple[str, float], ...], out: list[str]) -> None:
    if not weights:
        out.append(f"    <{tag} {attrs}/>\n")
        return
    out.append(f"    <{tag} {attrs}>\n")
    for src, w in weights:
        out.append(f'      <Input from="{_attr(src)}" weight="{_fmt(w)}"/>\n')
    out.append(f"    </{tag}>\n")


def _brick_text(brick: Brick, ind: str, out: list[str]) -> None:
    out.append(f'{ind}<Brick size="{brick.size}" orientation="{_attr(brick.orientation)}">\n')
    out.append(f'{ind}  <ParentConnection peg="{brick.parent_peg}"/>\n')
    for conn in brick.children:
        out.append(f'{ind}  <BrickConnection peg="{conn.peg}" orientation="{_attr(conn.side)}">\n')
        _brick_text(conn.brick, ind + "    ", out)
        out.append(f"{ind}  </BrickConnection>\n")
    for sc in brick.sensors:
        sen = sc.sensor
        out.append(f'{ind}  <SensorConnection peg="{sc.peg}">\n')
        out.append(f'{ind}    <Sensor type="{_attr(sen.type)}" id="{_attr(sen.id)}" '
                   f'orientation="{_attr(sen.orientation)}">\n')
        out.append(f'{ind}      <ParentConnection peg="{sen.base_peg}"/>\n')
        out.append(f"{ind}    </Sensor>\n")
        out.append(f"{ind}  </SensorConnection>\n")
    out.append(f"{ind}</Brick>\n")


def write_genome(genome: Genome, path: str | Path) -> None:
    """Write the document atomically (a temporary file renamed into place)."""
    write_atomic(path, genome_to_xml(genome))
