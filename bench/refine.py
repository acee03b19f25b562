"""The refinement loop: recalibrate from every recording so far, measure how far the envelope
moved, and carry a run's last population on into the next round of evolution.

A round is: calibrate, evolve, contest trials on the bench, then calibrate again from all the
recordings (calibration scripts and contests alike: the fits take motor segments, IR and brush
events, and the control loop from whatever the robots did) and evolve on from the last
population with the new envelope. Where the loop converges, each round's envelope differs less
from the last one and the simulation foretells the bench at least as well.

`envelope_change` is the measure: for every aspect both envelopes fit, the change of its
estimate relative to the older interval's width (at least 5 % of the older estimate and a
resolution floor per unit, so that a point interval does not blow it up: 10 ms, 0.5 cm,
0.5 cm/s, 0.01 of a probability); the largest and the mean of those.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from calibration.report import envelope_rows
from sim.config import ContestConfig
from sim.envelope import Envelope, Interval

MIN_SCALE = 0.05  # of the older estimate, when its interval is narrower
# aspects an envelope may leave out, and the value their absence means (robots read as walls)
# what an envelope without an extension means (the beam: the contest set-up's default cone)
ABSENT_MEANS = {"ir.robot_factor": 1.0, "motor_speed_scale": 1.0, "ir.incidence_exponent": 0.0,
                "ir.beam_half_angle_deg": ContestConfig().ir_cone_half_angle_deg}


def _floor(name: str) -> float:
    """The smallest change that counts for an aspect, in its unit."""
    if "cm_s" in name or name.endswith("_cm"):
        return 0.5  # speeds (cm/s) and distances (cm)
    if name == "ir.incidence_exponent":
        return 0.1  # a power of the cosine
    if name.endswith("_deg"):
        return 1.0  # angles (deg)
    return 0.01  # times (s) and probabilities


def envelope_change(old: Envelope, new: Envelope) -> dict[str, Any]:
    """How far `new` moved from `old`: per aspect |new - old| / max(old width, 5 % of |old|, floor)."""
    a, b = dict(envelope_rows(old)), dict(envelope_rows(new))
    for name, value in ABSENT_MEANS.items():  # a first fit of one is a change from its absence
        for rows, other in ((a, b), (b, a)):
            if name in other and name not in rows:
                rows[name] = Interval.fixed(value)
    per = {}
    for name, iv in a.items():
        if name not in b:
            continue
        scale = max(iv.high - iv.low, MIN_SCALE * abs(iv.estimate), _floor(name))
        per[name] = round(abs(b[name].estimate - iv.estimate) / scale, 4)
    if not per:
        return {"max": None, "mean": None, "largest": None, "per_aspect": {}}
    largest = max(per, key=lambda k: per[k])
    return {"max": per[largest], "mean": round(sum(per.values()) / len(per), 4), "largest": largest,
            "per_aspect": per}


def last_population(run_dir: str | Path) -> tuple[int, dict[str, list[Any]]]:
    """A run's last generation and its genomes per species (to start the next round from)."""
    from sim.evolve.ga import SPECIES
    from sim.evolve.store import RunStore, StoreError
    from sim.genome.xmlio import parse_genome

    store = RunStore(run_dir)
    try:
        gen = store.last_generation()
        if gen is None:
            raise StoreError(f"{Path(run_dir)}: the run has no finished generation to go on from")
        pop = {s: [parse_genome(xml, f"{run_dir} generation {gen} {s}") for _, xml, _ in store.population(gen, s)]
               for s in SPECIES}
    finally:
        store.close()
    return gen, pop


def run_envelope(run_dir: str | Path) -> Envelope:
    """The envelope a run evolved with (the predator's; the demo and `evolve --envelope` give both the same)."""
    from sim.evolve.run import stored_config
    from sim.evolve.store import RunStore

    store = RunStore(run_dir)
    try:
        _, envs = stored_config(store)
    finally:
        store.close()
    return envs[0]
