"""The main job on the virtual bench: calibrate against a reality twin, evolve with the fitted envelope
and in a perfect world, run both sets of champions on the bench, score them, report the gap.

Stages (each prints what it does; everything lands in the output directory):
  genomes -> calibration trials (motor-steps, ir-approach, bump) -> calibrate -> evolve x2
  (fitted envelope, perfect world) -> champions -> contest trials on the twin -> score -> report
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import shutil
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from bench.errors import CliError
from bench.gap_stats import brier_change, cross_play, set_figures, trial_entry
from bench.twin.run import DEFAULT_ARENA_CM as ARENA_CM


@dataclasses.dataclass(frozen=True)
class DemoPlan:
    """How much of everything: calibration seconds per protocol, GA size, trials."""

    calib_seconds: dict[str, float | None]  # None: the whole protocol
    population: int
    generations: int
    workers: int
    trials: int
    trial_seconds: float
    sim_trials: int
    camera_model: str = "synth"  # the twin's camera: synth, or lens (bench/twin/lens.py)
    reality_model: str = "engine"  # the twin's world: engine, or independent (bench/twin/independent.py)
    rounds: int = 1  # refinement rounds: recalibrate from every recording so far, evolve on (bench/refine.py)
    board_runtime: str | None = None  # the twin's boards (twin up --board-runtime); None: the twin's default
    champion_repeats: int = 2  # champions by tournament (sim.evolve.champions): contests per pair
    champion_hall: int = 10  # ... the bests of this many generations before the last are candidates too
    champion_history: int = 10  # ... and the bests of this many generations over the run are opponents too
    kv_turn: list[float] | None = None  # the simulator's yaw gain [low, high] (ContestConfig.drive_kv_turn); None: 4


def sim_config(plan: DemoPlan) -> Any:
    """The simulator's contest set-up for the plan's evolution, champions, forecasts and scoring
    (`sim.config.ContestConfig`; the twin's own engine world keeps the default)."""
    from sim.config import ContestConfig

    return ContestConfig() if plan.kv_turn is None else ContestConfig(drive_kv_turn=(plan.kv_turn[0], plan.kv_turn[1]))


QUICK = DemoPlan(
    {"motor-steps": 26.0, "ir-approach": None, "bump": None, "ir-robot": 9.5},
    population=10,
    generations=15,
    workers=1,
    trials=1,
    trial_seconds=12.0,
    sim_trials=6,
    champion_repeats=1,
    champion_hall=2,
    champion_history=2,
)
FULL = DemoPlan(
    {"motor-steps": None, "ir-approach": None, "bump": None, "ir-robot": None},
    population=20,
    generations=120,
    workers=2,
    trials=2,
    trial_seconds=60.0,
    sim_trials=10,
)

# where a person puts the two robots for each calibration protocol (x, y, yaw), see calibration.protocols
PLACEMENTS = {
    "motor-steps": {"pred": (110.0, 80.0, 0.0), "prey": (110.0, 200.0, 0.0)},
    "ir-approach": {"pred": (175.0, 85.0, 0.0), "prey": (175.0, 195.0, 0.0)},
    "bump": {"pred": (265.0, 85.0, 0.0), "prey": (265.0, 195.0, 0.0)},
    # facing each other across the arena's middle, ROBOT_GAP_CM (55 cm) apart
    "ir-robot": {"pred": (135.0, 140.0, 0.0), "prey": (190.0, 140.0, 180.0)},
}


def _say(msg: str) -> None:
    print(f"[demo] {msg}", flush=True)


def contest_starts(trial: int) -> dict[str, tuple[float, float, float]]:
    """Start poses of contest trial k (the same for both controller sets)."""
    w, h = ARENA_CM
    rng = np.random.default_rng(100 + trial)
    return {
        "pred": (w * 0.3 + rng.uniform(-20, 20), h * 0.5 + rng.uniform(-40, 40), float(rng.uniform(-180, 180))),
        "prey": (w * 0.7 + rng.uniform(-20, 20), h * 0.5 + rng.uniform(-40, 40), float(rng.uniform(-180, 180))),
    }


def _genomes(out: Path, seed: int) -> dict[str, Path]:
    from bench.demo_cpl import cpl_stage
    from bench.guide import write_guide
    from sim.genome import parse_genome, random_genome, write_genome

    rng = np.random.default_rng(seed)
    paths, genomes = {}, {}
    for species in ("predator", "prey"):
        g = random_genome(rng, species, name=f"demo-{species}")
        path = out / f"{species}.xml"
        write_genome(g, path)
        parse_genome(path.read_bytes(), str(path))
        files = write_guide(g, out / f"guide-{species}", source=path.name)
        _say(f"{species}: random genome {path} (validated), build guide with {len(files)} files")
        paths[species], genomes[species] = path, g
    cpl_stage(genomes, out, _say)
    return paths


def _twin_args(plan: DemoPlan) -> tuple[str, ...]:
    runtime = ("--board-runtime", plan.board_runtime) if plan.board_runtime else ()
    return ("--camera-model", plan.camera_model, "--reality-model", plan.reality_model, *runtime)


TIMING_REPEATS = 3  # a trial whose timing fails the gates (a busy host) is run again at most this often
# before repeat k, k times this: a busy spell of the host (another job's burst) can pass first, where
# repeats back to back met the same spell (a 300-generation run stopped at its third 0.3-0.7 s gap)
REPEAT_WAIT_S = 20.0


RATE_GUESS_B_S = 4.0e6  # recording bytes a second before a run has measured its own (twin camera: 2.6e6)
RUN_STORE_B = 2.0e8  # an evolution run's store and exports (a 300-generation run's: 1.2e8 measured)
TRIAL_EXTRA_S = 5.0  # a trial's recording runs this much longer than its contest (start, stop)


PLAN_NAME = "demo-plan.json"  # what a run was started with, for --resume
PLAN_FORMAT = "gapbench.demo-plan/1"


def _trial_meta(rec: Path) -> dict[str, Any]:
    try:
        meta = json.loads((rec / "recording.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    trial = meta.get("trial") if isinstance(meta, dict) else None
    return trial if isinstance(trial, dict) else {}


def _timing_problems(rec: Path, trial: dict[str, Any]) -> list[str]:
    """The gates a recording fails: those its trial stored, else the frame-gap gate computed from its
    own frames over the run (calibration.timing.frames_problems), which older trials' figures missed
    at the run's edges. A recording with a run window whose frames cannot be read fails."""
    from calibration.errors import RecordingError
    from calibration.recording import read_recording
    from calibration.timing import frames_problems

    stored = (trial.get("timing") or {}).get("problems")
    if stored:
        return list(stored)
    if not all(isinstance(trial.get(k), (int, float)) for k in ("run_t", "stop_t")):
        return []  # no run window: nothing to check the frames against
    try:
        grab = read_recording(rec).grab_t
    except RecordingError as exc:
        return [str(exc)]
    cam = (trial.get("timing") or {}).get("camera") or {}
    nominal = cam.get("nominal_fps") if isinstance(cam.get("nominal_fps"), (int, float)) else None
    return frames_problems(grab, trial, nominal)


def complete_recording(rec: Path) -> bool:
    """A recording whose trial ran to its end (recording.json trial.status "complete") with timing
    that passes the gates (`_timing_problems`)."""
    trial = _trial_meta(rec)
    return trial.get("status") == "complete" and not _timing_problems(rec, trial)


def _clear(rec: Path) -> None:
    """Make room for a trial's recording: one that ran to its end with poor timing is kept aside
    (`NAME.poor-timing-K`, the next free K), anything else there is removed."""
    if not rec.exists():
        return
    trial = _trial_meta(rec)
    if trial.get("status") == "complete" and _timing_problems(rec, trial):
        rec.rename(_aside(rec))
    else:
        shutil.rmtree(rec)


def _aside(rec: Path) -> Path:
    """Where a recording with poor timing is kept: `NAME.poor-timing-K`, the first K free."""
    k = 1
    while rec.with_name(f"{rec.name}.poor-timing-{k}").exists():
        k += 1
    return rec.with_name(f"{rec.name}.poor-timing-{k}")


def kept_score(out: Path, name: str, k: int) -> dict[str, Any] | None:
    """With --resume: a contest trial of an earlier start that was recorded and scored, or None."""
    rec = out / "recordings" / f"contest-{name}-{k}"
    score = out / "scores" / f"{name}-{k}" / "score.json"
    if not complete_recording(rec) or not score.is_file():
        return None
    try:
        doc = json.loads(score.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) and "real" in doc and "sim" in doc else None


def plan_document(reality: str, quick: bool, seed: int, plan: DemoPlan) -> dict[str, Any]:
    """demo-plan.json: the options a run was started with."""
    return {"format": PLAN_FORMAT, "reality": reality, "quick": quick, "seed": seed,
            "plan": json.loads(json.dumps(dataclasses.asdict(plan)))}


def resumed_options(out: Path, given: dict[str, Any]) -> dict[str, Any]:
    """The stored options of the run in `out`; an option given that differs from them is refused,
    naming it. The one exception is more `rounds` than stored: a run's rounds do not depend on
    how many follow, so a finished or stopped run goes on with the ones added (the document
    returned has the new number)."""
    path = out / PLAN_NAME
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise CliError(f"{out}: no demo to resume there (no {PLAN_NAME}; start one without --resume)") from None
    except (OSError, ValueError) as exc:
        raise CliError(f"{path}: not a demo plan: {exc}") from None
    if not isinstance(doc, dict) or doc.get("format") != PLAN_FORMAT:
        raise CliError(f"{path}: field format = {doc.get('format') if isinstance(doc, dict) else doc!r}: "
                       f"not a {PLAN_FORMAT} document")
    defaults = {f.name: f.default for f in dataclasses.fields(DemoPlan) if f.default is not dataclasses.MISSING}
    stored = {"reality": doc["reality"], "quick": doc["quick"], "seed": doc["seed"], **defaults, **doc["plan"]}
    for key, value in given.items():
        if key == "rounds" and isinstance(value, int) and value > stored["rounds"]:
            doc = {**doc, "plan": {**doc["plan"], "rounds": value}}
            continue
        if value is not None and key in stored and value != stored[key]:
            raise CliError(f"--resume: --{key.replace('_', '-')} {value} differs from the run's stored "
                           f"{key} = {stored[key]} ({path})")
    return doc


def recording_rate(folder: Path) -> float | None:
    """Bytes a second the recordings in `folder` took (all their files over their trials' durations),
    or None when it holds none."""
    size, seconds = 0, 0.0
    if not folder.is_dir():
        return None
    for rec in folder.iterdir():
        try:
            d = float(_trial_meta(rec).get("duration_s") or 0.0)
        except (TypeError, ValueError):
            continue
        if d > 0:
            seconds += d
            size += sum(f.stat().st_size for f in rec.iterdir() if f.is_file())
    return size / seconds if seconds > 0 else None


def need_space(where: Path, need_b: float, what: str) -> None:
    """Refuse, in one line, when the disk holding `where` has less than `need_b` bytes free."""
    from bench.commands.common import _nearest_existing

    free = shutil.disk_usage(_nearest_existing(where)).free
    if free < need_b:
        raise CliError(f"{where}: {what} needs about {need_b / 1e9:.2f} GB and its disk has {free / 1e9:.2f} GB "
                       "free; free space there or give another --out")


def _repeating(label: str, rec: Path, place: Callable[[], None], run: Callable[[], Any],
               wait_s: float = REPEAT_WAIT_S, seconds: float = 0.0) -> tuple[Any, int]:
    """Run a trial; while its frame or telemetry timing fails the gates (calibration.timing), keep
    the recording aside (`NAME.poor-timing-K`), wait `wait_s` times K, put the robots back and run
    it again, at most TIMING_REPEATS times. Returns the last result and the number of repeats. A
    last attempt that still fails is returned as it is: reading it then refuses it, naming the
    figure. Before each attempt the disk must hold twice what a trial of `seconds` records, at the
    rate this run's recordings so far took (need_space)."""
    for attempt in range(TIMING_REPEATS + 1):
        if attempt:
            if wait_s > 0:
                pause = wait_s * attempt
                _say(f"{label}: waiting {pause:g} s before running it again (the host's load average "
                     f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
                time.sleep(pause)
            place()
        _clear(rec)
        rate = recording_rate(rec.parent) or RATE_GUESS_B_S
        need_space(rec.parent, 2 * rate * (seconds + TRIAL_EXTRA_S),
                   f"{label} ({seconds:.0f} s recorded at {rate / 1e6:.1f} MB/s)")
        res = run()
        problems = (res.timing or {}).get("problems") or []
        if not res.ok or not problems or attempt == TIMING_REPEATS:
            return res, attempt
        aside = _aside(rec)
        rec.rename(aside)
        _say(f"{label}: its timing cannot be trusted ({problems[0]}); kept as {aside.name}, running it again "
             f"({attempt + 1} of at most {TIMING_REPEATS})")
    raise AssertionError("unreachable")


def _calibration(out: Path, reality: str, bodies: dict[str, Path], plan: DemoPlan, seed: int,
                 resume: bool = False) -> list[Path]:
    from bench.lab import read_lab
    from bench.trial import TrialRobot, run_trial, script_program
    from bench.twin.client import TwinProcess
    from calibration.protocols import PROTOCOLS, duration
    from sim.genome.xmlio import read_genome

    recs = [out / "recordings" / f"calibration-{proto}" for proto in plan.calib_seconds]
    todo = [proto for proto, rec in zip(plan.calib_seconds, recs, strict=True)
            if not (resume and complete_recording(rec))]
    for proto in plan.calib_seconds:
        if proto not in todo:
            _say(f"calibration trial {proto}: kept from the earlier start ({out / 'recordings'})")
    if not todo:
        return recs
    robots = {"pred": bodies["predator"], "prey": bodies["prey"]}
    with TwinProcess(reality=reality, robots=robots, lab_out=out / "lab-calibration.toml", seed=seed,
                     extra_args=_twin_args(plan)) as twin:
        _say(
            f"twin up (reality {reality}): boards on {twin.ports['pred']} and {twin.ports['prey']}, "
            f"camera {twin.camera}"
        )
        lab = read_lab(twin.lab)
        for proto, secs in plan.calib_seconds.items():
            if proto not in todo:
                continue
            schedule = PROTOCOLS[proto]()
            length = duration(schedule) + 0.5 if secs is None else secs
            twin.place(PLACEMENTS[proto])
            rec = out / "recordings" / f"calibration-{proto}"
            _clear(rec)
            trial_robots = [
                TrialRobot(
                    n,
                    twin.ports[n],
                    read_genome(p),
                    p,
                    script_program(schedule, proto),
                )
                for n, p in robots.items()
            ]
            _say(f"calibration trial {proto}: {length:.0f} s on the twin -> {rec}")
            res, _ = _repeating(
                f"calibration trial {proto}", rec, partial(twin.place, PLACEMENTS[proto]),
                partial(run_trial, trial_robots, lab=lab, camera=twin.camera, arena_cm=ARENA_CM, duration_s=length,
                        out=rec, kind="calibration", protocol=proto, say=_say),
                seconds=length,
            )
            if not res.ok:
                raise CliError(f"calibration trial {proto} failed: {'; '.join(res.notes)}")
    return recs


def _evolve(out: Path, name: str, envelope: Any, plan: DemoPlan, seed: int, after: Path | None = None,
            resume: bool = False, workers: int | None = None, bar: bool = True) -> Path:
    """Evolve one set (`after`: go on from that run's last population) on `workers` processes (the
    plan's by default), with a progress bar unless `bar` is off. With `resume`, a run started
    there earlier is continued (bit-identical to an uninterrupted one, sim.evolve.run)."""
    from bench.commands.evolve import ProgressBar
    from sim.evolve.config import read_evolve_config
    from sim.evolve.run import evolve

    workers = plan.workers if workers is None else workers
    progress = ProgressBar() if bar else None

    base = read_evolve_config("thesis-exp2")
    cfg = dataclasses.replace(base, population=plan.population, generations=plan.generations, seed=seed,
                              contest=dataclasses.replace(base.contest, drive_kv_turn=sim_config(plan).drive_kv_turn))
    run_dir = out / "runs" / name
    if resume and run_dir.exists():
        from sim.evolve.run import stored_config
        from sim.evolve.store import RunStore, StoreError

        try:
            store = RunStore(run_dir)
            started = store.last_generation() is not None
            evolved_with = stored_config(store)[1][0] if started else None
            store.close()
        except StoreError:
            started, evolved_with = False, None
        if started:
            _say_if_envelope_moved(name, run_dir, evolved_with, envelope)
            t0 = time.monotonic()
            info = evolve(None, run_dir, resume=True, workers=workers, progress=progress)
            done = ("all its generations were done" if info.first_generation > info.last_generation else
                    f"generations {info.first_generation}..{info.last_generation} run in {time.monotonic() - t0:.0f} s")
            _say(f"evolution '{name}': resumed, {done} -> {run_dir}")
            return run_dir
    if run_dir.exists():
        shutil.rmtree(run_dir)
    run_dir.parent.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    initial = None
    if after is not None:
        from bench.refine import last_population

        _, initial = last_population(after)
    info = evolve(cfg, run_dir, (envelope, envelope), workers=workers, progress=progress, initial=initial)
    _say(
        f"evolution '{name}': {plan.generations} generations of {plan.population} + {plan.population} in "
        f"{time.monotonic() - t0:.0f} s ({info.contests} contests) -> {run_dir}"
    )
    return run_dir


def _say_if_envelope_moved(name: str, run_dir: Path, evolved_with: Any, envelope: Any) -> None:
    """A resumed evolution goes on in the envelope it was started with. Where this start's
    calibration of the same recordings gives another (the calibration code changed between the
    starts, or a recording did), say so and by how much: its evolution and champions stay in the
    stored envelope, and so do the scores of its trials already scored; a trial still to be
    scored is forecast with this start's envelope."""
    if evolved_with is None or envelope is None:
        return
    strip = ("fit", "unmodelled")  # how the numbers were found, and notes: neither changes a draw
    old = {k: v for k, v in evolved_with.to_json().items() if k not in strip}
    new = {k: v for k, v in envelope.to_json().items() if k not in strip}
    if old == new:
        return
    from bench.refine import envelope_change

    moved = envelope_change(evolved_with, envelope)
    extra = sorted(set(new) ^ set(old))
    _say(f"warning: evolution '{name}' goes on in the envelope it was started with ({run_dir / 'run.sqlite'}); "
         f"this start's calibration differs from it (moved {moved['mean']} on average, most in {moved['largest']}"
         + (f"; fields only in one of them: {', '.join(extra)}" if extra else "")
         + "): trials scored before keep their scores, and the others are scored with this start's envelope")


def _kept_champions(run_dir: Path, out: Path, name: str) -> tuple[dict[str, Path], dict[str, Any]] | None:
    """The champions a resumed run chose before (champions/NAME.json and its two genomes), when its
    evolution has not gone on since (the selection's generation is the run's last): its trials were
    played by them, and a tournament run again by changed code may choose others. Else None."""
    from sim.evolve.champions import SELECTION_FORMAT
    from sim.evolve.store import RunStore

    sel_path = out / "champions" / f"{name}.json"
    paths = {s: out / "champions" / f"{name}-{s}.xml" for s in ("predator", "prey")}
    if not sel_path.is_file() or not all(p.is_file() for p in paths.values()):
        return None
    try:
        doc = json.loads(sel_path.read_text(encoding="utf-8"))
        rows = {s: (doc["species"][s]["champion"], doc["species"][s]["one_contest_best"]) for s in paths}
    except (OSError, ValueError, KeyError, TypeError):
        return None
    store = RunStore(run_dir)
    try:
        last = store.last_generation()
    finally:
        store.close()
    if doc.get("format") != SELECTION_FORMAT or last is None or doc.get("generation") != last:
        return None
    chosen = {s: {"generation": c["generation"], "index": c["index"], "mean": round(float(c["mean"]), 4),
                  "se": round(float(c["se"]), 4), "one_contest_best_mean": round(float(o["mean"]), 4),
                  "selection": f"champions/{name}.json"} for s, (c, o) in rows.items()}
    return paths, chosen


def _champions(run_dir: Path, out: Path, name: str, plan: DemoPlan,
               chosen: dict[str, Any] | None = None, workers: int | None = None,
               resume: bool = False) -> dict[str, Path]:
    """The run's champions by a master tournament in its own envelope (sim.evolve.champions): the
    last generation and the recent generations' bests, each against the other species' last
    generation and its bests over the run. The selection's table goes to champions/NAME.json.
    Resumed, the champions chosen before are kept where the evolution has not gone on since
    (`_kept_champions`)."""
    from sim.evolve.champions import select_champions, write_selection

    kept = _kept_champions(run_dir, out, name) if resume else None
    if kept is not None:
        paths, entry = kept
        _say(f"champions '{name}': kept from the earlier start (champions/{name}.json: "
             + ", ".join(f"{s} gen {entry[s]['generation']} #{entry[s]['index']}" for s in ("predator", "prey"))
             + ")")
        if chosen is not None:
            chosen[name] = entry
        return paths
    sel = select_champions(run_dir, repeats=plan.champion_repeats, hall=plan.champion_hall,
                           history=plan.champion_history,
                           workers=plan.workers if workers is None else workers)
    (out / "champions").mkdir(parents=True, exist_ok=True)
    write_selection(sel, out / "champions" / f"{name}.json")
    paths = {}
    for species in ("predator", "prey"):
        paths[species] = out / "champions" / f"{name}-{species}.xml"
        paths[species].write_bytes(sel.champions[species].candidate.xml)
    said = ", ".join(
        f"{s} gen {sel.champions[s].candidate.gen} #{sel.champions[s].candidate.idx} mean "
        f"{sel.champions[s].mean:.2f} (the one-contest best: {sel.one_contest[s].mean:.2f})"
        for s in ("predator", "prey"))
    _say(f"champions '{name}' by a tournament of {sel.repeats} contest(s) a pair: {said}")
    if chosen is not None:  # summary.json's `champions`: what was chosen, and what one contest would have
        chosen[name] = {s: {"generation": sel.champions[s].candidate.gen, "index": sel.champions[s].candidate.idx,
                            "mean": round(sel.champions[s].mean, 4), "se": round(sel.champions[s].se, 4),
                            "one_contest_best_mean": round(sel.one_contest[s].mean, 4),
                            "selection": f"champions/{name}.json"} for s in ("predator", "prey")}
    return paths


def _prepare(out: Path, name: str, envelope: Any, plan: DemoPlan, seed: int, after: Path | None, resume: bool,
             workers: int, bar: bool) -> tuple[Path, dict[str, Path], dict[str, Any]]:
    """Evolve one set and choose its champions: (run folder, champion files, summary entry)."""
    run_dir = _evolve(out, name, envelope, plan, seed, after=after, resume=resume, workers=workers, bar=bar)
    chosen: dict[str, Any] = {}
    champs = _champions(run_dir, out, name, plan, chosen, workers=workers, resume=resume)
    return run_dir, champs, chosen[name]


def _prepare_aside(conn: Any, args: tuple[Any, ...]) -> None:
    """`_prepare` in a process of its own, its result or its error (one line) sent back on `conn`."""
    from sim.lifeline import die_with_parent

    die_with_parent()
    try:
        conn.send(("ok", _prepare(*args)))
    except CliError as exc:
        conn.send(("error", str(exc)))
    except Exception as exc:  # noqa: BLE001 - sent back to be said in one line by the demo
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
    finally:
        conn.close()


def _prepare_sets(out: Path, sets: dict[str, Any], suffix: str, plan: DemoPlan, seed: int,
                  runs: dict[str, Path], resume: bool) -> dict[str, tuple[Path, dict[str, Path], dict[str, Any]]]:
    """Evolve both controller sets and choose their champions, side by side: the first set here,
    each other one in a process of its own (spawned, tied to this one's life), the plan's workers
    shared out between them. Neither needs the bench, and a run's result does not depend on its
    number of workers (sim.evolve.run), so this gives what one after the other would, in about
    half the time when the plan has one worker."""
    import multiprocessing as mp

    names = list(sets)
    share = max(1, plan.workers // len(names))
    ctx = mp.get_context("spawn")
    aside = {}
    for name in names[1:]:
        mine, theirs = ctx.Pipe(duplex=False)
        args = (out, name + suffix, sets[name], plan, seed, runs.get(name), resume, share, False)
        proc = ctx.Process(target=_prepare_aside, args=(theirs, args), name=f"demo-{name}", daemon=False)
        proc.start()
        theirs.close()
        aside[name] = (proc, mine)
    done = {}
    try:
        first = names[0]
        done[first] = _prepare(out, first + suffix, sets[first], plan, seed, runs.get(first), resume, share, True)
        for name, (proc, conn) in aside.items():
            try:
                status, value = conn.recv()
            except EOFError:
                proc.join()
                raise CliError(f"evolution '{name + suffix}': its process ended without a result "
                               f"(exit code {proc.exitcode})") from None
            proc.join()
            if status != "ok":
                raise CliError(f"evolution '{name + suffix}': {value}")
            done[name] = value
    finally:
        for proc, conn in aside.values():
            if proc.is_alive():
                proc.kill()
                proc.join()
            conn.close()
    return done


def _twin_kwargs(out: Path, reality: str, name: str, champs: dict[str, Path], plan: DemoPlan,
                 seed: int) -> dict[str, Any]:
    """How a controller set's twin is started (TwinProcess's arguments)."""
    return {"reality": reality, "robots": {"pred": champs["predator"], "prey": champs["prey"]},
            "lab_out": out / f"lab-{name}.toml", "seed": seed, "extra_args": _twin_args(plan)}


class TwinStarts:
    """Twins started ahead: the next controller set's twin starts (in its own process, from a
    thread here) while this set's last trial is scored, and the next set takes it instead of
    starting one. A twin asked for that was not started ahead starts there and then."""

    def __init__(self) -> None:
        from concurrent.futures import Future, ThreadPoolExecutor

        self.pool = ThreadPoolExecutor(1, thread_name_prefix="twin-start")
        self.pending: dict[str, tuple[dict[str, Any], Future[Any]]] = {}

    def begin(self, kwargs: dict[str, Any]) -> None:
        from bench.twin.client import TwinProcess

        key = str(kwargs["lab_out"])
        if key not in self.pending:
            self.pending[key] = (kwargs, self.pool.submit(TwinProcess, **kwargs))

    def take(self, kwargs: dict[str, Any]) -> Any:
        """The twin for these arguments: the one started ahead if it was, else a new one (errors
        of a start ahead are raised here, where the set needs its twin)."""
        from bench.twin.client import TwinProcess

        ahead = self.pending.pop(str(kwargs["lab_out"]), None)
        if ahead is not None:
            if ahead[0] == kwargs:
                return ahead[1].result()
            self._discard(ahead[1])
        return TwinProcess(**kwargs)

    def drop(self, kwargs: dict[str, Any]) -> None:
        """Stop the twin started ahead for these arguments, if one was and was not taken."""
        ahead = self.pending.pop(str(kwargs["lab_out"]), None)
        if ahead is not None:
            self._discard(ahead[1])

    @staticmethod
    def _discard(fut: Any) -> None:
        with contextlib.suppress(Exception):
            fut.result().close()

    def close(self) -> None:
        for _, fut in self.pending.values():
            self._discard(fut)
        self.pending.clear()
        self.pool.shutdown()

    def __enter__(self) -> TwinStarts:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _start_next(name: str, *, starts: TwinStarts, after: dict[str, tuple[str, dict[str, Path]]], out: Path,
                reality: str, plan: DemoPlan, seed: int) -> Callable[[], None] | None:
    """What set `name` calls once its last trial has run: start the next set's twin (a resumed
    set that has no trials left to run stops it unused, `_bench`)."""
    if name not in after:
        return None
    return partial(starts.begin, _twin_kwargs(out, reality, *after[name], plan, seed))


def _bench(
    out: Path, reality: str, name: str, champs: dict[str, Path], envelope: Any, plan: DemoPlan, seed: int,
    resume: bool = False, tracked: dict[str, Any] | None = None, starts: TwinStarts | None = None,
    then: Callable[[], None] | None = None, scores_out: list[dict[str, Any]] | None = None,
) -> dict[str, Any]:
    """Contest trials of one controller set on the twin, each scored against simulated contests.
    With `resume`, a trial recorded and scored by an earlier start is kept, and one recorded but
    not scored is scored; the twin starts only for the trials left. Each scored recording's
    tracks go into `tracked` (its path -> tracks), so the next round's calibration need not
    track it again. The twin comes from `starts` (started ahead, or there and then); it stops
    once the last trial has run, and `then` (which may start the next set's twin) is called
    before that trial is scored. The trials' score summaries are added to `scores_out`."""
    from bench.lab import read_lab
    from bench.score import score_recording
    from bench.score_report import write_score_report
    from bench.trial import TrialRobot, genome_program, run_trial
    from bench.twin.client import TwinProcess
    from sim.genome.xmlio import read_genome

    robots = {"pred": champs["predator"], "prey": champs["prey"]}
    genomes = {n: read_genome(p) for n, p in robots.items()}
    scores = []
    repeats = 0
    with contextlib.ExitStack() as stack:
        twin = lab = None
        for k in range(plan.trials):
            rec = out / "recordings" / f"contest-{name}-{k}"
            kept = kept_score(out, name, k) if resume else None
            if kept is not None or (resume and complete_recording(rec)):
                for species, path in champs.items():  # kept trials must be of the champions chosen now
                    mine = rec / path.name  # the trial keeps each genome under its file's name
                    if not mine.is_file() or mine.read_bytes() != path.read_bytes():
                        raise CliError(f"{rec}: its {species} is not the champion this run chooses now (the "
                                       "run or the code changed since it was recorded); remove it, and its "
                                       "scores folder, to run that trial again")
                repeats += sum(1 for _ in rec.parent.glob(f"{rec.name}.poor-timing-*"))
                if kept is None:  # recorded, not scored: score it
                    fresh = score_recording(rec, envelope=envelope, sim_trials=plan.sim_trials,
                                            config=sim_config(plan), seed=seed + 1000 * k)
                    write_score_report(fresh, out / "scores" / f"{name}-{k}")
                    kept = fresh.summary
                    if tracked is not None:
                        tracked[str(rec)] = fresh.tracks
                _say(f"contest trial '{name}' {k + 1}/{plan.trials}: kept from the earlier start ({rec})")
                scores.append(kept)
                continue
            if twin is None:
                kwargs = _twin_kwargs(out, reality, name, champs, plan, seed)
                twin = stack.enter_context(starts.take(kwargs) if starts is not None else TwinProcess(**kwargs))
                lab = read_lab(twin.lab)
            assert lab is not None
            twin.place(contest_starts(k))
            _clear(rec)
            trial_robots = [
                TrialRobot(
                    n,
                    twin.ports[n],
                    genomes[n],
                    robots[n],
                    genome_program(genomes[n]),
                )
                for n in robots
            ]
            _say(f"contest trial '{name}' {k + 1}/{plan.trials}: {plan.trial_seconds:.0f} s on the twin -> {rec}")
            res, again = _repeating(
                f"contest trial '{name}' {k + 1}", rec, partial(twin.place, contest_starts(k)),
                partial(run_trial, trial_robots, lab=lab, camera=twin.camera, arena_cm=ARENA_CM,
                        duration_s=plan.trial_seconds, out=rec, kind="contest", protocol="contest", say=_say),
                seconds=plan.trial_seconds,
            )
            repeats += again
            if not res.ok:
                raise CliError(f"contest trial {name} {k} failed: {'; '.join(res.notes)}")
            if k == plan.trials - 1:  # the set's last trial has run: its twin stops, the next one may start
                stack.close()
                if then is not None:
                    then()
            s = score_recording(rec, envelope=envelope, sim_trials=plan.sim_trials, seed=seed + 1000 * k,
                                config=sim_config(plan))
            write_score_report(s, out / "scores" / f"{name}-{k}")
            if tracked is not None:
                tracked[str(rec)] = s.tracks
            sm = s.summary
            _say(
                f"  bench fitness predator {sm['real']['fitness']['predator']:.2f} prey "
                f"{sm['real']['fitness']['prey']:.2f}; simulated mean predator "
                f"{sm['sim']['fitness']['predator']['mean']:.2f} prey {sm['sim']['fitness']['prey']['mean']:.2f}"
            )
            scores.append(sm)
    if starts is not None:  # a twin started ahead for a set that ran no trial (all kept) stops unused
        starts.drop(_twin_kwargs(out, reality, name, champs, plan, seed))
    figures = set_figures(scores, seed=seed)
    if scores_out is not None:
        scores_out.extend(scores)
    return {**figures, "trials": [f"scores/{name}-{k}/report.html" for k in range(plan.trials)],
            "recordings": [f"recordings/contest-{name}-{k}" for k in range(plan.trials)], "timing_repeats": repeats}


def _null_note(r: dict[str, Any]) -> str:
    """The ratios' p-values against the set's own simulation, for the progress line."""
    null = r.get("sim_null")
    if null is None:
        return ""
    ps = [null["transfer_ratio"][sp]["p"] for sp in ("predator", "prey")] + [null["transfer_ratio_total"]["p"]]
    return " (p as simulated " + " / ".join("-" if p is None else f"{p:.2f}" for p in ps) + ")"


def key_values(env: Any) -> dict[str, Any]:
    """The envelope's headline numbers (summary.json)."""
    return {
        "actuation_latency_s": env.actuation_latency_s.estimate,
        "ir_latency_s": env.ir_latency_s.estimate,
        "ir_latency_interval_s": [env.ir_latency_s.low, env.ir_latency_s.high],
        "ir_max_range_cm": env.ir_max_range_cm.estimate,
        "brush_latency_s": env.brush_latency_s.estimate,
        "brush_p_miss": env.brush_p_miss.estimate,
        "brush_p_false": env.brush_p_false.estimate,
        "motor_fastforward_cm_s": {w: env.speed(w, "fastforward") for w in ("left", "right")},
        "motor_slowreverse_cm_s": {w: env.speed(w, "slowreverse") for w in ("left", "right")},
        # the envelope's extensions (None when not fitted)
        "actuation_time_constant_s": None if env.actuation_time_constant_s is None
        else env.actuation_time_constant_s.estimate,
        "actuation_accel_cm_s2": None if env.actuation_accel_cm_s2 is None else env.actuation_accel_cm_s2.estimate,
        "ir_delay_s": None if env.ir_delay_s is None else env.ir_delay_s.estimate,
        "ir_refresh_s": None if env.ir_refresh_s is None else env.ir_refresh_s.estimate,
        "motor_speed_scale_interval": None if env.motor_speed_scale is None
        else [env.motor_speed_scale.low, env.motor_speed_scale.high],
        "motor_speed_scale_shared": env.motor_speed_scale is not None and env.motor_speed_scale_shared,
    }


def reality_key_values(real: Any, model: str = "engine") -> dict[str, Any]:
    """`key_values` of a reality profile, with the extensions' truths filled in where the profile
    leaves them out (no sample-and-hold: every reading ir.latency_s old; no lag: 0). On the
    independent world the wheels ramp at its own acceleration and have no lag."""
    kv = key_values(real)
    delay, refresh = real.ir_timing()
    kv["ir_delay_s"], kv["ir_refresh_s"] = delay, refresh
    kv["actuation_time_constant_s"] = real.lag_s
    if model == "independent":
        from bench.twin.independent import physics_of

        kv["actuation_time_constant_s"] = 0.0
        kv["actuation_accel_cm_s2"] = physics_of(real).accel_cm_s2
    return kv


def _round_row(r: int, results: dict[str, Any], play: dict[str, Any], change: dict[str, Any] | None,
               recordings: int, forecast: dict[str, Any], brier_moves: dict[str, Any] | None = None,
               ) -> dict[str, Any]:
    """summary.json's `rounds` entry: prediction quality, bench fitness and the envelope's change."""

    def p_values(res: dict[str, Any]) -> dict[str, Any]:
        null = res.get("sim_null") or {}
        return {
            "transfer_ratio": {sp: (null.get("transfer_ratio", {}).get(sp) or {}).get("p")
                               for sp in ("predator", "prey")},
            "transfer_ratio_total": (null.get("transfer_ratio_total") or {}).get("p"),
            "catch_brier": (null.get("catch_brier") or {}).get("p"),
        }

    return {
        "round": r,
        "recordings": recordings,
        "envelope_change": change,
        "catch_brier": {k: v["catch_brier"] for k, v in results.items()},
        # the Brier score an exactly right simulation expects with these trials (its floor)
        "catch_brier_expected": {k: ((v.get("sim_null") or {}).get("catch_brier") or {}).get("expected")
                                 for k, v in results.items()},
        # from the round before: the Brier score's change against an exactly right simulation's
        "catch_brier_change": brier_moves,
        "band_p": {k: p_values(v) for k, v in results.items()},
        "bench_fitness": {k: v["bench_fitness"] for k, v in results.items()},
        "cross_play": {sp: {"fitted": play[sp]["fitted"]["mean"], "perfect": play[sp]["perfect"]["mean"]}
                       for sp in ("predator", "prey")},
        # the fitted envelope's forecast of cross-play, and the bench's difference's p in its band
        "cross_play_sim": {sp: {"fitted": forecast[sp]["fitted"]["mean"], "perfect": forecast[sp]["perfect"]["mean"],
                                "bench_p": (forecast[sp]["bench_band"] or {}).get("p")}
                           for sp in ("predator", "prey")},
    }


CROSS_SETS = (("cross_fitted_predator", ("fitted", "perfect")), ("cross_perfect_predator", ("perfect", "fitted")))


def round_sets(champions: dict[str, dict[str, Path]], suffix: str) -> list[tuple[str, dict[str, Path]]]:
    """A round's controller sets in the order they go on the bench: (name, champions)."""
    order = [(name + suffix, champions[name]) for name in ("fitted", "perfect")]
    for key, (pred_set, prey_set) in CROSS_SETS:
        order.append((key.replace("_", "-") + suffix,
                      {"predator": champions[pred_set]["predator"], "prey": champions[prey_set]["prey"]}))
    return order


FORECAST_NAME = "forecast-fitted.json"  # in a trial's scores folder: its contests simulated with the fitted envelope
FORECAST_FORMAT = "gapbench.forecast/1"


def fitted_forecasts(out: Path, name: str, envelope: Any, plan: DemoPlan, seed: int,
                     tracked: dict[str, Any] | None = None) -> list[dict[str, Any]]:
    """The trials of set `name` as `per_trial` entries whose simulated side is `plan.sim_trials`
    contests with `envelope` (the round's fitted one) from each trial's tracked start, with the
    seeds and set-up its own scoring used. The perfect set is scored with the perfect world; this
    gives its four pairings one simulation, so cross-play can be forecast as well as measured.
    Each trial's entry is kept in its scores folder (FORECAST_NAME) with what it was computed
    from, and computed again when any of that differs."""
    from bench.score import score_recording
    from sim.files import write_atomic

    made_with = json.loads(json.dumps({"envelope": envelope.to_json(), "sim_trials": plan.sim_trials,
                                       "config": sim_config(plan).to_dict()}))
    entries = []
    for k in range(plan.trials):
        rec = out / "recordings" / f"contest-{name}-{k}"
        kept = out / "scores" / f"{name}-{k}" / FORECAST_NAME
        key = {**made_with, "seed": seed + 1000 * k, "recording": rec.name}
        try:
            doc = json.loads(kept.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            doc = None
        if isinstance(doc, dict) and doc.get("format") == FORECAST_FORMAT and doc.get("made_with") == key:
            entries.append(doc["trial"])
            continue
        s = score_recording(rec, envelope=envelope, sim_trials=plan.sim_trials, seed=seed + 1000 * k,
                            config=sim_config(plan), tracks=None if tracked is None else tracked.get(str(rec)))
        if tracked is not None:
            tracked[str(rec)] = s.tracks
        entry = trial_entry(s.summary)
        kept.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(kept, (json.dumps({"format": FORECAST_FORMAT, "made_with": key, "trial": entry}) + "\n").encode())
        entries.append(entry)
    return entries


def _play(out: Path, reality_file: str, champions: dict[str, dict[str, Path]], fitted: Any, plan: DemoPlan,
          seed: int, results: dict[str, Any], suffix: str, resume: bool = False,
          tracked: dict[str, Any] | None = None, starts: TwinStarts | None = None,
          then: Callable[[str], Callable[[], None] | None] = lambda name: None,
          ) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    """Cross-play: the fitted predator against the perfect prey and the other way round; on the
    bench, and as the fitted envelope's simulation forecasts it (every pairing simulated with it)."""
    cross_sets = {}
    cross = dict(round_sets(champions, suffix)[2:])  # the two cross sets, by name
    for key, (pred_set, prey_set) in CROSS_SETS:
        name = key.replace("_", "-") + suffix
        champs = cross[name]
        _say(f"cross-play: the {pred_set} predator against the {prey_set} prey, from the same starts")
        # the simulated side of these scores uses the fitted envelope: the best model of the bench
        cross_sets[key] = _bench(out, reality_file, name, champs, fitted, plan, seed, resume, tracked, starts,
                                 then(name))
    play = cross_play({"fitted": results["fitted"]["per_trial"], "perfect": results["perfect"]["per_trial"],
                       **{k: v["per_trial"] for k, v in cross_sets.items()}}, seed=seed)
    for sp in ("predator", "prey"):
        c = play[sp]
        _say(f"cross-play {sp}: fitted champion {c['fitted']['mean']:.3f}, perfect champion "
             f"{c['perfect']['mean']:.3f} on the bench against the same opponents "
             f"(difference {c['difference']['mean']:+.3f}, 95 % {c['difference']['ci95']})")
    _say("cross-play forecast: the perfect set's trials simulated with the fitted envelope too")
    forecast = cross_play({"fitted": results["fitted"]["per_trial"],
                           "perfect": fitted_forecasts(out, "perfect" + suffix, fitted, plan, seed, tracked),
                           **{k: v["per_trial"] for k, v in cross_sets.items()}}, seed=seed, side="sim")
    for sp in ("predator", "prey"):
        c = forecast[sp]
        band = c["bench_band"]
        _say(f"cross-play {sp} as the fitted envelope forecasts it: fitted champion {c['fitted']['mean']:.3f}, "
             f"perfect champion {c['perfect']['mean']:.3f} (difference {c['difference']['mean']:+.3f}, "
             f"95 % {c['difference']['ci95']})"
             + ("" if band is None else f"; the bench's {band['bench']:+.3f} has p {band['p']} in its band "
                f"{band['band95']}"))
    return play, forecast, cross_sets


def run_demo(*, out: Path, seed: int | None = None, quick: bool = False, reality: str | None = None,
             overrides: dict[str, Any] | None = None, resume: bool = False) -> int:
    """The whole job; returns the exit status. `overrides` changes fields of the plan (e.g. generations).

    `resume`: go on with the run in `out` with the options it was started with (demo-plan.json;
    an option given that differs is refused). Its complete calibration recordings and its
    recorded and scored contest trials are kept, its evolution runs continued; calibration,
    champion selection and the figures are computed again (they are deterministic).
    """
    from bench.adequacy import briefly, replay, verdicts
    from bench.demo_report import walls_warnings, write_demo_report
    from bench.realities import read_reality, reality_path
    from bench.refine import envelope_change
    from calibration.calibrate import calibrate
    from calibration.report import write_report
    from sim.envelope import perfect_preset, write_envelope

    if out.exists() and not out.is_dir():
        raise CliError(f"{out}: exists and is not a directory")
    changes = {k: v for k, v in (overrides or {}).items() if v is not None}
    if resume:
        doc = resumed_options(out, {"reality": reality, "quick": quick or None, "seed": seed, **changes})
        reality, quick, seed = doc["reality"], doc["quick"], doc["seed"]
        plan = DemoPlan(**doc["plan"])
    else:
        reality = reality or "thesis-like"
        seed = 2005 if seed is None else seed
        plan = dataclasses.replace(QUICK if quick else FULL, **changes)
    assert reality is not None and seed is not None
    real = read_reality(reality)  # refuses a bad profile before any work
    reality_file = str(reality_path(reality).resolve())
    out.mkdir(parents=True, exist_ok=True)
    from sim.files import write_atomic

    plan_doc = (json.dumps(plan_document(reality, quick, seed, plan), indent=1) + "\n").encode()
    if not resume or (out / PLAN_NAME).read_bytes() != plan_doc:  # a resumed run may have been given more rounds
        write_atomic(out / PLAN_NAME, plan_doc)
    t0 = time.monotonic()
    _say(f"virtual bench with reality '{reality}' ({'quick' if quick else 'full'} run) -> {out}"
         + (" (resumed)" if resume else ""))
    if plan.kv_turn is not None:
        _say(f"simulator: the yaw-servo gain drawn per contest from [{plan.kv_turn[0]:g}, {plan.kv_turn[1]:g}] "
             "(evolution, champions, forecasts and scores; the twin keeps its own)")
    bodies = _genomes(out, seed)
    recs = _calibration(out, reality_file, bodies, plan, seed, resume)
    rate = recording_rate(out / "recordings") or RATE_GUESS_B_S
    trials = plan.rounds * 4 * plan.trials  # both sets and both cross pairings, every round
    if resume:
        trials -= sum(1 for r in (out / "recordings").glob("contest-*") if "poor-timing" not in r.name
                      and complete_recording(r))
    need_space(out, trials * rate * (plan.trial_seconds + TRIAL_EXTRA_S) + plan.rounds * 2 * RUN_STORE_B,
               f"the rest of the run ({trials} contest trials of {plan.trial_seconds:.0f} s at {rate / 1e6:.1f} "
               f"MB/s, as its calibration recordings took, and {plan.rounds * 2} evolution runs)")
    perfect = perfect_preset()
    rounds: list[dict[str, Any]] = []
    runs: dict[str, Path] = {}
    tracked: dict[str, Any] = {}  # recording -> its tracks: a recording is tracked once over the rounds
    previous = None
    last_scores: dict[str, list[dict[str, Any]]] = {}  # the round before's trials per set
    chosen: dict[str, Any] = {}
    with TwinStarts() as starts:
        for rnd in range(1, plan.rounds + 1):
            suffix = "" if rnd == 1 else f"-round{rnd}"
            if rnd == 1:
                _say(f"calibrating from the {len(recs)} calibration recordings (tracking, fits)")
                cal = calibrate([str(r) for r in recs])
            else:  # every recording so far, the last round's envelope as the prior for what they do not show
                from calibration.recording import read_recording
                from calibration.track import track_recording

                _say(f"round {rnd}: recalibrating from all {len(recs)} recordings so far")
                tracks = [tracked.get(str(r)) or track_recording(read_recording(r)) for r in recs]
                cal = calibrate([str(r) for r in recs], prior=previous, allow_prior=True, tracks=tracks)
            tracked.update({str(r.path): t for r, t in zip(cal.recordings, cal.tracks, strict=True)})
            write_envelope(cal.envelope, out / "envelope.json")
            if plan.rounds > 1:
                (out / "rounds").mkdir(exist_ok=True)
                write_envelope(cal.envelope, out / "rounds" / f"envelope-{rnd}.json")
            divergence = replay(cal)
            said = verdicts(divergence)
            write_report(cal, out / f"calibration{suffix}", ([d.row() for d in divergence], said))
            for line in briefly(said, divergence, cal):
                _say(f"warning: {line}")
            fitted = cal.envelope
            change = None if previous is None else envelope_change(previous, fitted)
            _say(
                f"fitted envelope -> {out / 'envelope.json'} (report {out / f'calibration{suffix}' / 'report.html'}): "
                f"actuation latency {fitted.actuation_latency_s.estimate * 1000:.0f} ms"
                + ("" if fitted.actuation_accel_cm_s2 is None
                   else f" (then a ramp at {fitted.actuation_accel_cm_s2.estimate:.0f} cm/s^2)")
                + ("" if fitted.motor_speed_scale is None
                   else f", wheel speeds times {fitted.motor_speed_scale.low:.2f}-{fitted.motor_speed_scale.high:.2f}"
                        + (" (batteries, drawn together)" if fitted.motor_speed_scale_shared else " (battery)"))
                + f", IR latency "
                f"{fitted.ir_latency_s.estimate * 1000:.0f} ms, IR range {fitted.ir_max_range_cm.estimate:.1f} cm"
                + ("" if fitted.ir_beam_half_angle_deg is None
                   else " along the beam's axis alone" if fitted.ir_beam_half_angle_deg.high == 0
                   else f" in a cone of {fitted.ir_beam_half_angle_deg.estimate:g} deg")
                + ("" if change is None else f"; moved {change['mean']} on average, most in {change['largest']}")
            )
            sets = {"fitted": fitted, "perfect": perfect}
            results = {}
            champions = {}
            prepared = _prepare_sets(out, sets, suffix, plan, seed + rnd - 1, runs, resume)
            for name in sets:
                runs[name], champions[name], chosen[name + suffix] = prepared[name]
            order = round_sets(champions, suffix)
            after = {order[i][0]: order[i + 1] for i in range(len(order) - 1)}

            then = partial(_start_next, starts=starts, after=after, out=out, reality=reality_file, plan=plan,
                           seed=seed)

            trial_scores: dict[str, list[dict[str, Any]]] = {}
            for name, env in sets.items():
                champs = champions[name]
                results[name] = _bench(out, reality_file, name + suffix, champs, env, plan, seed, resume, tracked,
                                       starts, then(name + suffix), trial_scores.setdefault(name, []))
                r = results[name]
                _say(
                    f"'{name}' controllers: transfer ratio predator {r['transfer_ratio']['predator']}, prey "
                    f"{r['transfer_ratio']['prey']}, total {r['transfer_ratio_total']}{_null_note(r)}"
                )
                for line in walls_warnings(name + suffix, r):
                    _say(f"warning: {line}")
            play, forecast, cross_sets = _play(out, reality_file, champions, fitted, plan, seed, results, suffix,
                                               resume, tracked, starts, then)
            new = [out / t for res in (*results.values(), *cross_sets.values()) for t in res["recordings"]]
            moves = None if not last_scores else {
                name: brier_change(last_scores[name], trial_scores[name], seed=seed) for name in sets}
            rounds.append(_round_row(rnd, results, play, change, len(recs), forecast, moves))
            if moves:
                _say("Brier score's change from round " + str(rnd - 1) + ": " + "; ".join(
                    f"{name} {m['observed']:+.3f} (an exactly right simulation {m['expected']:+.3f}, p {m['p']})"
                    for name, m in moves.items() if m is not None))
            recs = recs + new
            previous = fitted
            last_scores = trial_scores
    summary = {
        "reality": reality,
        "quick": quick,
        "seed": seed,
        "plan": dataclasses.asdict(plan),
        "fitted_envelope": key_values(fitted),
        "reality_profile": reality_key_values(real, plan.reality_model),
        "controllers": results,
        "cross_play": play,
        "cross_play_sim": forecast,
        "cross_sets": {k: {"trials": v["trials"], "bench_fitness": v["bench_fitness"], "per_trial": v["per_trial"],
                           "timing_repeats": v["timing_repeats"]} for k, v in cross_sets.items()},
        "rounds": rounds,
        "champions": chosen,
        "elapsed_s": round(time.monotonic() - t0, 1),
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    page = write_demo_report(out, summary, fitted, real)
    _say(f"done in {summary['elapsed_s']} s: {page} and {out / 'summary.json'}")
    return 0
