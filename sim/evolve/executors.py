"""Where contests run: in this process, in a local process pool, or on a Ray cluster.

Executors get (predator, prey, seed) tasks (genomes travel pickled) and return outcomes in task order. Each
worker runs its share as one lockstep batch; a contest's outcome depends only on its task,
so every executor gives the same results.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from sim.config import ContestConfig
from sim.errors import SimError

Task = tuple[Any, Any, int]  # (predator Genome, prey Genome, contest seed)
_WORKER: dict[str, Any] = {}
CHUNKS_PER_WORKER = 1  # one lockstep batch per worker (2 or 3 per worker measured no faster)


class ExecutorError(SimError, RuntimeError):
    """An executor could not start (e.g. Ray not installed or unreachable)."""


def _setup(cfg_doc: dict[str, Any], envelopes_json: tuple[str, str]) -> None:
    from sim.config import config_from_dict
    from sim.envelope import parse_envelope

    _WORKER["cfg"] = config_from_dict({"contest": cfg_doc})
    _WORKER["envs"] = (parse_envelope(envelopes_json[0], "predator envelope"),
                       parse_envelope(envelopes_json[1], "prey envelope"))


def _worker_init(parent: int, cfg_doc: dict[str, Any], envelopes_json: tuple[str, str]) -> None:
    """A pool worker: exits when the run's process dies (even by SIGKILL), then sets up."""
    from sim.lifeline import die_with_parent

    die_with_parent(parent)
    _setup(cfg_doc, envelopes_json)


def _run_chunk_with(args: tuple[dict[str, Any], tuple[str, str]], tasks: Sequence[Task]) -> list:
    """Set the worker up for this run's settings (once per worker and run), then run the tasks."""
    key = json.dumps(args, sort_keys=True)
    if _WORKER.get("key") != key:
        _setup(*args)
        _WORKER["key"] = key
    return _run_chunk(tasks)


def _run_chunk(tasks: Sequence[Task]) -> list:
    from sim.world.evaluate import evaluate_contests

    return evaluate_contests(tasks, _WORKER["cfg"], _WORKER["envs"])


def _timed_chunk(tasks: Sequence[Task]) -> tuple[float, list]:
    """A chunk's outcomes and the seconds its worker spent on them (for the speed benchmark)."""
    t0 = time.perf_counter()
    out = _run_chunk(tasks)
    return time.perf_counter() - t0, out


def _chunks(tasks: Sequence[Task], n: int) -> list[list[Task]]:
    """n contiguous, nearly equal shares (order kept)."""
    n = max(1, min(n, len(tasks)))
    size, extra = divmod(len(tasks), n)
    out, start = [], 0
    for i in range(n):
        end = start + size + (1 if i < extra else 0)
        out.append(list(tasks[start:end]))
        start = end
    return out


class LocalExecutor:
    """workers = 1: contests run in this process; more: a pool of processes (spawned, sharing nothing)."""

    def __init__(self, cfg: ContestConfig, envelopes_json: tuple[str, str], workers: int | None = None):
        self.workers = workers or os.cpu_count() or 1
        self.args = (cfg.to_dict(), envelopes_json)
        self.pool: ProcessPoolExecutor | None = None
        self.chunk_seconds: list[float] = []
        if self.workers == 1:
            _setup(*self.args)
        else:
            self.pool = ProcessPoolExecutor(self.workers, mp_context=mp.get_context("spawn"),
                                            initializer=_worker_init, initargs=(os.getpid(), *self.args))

    def run(self, tasks: Sequence[Task]) -> list:
        """Outcomes of the tasks, in order. `chunk_seconds` then holds each chunk's compute time."""
        if self.pool is None:
            seconds, out = _timed_chunk(tasks)
            self.chunk_seconds = [seconds]
            return out
        out = []
        self.chunk_seconds = []
        for seconds, part in self.pool.map(_timed_chunk, _chunks(tasks, self.workers * CHUNKS_PER_WORKER)):
            out.extend(part)
            self.chunk_seconds.append(seconds)
        return out

    def close(self) -> None:
        """Stop the workers."""
        if self.pool is not None:
            self.pool.shutdown(cancel_futures=True)


class RayExecutor:
    """Contests as Ray tasks: `pip install 'gapbench[ray]'`; a local instance unless an address is given."""

    def __init__(self, cfg: ContestConfig, envelopes_json: tuple[str, str], workers: int | None = None,
                 address: str | None = None):
        try:
            import ray
        except ImportError:
            raise ExecutorError("the Ray executor needs Ray: pip install 'gapbench[ray]'") from None
        self.ray = ray
        try:
            if not ray.is_initialized():
                ray.init(address=address, include_dashboard=False, log_to_driver=False,
                         num_cpus=None if address else (workers or os.cpu_count()))
        except Exception as exc:  # noqa: BLE001 - Ray raises many kinds of connection errors
            raise ExecutorError(f"cannot start or reach Ray (address {address or 'local'}): {exc}") from None
        self.workers = workers or int(ray.cluster_resources().get("CPU", 1))
        self.args = (cfg.to_dict(), envelopes_json)
        # a module-level function travels by reference, so workers use their own module state
        self.remote = ray.remote(_run_chunk_with)

    def run(self, tasks: Sequence[Task]) -> list:
        """Outcomes of the tasks, in order."""
        args = self.ray.put(self.args)
        refs = [self.remote.remote(args, part) for part in _chunks(tasks, self.workers)]
        out: list = []
        for part in self.ray.get(refs):
            out.extend(part)
        return out

    def close(self) -> None:
        """Leave the Ray instance to its owner (a local one ends with the process)."""


def make_executor(kind: str, cfg: ContestConfig, envelopes_json: tuple[str, str], workers: int | None = None,
                  address: str | None = None) -> LocalExecutor | RayExecutor:
    """`local` or `ray`."""
    if kind == "local":
        return LocalExecutor(cfg, envelopes_json, workers)
    if kind == "ray":
        return RayExecutor(cfg, envelopes_json, workers, address)
    raise ExecutorError(f"unknown executor {kind!r} (local or ray)")


def envelopes_json(envs: tuple[Any, Any]) -> tuple[str, str]:
    """The two envelopes as JSON text (what workers receive)."""
    return json.dumps(envs[0].to_json()), json.dumps(envs[1].to_json())
