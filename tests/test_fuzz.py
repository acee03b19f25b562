"""Fuzzing at small size in the default suite (`make fuzz` runs 10,000 cases per kind).

Truth: the contract that every bad input is refused with the project's own one-line error
(sim.errors.GapbenchError) and never a traceback; inputs are the real files in tests/data and
the shipped profiles, mutated (tests/fuzzing.py)."""

from __future__ import annotations

import random
import subprocess
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from firmware_cpl.host import BoardLink, UploadError
from tests import fuzzing as F

from .conftest import gapbench_cmd, stop_process

SEEDS = F.seeds()
FAST = settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow],
                derandomize=True)


def test_the_seeds_themselves_are_accepted():
    for kind, target in F.TARGETS.items():
        for s in SEEDS[kind]:
            target(s)


@pytest.mark.parametrize("kind", sorted(F.TARGETS))
@FAST
@given(rnd=st.randoms(use_true_random=False))
def test_mutated_inputs_are_refused_cleanly(kind, rnd: random.Random):
    data = F.mutate(rnd.choice(SEEDS[kind]), rnd)
    assert F.run_case(F.TARGETS[kind], data) is None


@pytest.fixture(scope="module")
def seed_recording(tmp_path_factory):
    return F.seed_recording(tmp_path_factory.mktemp("fuzz"))


@pytest.mark.parametrize("which", F.RECORDING_FILES)
@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.function_scoped_fixture],
          derandomize=True)
@given(rnd=st.randoms(use_true_random=False))
def test_mutated_recordings_are_refused_cleanly(seed_recording, which, rnd: random.Random):
    data = F.mutate((seed_recording / which).read_bytes(), rnd)
    assert F.run_case(lambda d: F.recording_target(d, which, seed_recording), data) is None


def test_known_crashers_are_one_line_errors():
    """The inputs that used to crash (issue 19's fuzz run), each refused with a project error."""
    from firmware_cpl.errors import CplError
    from sim.envelope import EnvelopeError, parse_envelope
    from sim.genome.errors import GenotypeError
    from sim.genome.xmlio import parse_genome

    xml = SEEDS["genome"][0].replace(b'threshold="', b'threshold="' + b"9" * 5001, 1)
    with pytest.raises(GenotypeError, match="characters"):
        parse_genome(xml)
    env = SEEDS["envelope"][0]
    for bad, what in ((b"[" * 3000, "nested deeper"), (b"1" + b"0" * 400, "characters"), (b"\xff\xfe", "UTF-8"),
                      (b"1e999", "out of range")):
        with pytest.raises(EnvelopeError, match=what):
            parse_envelope(env.replace(b'"estimate": 0.1', b'"estimate": ' + bad, 1))
    from firmware_cpl.syntax import parse
    with pytest.raises(CplError, match="nested deeper"):
        parse("(team T (config {x} (fact (int (MUL 100)))) (cp main () (env (local (int (x 0)))) (setf x "
              + "(+ 1 " * 3000 + "1" + ")" * 3000 + ")))")


def test_the_board_process_survives_hostile_lines_and_programs():
    """A real board process on a pty: garbage lines, oversize lines, non-UTF-8 bytes and a program
    nested 2000 deep (which used to kill it) are answered, the program refused with ERR COMPILE,
    and the board still answers INFO afterwards."""
    proc = subprocess.Popen(gapbench_cmd() + ["board", "serve", "--pty"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        url = proc.stdout.readline().strip()
        with BoardLink(url, timeout=1.0) as link:  # a hostile host that never reads an answer
            rnd = random.Random(7)
            for _ in range(200):
                line = F.mutate(rnd.choice(SEEDS["protocol"]), rnd)
                link.port.write(line[:6000] + b"\n")
            link.port.write(b"\xff\xfe\x00garbage\n" + b"A" * 10000 + b"\n")
            link.port.timeout = 0.3
            end = time.monotonic() + 5
            while link.port.read(65536) and time.monotonic() < end:
                pass  # until the board has answered everything
        with BoardLink(url, timeout=1.0) as link:  # the next host finds a board that answers
            deep = ("(team T (config {x} (fact (int (MUL 100)))) (cp main () (env (local (int (x 0)))) (setf x "
                    + "(+ 1 " * 2000 + "1" + ")" * 2000 + ") (send main 1)))").encode()
            with pytest.raises(UploadError, match="nested deeper"):
                link.upload(deep)
            state, stored, _ = link.info()
            assert state in ("idle", "upload") and stored is None
        assert proc.poll() is None
    finally:
        stop_process(proc)
