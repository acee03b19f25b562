"""Phenotype geometry: placements per the spec, mirroring, sensor directions (Table 3.7)."""
# ruff: noqa: E501

from __future__ import annotations

import numpy as np
import pytest

from sim.chassis import WHEEL_BASE_CM, cell_center_xy
from sim.genome import mirror, parse_genome, random_genome
from sim.phenotype import brick_cells, phenotype, sensor_yaw_deg

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)


def doc(brick_xml: str, extra: str = "") -> bytes:
    hidden = "".join(
        f'<Hidden name="H{j}" threshold="0">' + "".join(
            f'<Input from="{n}" weight="0"/>' for n in
            ("IR1", "IR2", "IR3", "IR4", "Brush1", "Brush2", "Brush3", "Brush4", "Hall")) + "</Hidden>"
        for j in range(2))
    outs = "".join(f'<Output name="{o}" lowerThreshold="0" upperThreshold="0">'
                   '<Input from="H0" weight="0"/><Input from="H1" weight="0"/></Output>' for o in ("left", "right"))
    return (f'<Agent species="prey"><Chassis>{brick_xml}{extra}</Chassis>'
            f"<Controller>{hidden}{outs}</Controller></Agent>").encode()


SENSORS_ON_X = """
<ChassisConnection row="4" column="6"><Brick size="6" orientation="X"><ParentConnection peg="4"/>
  <BrickConnection peg="6" orientation="Above"><Brick size="6" orientation="Y"><ParentConnection peg="2"/>
    <SensorConnection peg="3"><Sensor type="IR" id="IR1" orientation="forward"><ParentConnection peg="3"/></Sensor></SensorConnection>
  </Brick></BrickConnection>
  <SensorConnection peg="1"><Sensor type="IR" id="IR2" orientation="forward"><ParentConnection peg="1"/></Sensor></SensorConnection>
  <SensorConnection peg="2"><Sensor type="Brush" id="Brush1" orientation="backward"><ParentConnection peg="6"/></Sensor></SensorConnection>
  <SensorConnection peg="2"><Sensor type="Brush" id="Brush2" orientation="forward"><ParentConnection peg="6"/></Sensor></SensorConnection>
</Brick></ChassisConnection>"""


def test_spec_example_placement():
    p = phenotype(parse_genome(doc(SENSORS_ON_X)))
    first, child = p.bricks[0], p.bricks[1]
    # X brick, peg 4 on (4, 6): columns 6-4+1 .. 6-4+6 = 3..8 on row 4.
    assert first.cells == tuple((4, c) for c in range(3, 9)) and first.level == 1
    # Its peg 6 is (4, 8); the Y child's peg 2 sits there: rows 4+2-1=5 down to 4+2-6=0.
    assert child.on_cell == (4, 8) and child.level == 2
    assert child.cells == tuple((r, 8) for r in (5, 4, 3, 2, 1, 0))
    assert child.box[0][2] == first.box[1][2]  # stacked directly on top


def test_sensor_directions_follow_table_3_7_and_mirror_keeps_outward_sense():
    p = phenotype(parse_genome(doc(SENSORS_ON_X)))
    assert p.sensor("IR1").yaw_deg == 90.0     # Y parent, forward = outward (left half: +y)
    assert p.sensor("IR3").yaw_deg == -90.0    # its mirror: outward on the right half
    assert p.sensor("IR2").yaw_deg == 0.0      # X parent, forward
    assert p.sensor("IR4").yaw_deg == 0.0
    assert p.sensor("Brush1").yaw_deg == 180.0  # X parent, backward
    assert sensor_yaw_deg("Y", "backward", "left") == -90.0   # inward
    assert sensor_yaw_deg("Y", "backward", "right") == 90.0


def test_sensor_sits_on_base_centre_one_level_above_its_brick():
    p = phenotype(parse_genome(doc(SENSORS_ON_X)))
    ir1 = p.sensor("IR1")
    # Base (parallel to the Y host) with its peg 3 over host peg 3 = cell (3, 8):
    # rows 3+3-1=5 .. 3+3-6=0; centre row 2.5.
    assert ir1.base_cells == tuple((r, 8) for r in (5, 4, 3, 2, 1, 0)) and ir1.base_level == 3
    assert ir1.position[:2] == pytest.approx(cell_center_xy(2.5, 8))
    brush = p.sensor("Brush1")
    (x0, y0), (x1, y1) = brush.brush_segment
    assert x1 - x0 == pytest.approx(-20.0) and y1 == pytest.approx(y0)


def test_mirror_reflects_every_brick_across_the_median():
    g = random_genome(np.random.default_rng(9), "predator")
    p = phenotype(g)
    left = [b for b in p.bricks if b.half == "left"]
    right = [b for b in p.bricks if b.half == "right"]
    assert len(left) == len(right)
    for a, b in zip(left, right):
        assert sorted(b.cells) == sorted((r, 29 - c) for r, c in a.cells)
        assert b.box[0][1] == pytest.approx(-a.box[1][1]) and b.box[1][1] == pytest.approx(-a.box[0][1])
    for sid, mid in (("IR1", "IR3"), ("IR2", "IR4"), ("Brush1", "Brush3"), ("Brush2", "Brush4")):
        s, m = p.sensor(sid), p.sensor(mid)
        assert m.position[0] == pytest.approx(s.position[0])
        assert m.position[1] == pytest.approx(-s.position[1])
        assert m.direction[1] == pytest.approx(-s.direction[1])
    assert phenotype(mirror(g)) == p


def test_right_half_x_indexing_is_reversed():
    assert brick_cells(4, "X", "left", 1, (1, 10)) == ((1, 10), (1, 11), (1, 12), (1, 13))
    assert brick_cells(4, "X", "right", 1, (1, 19)) == ((1, 19), (1, 18), (1, 17), (1, 16))


def test_identical_bricks_are_built_once_and_clashes_reported():
    twice = SENSORS_ON_X + """<ChassisConnection row="4" column="6"><Brick size="6" orientation="X">
      <ParentConnection peg="4"/></Brick></ChassisConnection>
      <ChassisConnection row="2" column="5"><Brick size="4" orientation="Y">
      <ParentConnection peg="4"/></Brick></ChassisConnection>"""
    p = phenotype(parse_genome(doc(twice)))
    dup = [b for b in p.bricks if b.duplicate_of is not None]
    assert [b.duplicate_of for b in dup if b.half == "left"] == [1]
    assert p.bill_of_materials()["brick 1x6"] == 4  # 3 left-half uniques minus the copy, mirrored
    assert any(a == 1 and lvl == 1 for a, _, lvl, _ in p.conflicts)  # the Y brick crosses row 4


def test_footprint_contains_chassis_and_every_brick_corner():
    g = random_genome(np.random.default_rng(4), "prey")
    p = phenotype(g)
    poly = np.array(p.footprint)

    def inside(x, y):
        n = len(poly)
        for i in range(n):
            (ax, ay), (bx, by) = poly[i], poly[(i + 1) % n]
            if (bx - ax) * (y - ay) - (by - ay) * (x - ax) < -1e-9:
                return False
        return True

    for b in p.bricks:
        (x0, y0, _), (x1, y1, _) = b.box
        assert inside(x0, y0) and inside(x1, y1) and inside(x0, y1) and inside(x1, y0)
    assert inside(0, WHEEL_BASE_CM / 2) and inside(-17, 0)
    (lo, hi) = p.bbox
    assert lo[0] <= -17 and hi[2] >= 11
