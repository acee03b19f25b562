"""The XML genome: model, reading/validation/writing, random genomes, mirroring, operators."""

from sim.genome.errors import GenotypeError
from sim.genome.generate import network_inputs, random_controller, random_genome
from sim.genome.mirror import mirror, mirrored_sensor_id
from sim.genome.model import (
    GENOTYPE_FORMAT,
    PHENOTYPE_FORMAT,
    Brick,
    BrickConnection,
    ChassisConnection,
    Controller,
    Genome,
    HiddenNode,
    OutputNode,
    Sensor,
    SensorConnection,
    brick_count,
    iter_bricks,
    iter_sensors,
)
from sim.genome.operators import MutationConfig, add_brick, crossover, mutate, offspring, remove_brick
from sim.genome.xmlio import genome_to_xml, parse_genome, read_genome, write_genome

__all__ = [
    "GENOTYPE_FORMAT", "PHENOTYPE_FORMAT", "Brick", "BrickConnection", "ChassisConnection",
    "Controller", "Genome", "GenotypeError", "HiddenNode", "MutationConfig", "OutputNode",
    "Sensor", "SensorConnection", "add_brick", "brick_count", "crossover", "genome_to_xml",
    "iter_bricks", "iter_sensors", "mirror", "mirrored_sensor_id", "mutate", "network_inputs",
    "offspring", "parse_genome", "random_controller", "random_genome", "read_genome",
    "remove_brick", "write_genome",
]
