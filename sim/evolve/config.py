"""Evolution configuration: `[evolve]`, `[mutation]` and `[contest]` tables of an experiment TOML."""

from __future__ import annotations

import dataclasses
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sim.config import ConfigError, ContestConfig, config_from_dict, typed_value
from sim.genome.operators import SENSOR_RULES, MutationConfig

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

PAIRINGS = ("random", "last-elite", "hall-of-fame")
PRESET_DIR = Path(__file__).resolve().parent / "presets"


@dataclass(frozen=True, kw_only=True)
class EvolveConfig:
    """A co-evolution run.

    Attributes:
        population: individuals per species (the thesis: 15..50, usually 20).
        generations: generations to run.
        seed: run seed; every random choice and every contest seed derive from it.
        pairing: "random" (the thesis: predators and prey paired at random without
            replacement, one contest per pair), "last-elite" (each individual meets the
            previous generation's best opponent) or "hall-of-fame" (opponents drawn from
            the best of every earlier generation). Generation 0 is always paired at random.
        contests_per_individual: contests each individual plays per generation (fitness is
            their mean).
        hall_of_fame_size: how many of the latest generations' best the hall of fame keeps
            (0: all).
        elitism: individuals per species copied unchanged into the next generation (the
            thesis: 0).
        crossover_rate: probability that an offspring comes from crossover of two parents.
        hidden: hidden nodes of the initial networks (9, or 8 for experiment 1).
        hall: whether initial networks read the Hall sensor.
        export_every: write the best genome of each species every N generations (0: only at
            the end).
        mutation: the mutation operators' rates and rules.
        contest: the contest set-up.
    """

    population: int = 20
    generations: int = 100
    seed: int = 1
    pairing: str = "random"
    contests_per_individual: int = 1
    hall_of_fame_size: int = 0
    elitism: int = 0
    crossover_rate: float = 0.0
    hidden: int = 9
    hall: bool = True
    export_every: int = 50
    mutation: MutationConfig = field(default_factory=MutationConfig)
    contest: ContestConfig = field(default_factory=ContestConfig)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready data (stored with the run)."""
        doc = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name not in ("mutation", "contest")}
        doc["mutation"] = dataclasses.asdict(self.mutation)
        doc["contest"] = self.contest.to_dict()
        return doc


def _fail(source: str, name: str, value: object, reason: str) -> ConfigError:
    return ConfigError(f"{source}: field {name} = {value!r}: {reason}")


def _check(cfg: EvolveConfig, source: str) -> None:
    def integer(name: str, lo: int) -> None:
        v = getattr(cfg, name)
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            raise _fail(source, f"evolve.{name}", v, f"must be an integer >= {lo}")

    integer("population", 2)
    integer("generations", 1)
    integer("seed", 0)
    integer("contests_per_individual", 1)
    integer("hall_of_fame_size", 0)
    integer("elitism", 0)
    integer("export_every", 0)
    if cfg.hidden not in range(1, 33) or isinstance(cfg.hidden, bool):
        raise _fail(source, "evolve.hidden", cfg.hidden, "must be an integer in 1..32")
    if cfg.elitism >= cfg.population:
        raise _fail(source, "evolve.elitism", cfg.elitism, f"must be smaller than the population ({cfg.population})")
    if cfg.pairing not in PAIRINGS:
        raise _fail(source, "evolve.pairing", cfg.pairing, f"must be one of {', '.join(PAIRINGS)}")
    c = cfg.crossover_rate
    if isinstance(c, bool) or not isinstance(c, (int, float)) or not math.isfinite(c) or not 0 <= c <= 1:
        raise _fail(source, "evolve.crossover_rate", c, "must be a number in [0, 1]")
    if not isinstance(cfg.hall, bool):
        raise _fail(source, "evolve.hall", cfg.hall, "must be true or false")


def _fields(table: dict[str, Any], cls: type, prefix: str, source: str, skip: tuple[str, ...] = ()) -> dict[str, Any]:
    """Keyword arguments for dataclass `cls` from a table; unknown fields and wrong types refused."""
    known = {f.name: f for f in dataclasses.fields(cls) if f.name not in skip}
    out: dict[str, Any] = {}
    for key, value in table.items():
        if key not in known:
            raise _fail(source, f"{prefix}.{key}", value, f"unknown field (known: {', '.join(sorted(known))})")
        out[key] = typed_value(source, f"{prefix}.{key}", value, known[key].default)
    return out


def evolve_config_from_dict(doc: dict[str, Any], source: str = "<config>") -> EvolveConfig:
    """Build from a parsed TOML document; unknown tables and fields are refused."""
    for key in doc:
        if key not in ("evolve", "mutation", "contest"):
            raise _fail(source, key, doc[key], "unknown table (known: evolve, mutation, contest)")
    ev = doc.get("evolve", {})
    mu = doc.get("mutation", {})
    if not isinstance(ev, dict) or not isinstance(mu, dict):
        raise _fail(source, "evolve" if not isinstance(ev, dict) else "mutation", ev, "must be a table")
    kwargs = _fields(ev, EvolveConfig, "evolve", source, skip=("mutation", "contest"))
    mkw = _fields(mu, MutationConfig, "mutation", source)
    if "sensor_rule" in mkw and mkw["sensor_rule"] not in SENSOR_RULES:
        raise _fail(source, "mutation.sensor_rule", mkw["sensor_rule"], f"must be one of {', '.join(SENSOR_RULES)}")
    try:
        mutation = MutationConfig(**mkw)
    except ValueError as exc:
        raise ConfigError(f"{source}: table mutation: {exc}") from None
    contest = config_from_dict({"contest": doc.get("contest", {})}, source)
    cfg = EvolveConfig(**kwargs, mutation=mutation, contest=contest)
    _check(cfg, source)
    return cfg


def read_evolve_config(path_or_preset: str | Path) -> EvolveConfig:
    """An experiment file, or a preset name (`thesis-exp1`, `thesis-exp2`)."""
    p = Path(path_or_preset)
    if not p.exists() and (PRESET_DIR / f"{path_or_preset}.toml").exists():
        p = PRESET_DIR / f"{path_or_preset}.toml"
    try:
        doc = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        names = ", ".join(sorted(q.stem for q in PRESET_DIR.glob("*.toml")))
        raise ConfigError(f"{p}: no such file or preset (presets: {names})") from None
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read file: {exc.strerror or exc}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from None
    return evolve_config_from_dict(doc, str(p))


def presets() -> list[str]:
    """Names of the shipped presets."""
    return sorted(q.stem for q in PRESET_DIR.glob("*.toml"))
