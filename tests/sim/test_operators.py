"""Genetic operators: every output is a valid genotype; rates, cascade and sensor rules hold."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sim.genome import (
    MutationConfig,
    add_brick,
    brick_count,
    crossover,
    genome_to_xml,
    iter_bricks,
    iter_sensors,
    mirror,
    mutate,
    offspring,
    parse_genome,
    random_genome,
    remove_brick,
)
from sim.genome.model import LEFT_SENSOR_IDS, get_brick

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)


def assert_valid(g):
    """Valid = the strict reader accepts its XML and reads back an equal genome."""
    assert parse_genome(genome_to_xml(g), "op-output") == g
    ids = sorted(sc.sensor.id for _, _, sc in iter_sensors(g))
    assert ids == sorted(LEFT_SENSOR_IDS)


OPS = st.sampled_from(["mutate", "mutate-local", "add", "remove", "cross", "offspring"])


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), ops=st.lists(OPS, min_size=20, max_size=60),
       rate=st.floats(0.0, 1.0))
def test_long_random_operator_sequences_only_produce_valid_genomes(seed, ops, rate):
    rng = np.random.default_rng(seed)
    pop = [random_genome(rng, "predator"), random_genome(rng, "predator", n_hidden=8, hall=False)]
    for op in ops:
        i = int(rng.integers(2))
        g = pop[i]
        if op == "mutate":
            g = mutate(g, rng, MutationConfig(rate=rate))
        elif op == "mutate-local":
            g = mutate(g, rng, MutationConfig(rate=rate, sensor_rule="local"))
        elif op == "add":
            g = add_brick(g, rng, max_bricks=40)
        elif op == "remove":
            g = remove_brick(g, rng)
        elif op == "offspring":
            g = offspring(g, rng, MutationConfig(rate=rate, add_brick_rate=0.5, remove_brick_rate=0.5))
        else:
            a, b = crossover(pop[0], pop[1], rng, float(rng.random()), float(rng.random()))
            assert_valid(a)
            assert_valid(b)
            pop = [a, b]
            continue
        assert_valid(g)
        pop[i] = g


def test_operators_do_not_modify_their_inputs_and_are_deterministic():
    g = random_genome(np.random.default_rng(1), "prey")
    before = genome_to_xml(g)
    a = mutate(g, np.random.default_rng(7), MutationConfig(rate=0.5))
    b = mutate(g, np.random.default_rng(7), MutationConfig(rate=0.5))
    assert a == b and a != g
    assert genome_to_xml(g) == before


def test_rate_zero_changes_nothing():
    g = random_genome(np.random.default_rng(2), "prey")
    assert mutate(g, np.random.default_rng(0), MutationConfig(rate=0.0)) == g


def test_mutation_rate_is_honoured_for_weights():
    g = random_genome(np.random.default_rng(3), "predator")
    rng = np.random.default_rng(4)
    changed = total = 0
    for _ in range(200):
        m = mutate(g, rng, MutationConfig(rate=0.05))
        for h0, h1 in zip(g.controller.hidden, m.controller.hidden):
            for (_, w0), (_, w1) in zip(h0.weights, h1.weights):
                total += 1
                changed += w0 != w1
    rate = changed / total  # 16200 Bernoulli(0.05) draws: sd ~ 0.0017
    assert 0.044 < rate < 0.056


def test_mutated_discrete_values_always_change_to_another_legal_value():
    g = random_genome(np.random.default_rng(5), "predator")
    m = mutate(g, np.random.default_rng(6), MutationConfig(rate=1.0))
    for c0, c1 in zip(g.chassis, m.chassis):
        assert c0.row != c1.row and c0.column != c1.column
        assert c0.brick.orientation != c1.brick.orientation
        assert c0.brick.size != c1.brick.size


def test_shrinking_a_brick_redraws_its_dependent_pegs():
    rng = np.random.default_rng(0)
    for seed in range(200):
        g = random_genome(np.random.default_rng(seed), "prey")
        m = mutate(g, rng, MutationConfig(rate=0.3))
        for _, b in iter_bricks(m):
            assert b.parent_peg <= b.size
            assert all(c.peg <= b.size for c in b.children)
            assert all(s.peg <= b.size for s in b.sensors)


def _host_of(g, sid):
    for addr, _, sc in iter_sensors(g):
        if sc.sensor.id == sid:
            return addr, sc
    raise KeyError(sid)


def test_local_sensor_rule_moves_only_to_parent_or_child_and_keeps_orientation():
    moves = 0
    for seed in range(300):
        g = random_genome(np.random.default_rng(seed), "predator")
        m = mutate(g, np.random.default_rng(seed + 1000), MutationConfig(rate=0.2, sensor_rule="local"))
        # Compare structure only when the body shape (addresses) is unchanged.
        if [a for a, _ in iter_bricks(g)] != [a for a, _ in iter_bricks(m)]:
            continue
        for sid in LEFT_SENSOR_IDS:
            a0, s0 = _host_of(g, sid)
            a1, s1 = _host_of(m, sid)
            assert s0.sensor.orientation == s1.sensor.orientation
            if a0 != a1:
                moves += 1
                assert a1 == a0[:-1] or a1[:-1] == a0, (a0, a1)
    assert moves > 10


def test_remove_brick_relocates_sensors_and_keeps_one_brick():
    rng = np.random.default_rng(11)
    g = random_genome(rng, "prey")
    for _ in range(50):
        g = remove_brick(g, rng)
        assert_valid(g)
    assert brick_count(g) == 1
    assert len(get_brick(g, (0,)).sensors) == 4


def test_add_brick_grows_by_one_until_the_cap():
    rng = np.random.default_rng(12)
    g = random_genome(rng, "prey")
    n = brick_count(g)
    g2 = add_brick(g, rng, max_bricks=100)
    assert brick_count(g2) == n + 1
    assert add_brick(g2, rng, max_bricks=n + 1) == g2


def test_crossover_sensor_repair_fitter_parent_wins():
    # Fitter parent b: wherever both copies of a sensor meet in child a, b's copy stays.
    wins = Counter()
    for seed in range(200):
        rng = np.random.default_rng(seed)
        a, b = random_genome(rng, "prey"), random_genome(rng, "prey")
        ca, cb = crossover(a, b, rng, fitness_a=0.0, fitness_b=1.0)
        assert_valid(ca)
        assert_valid(cb)
        assert ca.controller == a.controller and cb.controller == b.controller
        for sid in LEFT_SENSOR_IDS:
            sa = _host_of(a, sid)[1].sensor
            sb = _host_of(b, sid)[1].sensor
            got = _host_of(ca, sid)[1].sensor
            if sa != sb:
                wins["b" if got == sb else "a" if got == sa else "other"] += 1
    assert wins["b"] > 0 and wins["other"] == 0


def test_crossover_without_brick_connections_returns_parents():
    rng = np.random.default_rng(0)
    a = random_genome(rng, "prey", max_children=0)
    b = random_genome(rng, "prey")
    assert crossover(a, b, rng) == (a, b)


def test_operators_refuse_phenotypes():
    g = mirror(random_genome(np.random.default_rng(0), "prey"))
    with pytest.raises(ValueError, match="genotypes"):
        mutate(g, np.random.default_rng(0))


def test_random_genome_follows_thesis_initialisation():
    for seed in range(100):
        g = random_genome(np.random.default_rng(seed), "predator")
        assert 3 <= len(g.chassis) <= 6
        assert all(len(cc.brick.children) <= 2 for cc in g.chassis)
        assert all(1 <= cc.column <= 14 for cc in g.chassis)
        c = g.controller
        assert len(c.hidden) == 9 and len(c.inputs) == 9
        assert all(-2 <= w <= 2 for h in c.hidden for _, w in h.weights)
        assert all(-1 <= h.threshold <= 1 for h in c.hidden)
        assert all(o.lower <= o.upper for o in c.outputs)
    small = random_genome(np.random.default_rng(0), "prey", n_hidden=8, hall=False)
    assert len(small.controller.hidden) == 8 and "Hall" not in small.controller.inputs
