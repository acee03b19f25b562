"""Genotype XML: round trips, and every kind of bad document refused with path, attribute, value."""

from __future__ import annotations

import numpy as np
import pytest
from lxml import etree

from sim.genome import GenotypeError, genome_to_xml, mirror, parse_genome, random_genome, read_genome

from ..conftest import DATA

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)

EXAMPLE = (DATA / "example-predator.xml").read_bytes()


def test_example_file_is_valid_and_round_trips_byte_for_byte():
    g = read_genome(DATA / "example-predator.xml")
    assert g.species == "predator" and g.name == "example"
    assert genome_to_xml(g) == EXAMPLE
    assert parse_genome(genome_to_xml(g)) == g


@pytest.mark.parametrize("seed", range(20))
def test_random_genomes_round_trip_equal(seed):
    g = random_genome(np.random.default_rng(seed), "prey")
    assert parse_genome(genome_to_xml(g)) == g
    m = mirror(g)
    assert parse_genome(genome_to_xml(m)) == m


def test_missing_format_means_version_1():
    root = etree.fromstring(EXAMPLE)
    del root.attrib["format"]
    assert parse_genome(etree.tostring(root)).species == "predator"


def _edit(xpath: str, attr: str | None, value: str | None, *, remove: bool = False) -> bytes:
    root = etree.fromstring(EXAMPLE)
    el = root.xpath(xpath)[0]
    if remove:
        el.getparent().remove(el)
    elif value is None:
        del el.attrib[attr]
    else:
        el.set(attr, value)
    return etree.tostring(root)


BAD = [
    # (xpath, attribute, new value, expected path in message, expected fragment)
    ("/Agent", "format", "gapbench.genotype/9", "/Agent", "format='gapbench.genotype/9'"),
    ("/Agent", "species", "wolf", "/Agent", "species='wolf'"),
    ("/Agent/Chassis/ChassisConnection[2]", "row", "17", "/Agent/Chassis/ChassisConnection[2]", "row='17'"),
    ("/Agent/Chassis/ChassisConnection[2]", "row", "0", "/Agent/Chassis/ChassisConnection[2]", "row='0'"),
    ("/Agent/Chassis/ChassisConnection[3]", "column", "15", "/Agent/Chassis/ChassisConnection[3]",
     "column='15'"),
    ("/Agent/Chassis/ChassisConnection[1]", "column", "x", "/Agent/Chassis/ChassisConnection[1]",
     "must be an integer"),
    ("/Agent/Chassis/ChassisConnection[1]/Brick", "size", "7", "/Agent/Chassis/ChassisConnection[1]/Brick",
     "size='7'"),
    ("/Agent/Chassis/ChassisConnection[1]/Brick", "orientation", "Z",
     "/Agent/Chassis/ChassisConnection[1]/Brick", "orientation='Z'"),
    ("/Agent/Chassis/ChassisConnection[1]/Brick/ParentConnection", "peg", "13",
     "/Agent/Chassis/ChassisConnection[1]/Brick/ParentConnection", "peg='13'"),
    ("/Agent/Chassis/ChassisConnection[1]/Brick/BrickConnection[1]", "peg", "13",
     "/Agent/Chassis/ChassisConnection[1]/Brick/BrickConnection[1]", "peg='13'"),
    ("/Agent/Chassis/ChassisConnection[1]/Brick/BrickConnection[2]", "orientation", "Beside",
     "/Agent/Chassis/ChassisConnection[1]/Brick/BrickConnection[2]", "orientation='Beside'"),
    ("/Agent/Chassis/ChassisConnection[1]/Brick/BrickConnection[2]/Brick/SensorConnection[1]", "peg", "5",
     "/Agent/Chassis/ChassisConnection[1]/Brick/BrickConnection[2]/Brick/SensorConnection[1]", "peg='5'"),
    ("//Sensor[@id='IR1']", "type", "Brush", "/Sensor", "id='IR1'"),
    ("//Sensor[@id='IR1']", "orientation", "up", "/Sensor", "orientation='up'"),
    ("//Sensor[@id='IR1']/ParentConnection", "peg", "7", "/Sensor/ParentConnection", "peg='7'"),
    ("//Sensor[@id='IR2']", "id", "IR1", "/Sensor", "used more than once"),
    ("//Sensor[@id='IR2']", "id", "IR3", "/Sensor", "left half"),
    ("/Agent/Controller/Hidden[1]", "threshold", "1.5", "/Agent/Controller/Hidden[1]", "threshold='1.5'"),
    ("/Agent/Controller/Hidden[2]/Input[3]", "weight", "2.01", "/Agent/Controller/Hidden[2]/Input[3]",
     "weight='2.01'"),
    ("/Agent/Controller/Hidden[2]/Input[3]", "weight", "nan", "/Agent/Controller/Hidden[2]/Input[3]",
     "finite"),
    ("/Agent/Controller/Hidden[2]/Input[3]", "from", "IR9", "/Agent/Controller/Hidden[2]/Input[3]",
     "from='IR9'"),
    ("/Agent/Controller/Hidden[2]/Input[3]", "from", "IR1", "/Agent/Controller/Hidden[2]/Input[3]",
     "more than once"),
    ("/Agent/Controller/Output[1]", "lowerThreshold", "5", "/Agent/Controller/Output[1]",
     "lowerThreshold='5'"),
    ("/Agent/Controller/Output[2]/Input[1]", "from", "H42", "/Agent/Controller/Output[2]/Input[1]",
     "from='H42'"),
    ("/Agent/Controller/Output[2]", "name", "left", "/Agent/Controller/Output[2]", "more than once"),
]


@pytest.mark.parametrize(("xpath", "attr", "value", "path", "fragment"), BAD)
def test_bad_value_is_refused_naming_path_attribute_and_value(xpath, attr, value, path, fragment):
    with pytest.raises(GenotypeError) as info:
        parse_genome(_edit(xpath, attr, value), "bad.xml")
    text = "\n".join(info.value.problems)
    assert text.startswith("bad.xml: ")
    assert path in text
    assert fragment in text
    assert all("\n" not in p for p in info.value.problems)


@pytest.mark.parametrize(("xpath", "attr", "path", "fragment"), [
    ("/Agent/Chassis/ChassisConnection[2]", "row", "/Agent/Chassis/ChassisConnection[2]", "row=(missing)"),
    ("/Agent/Chassis/ChassisConnection[2]/Brick", "size", "/Agent/Chassis/ChassisConnection[2]/Brick",
     "size=(missing)"),
    ("/Agent/Controller/Hidden[4]", "threshold", "/Agent/Controller/Hidden[4]", "threshold=(missing)"),
])
def test_missing_attribute_is_refused(xpath, attr, path, fragment):
    with pytest.raises(GenotypeError) as info:
        parse_genome(_edit(xpath, attr, None), "bad.xml")
    assert path in str(info.value) and fragment in str(info.value)


@pytest.mark.parametrize(("xpath", "fragment"), [
    ("//Sensor[@id='Brush1']/..", "missing sensor(s): Brush1"),
    ("/Agent/Controller/Hidden[3]/Input[9]", "inputs differ"),
    ("/Agent/Controller/Output[1]/Input[2]", "missing <Input> from hidden node(s): H1"),
    ("/Agent/Controller/Output[2]", "missing <Output name=\"right\">"),
    ("/Agent/Chassis/ChassisConnection[1]/Brick/ParentConnection", "missing required element <ParentConnection>"),
])
def test_missing_element_is_refused(xpath, fragment):
    with pytest.raises(GenotypeError) as info:
        parse_genome(_edit(xpath, None, None, remove=True), "bad.xml")
    assert fragment in "\n".join(info.value.problems)


def test_not_well_formed_names_file_and_line():
    with pytest.raises(GenotypeError) as info:
        parse_genome(b"<Agent>\n<Chassis>\n</Agent>", "broken.xml")
    assert str(info.value).startswith("broken.xml:3: not well-formed XML")


def test_unknown_element_and_wrong_root_are_refused():
    root = etree.fromstring(EXAMPLE)
    etree.SubElement(root.find("Chassis/ChassisConnection/Brick"), "Brik")
    with pytest.raises(GenotypeError, match=r"ChassisConnection\[1\]/Brick/Brik: unexpected element"):
        parse_genome(etree.tostring(root), "x.xml")
    with pytest.raises(GenotypeError, match="root element must be <Agent>"):
        parse_genome(b"<Robot/>", "x.xml")


def test_several_problems_are_all_reported():
    bad = _edit("/Agent/Chassis/ChassisConnection[2]", "row", "99")
    root = etree.fromstring(bad)
    root.xpath("/Agent/Controller/Hidden[1]")[0].set("threshold", "-3")
    with pytest.raises(GenotypeError) as info:
        parse_genome(etree.tostring(root), "x.xml")
    assert len(info.value.problems) == 2


def test_phenotype_document_requires_all_eight_sensors_and_half():
    m = mirror(read_genome(DATA / "example-predator.xml"))
    root = etree.fromstring(genome_to_xml(m))
    assert root.get("format") == "gapbench.phenotype/1"
    right = root.xpath("//ChassisConnection[@half='right']")
    assert len(right) == len(root.xpath("//ChassisConnection")) // 2
    assert all(15 <= int(cc.get("column")) <= 28 for cc in right)
    sensor = root.xpath("//Sensor[@id='IR3']")[0]
    sensor.set("id", "IR1")
    with pytest.raises(GenotypeError) as info:
        parse_genome(etree.tostring(root), "m.xml")
    text = "\n".join(info.value.problems)
    assert "used more than once" in text and "missing sensor(s): IR3" in text


def test_unreadable_file_is_one_line(tmp_path):
    with pytest.raises(GenotypeError, match="cannot read file"):
        read_genome(tmp_path / "nope.xml")


def test_text_writer_matches_lxml_pretty_printing_byte_for_byte():
    import dataclasses

    import numpy as np
    from lxml import etree

    from sim.genome.generate import random_genome
    from sim.genome.mirror import mirror
    from sim.genome.operators import MutationConfig, offspring
    from sim.genome.xmlio import genome_to_element, genome_to_xml

    rng = np.random.default_rng(3)
    genomes = []
    for i in range(60):
        g = random_genome(rng, "predator" if i % 2 else "prey", n_hidden=int(rng.integers(1, 10)), hall=bool(i % 3))
        for _ in range(int(rng.integers(0, 4))):
            g = offspring(g, rng, MutationConfig(add_brick_rate=0.5))
        genomes += [g, mirror(g)]
    genomes.append(dataclasses.replace(genomes[0], name='a "b" & <c>\n\tx é'))
    for g in genomes:
        ref = etree.tostring(genome_to_element(g), pretty_print=True, xml_declaration=True, encoding="UTF-8")
        assert genome_to_xml(g) == ref
