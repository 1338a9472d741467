"""Sweeps: configurations × runs on any ``concurrent.futures.Executor``, streamed to a tidy CSV.

A :class:`SweepConfig` is one agent setting (problem, agent kind, backend, protocol, horizon,
samples or budget, steps); a :class:`Sweep` is a list of them, a number of runs and a seed.
Run r of every configuration uses :func:`qbrl.experiments.run_seeds` (seed, r): the environment
stream is the same for every agent (common random numbers), so configurations compare paired.

Execution (:func:`run_sweep`) submits one task per (configuration, run) to an executor — serial
(:class:`SerialExecutor`), a local process pool (the default, one worker per core) or a Dask
cluster (:func:`make_pool` with ``"tcp://HOST:PORT"``, through
``distributed.Client(...).get_executor()``). A task is a pure function of (configuration, seed,
run), so the records are identical whatever the executor.

Output: one CSV row per step (:data:`SWEEP_COLUMNS`: the configuration's columns, its
:meth:`SweepConfig.hash`, then the step columns of :func:`qbrl.experiments.step_rows` without
wall times), appended as runs finish and rewritten in canonical order (configuration, run, t)
when the sweep completes, so equal seeds give byte-identical files. Per-run wall times go to a
sidecar ``FILE.runs.csv``. An interrupted sweep resumes: finished runs are kept and skipped,
incomplete ones (a run is written in one piece, but a kill can truncate it) are dropped and redone.
Finished runs the sweep does not ask for (other seeds, run indices beyond ``runs``, other
configurations) are never dropped: they stay in the file, after this sweep's rows
(:attr:`SweepResult.kept` counts them); read this sweep's rows alone with :func:`sweep_rows`.
Rewrites of the whole file are atomic (:mod:`qbrl.io`); appends during the run are flushed per run.

A configuration holds names (it is JSON); a task turns them into objects once: it builds one
agent per run, whose planner holds its belief estimator (a quantum agent's executor and
schedule) for every step. The parts live in :mod:`~qbrl.experiments.sweep_config` (what runs),
:mod:`~qbrl.experiments.sweep_files` (the CSV files) and :mod:`~qbrl.experiments.pools` (where it
runs); this module runs them and keeps their public names importable from here.
"""

from __future__ import annotations

import concurrent.futures as cf
import functools
import os
import time
from collections.abc import Callable
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..io import output_lock
from ..problems import load
from .agents import Agent, protocol_agents
from .environment import Environment
from .episodes import run_episode, run_seeds
from .pools import DASK_TIMEOUT, SerialExecutor, make_executor, make_pool
from .progress import Progress
from .summary import step_rows
from .sweep_config import CONFIG_COLUMNS, RUN_COLUMNS, SWEEP_COLUMNS, Sweep, SweepConfig
from .sweep_files import (
    _canonicalise,
    _runs_path,
    _RunWriter,
    _start_files,
    count_finished_runs,
    read_rows,
    sweep_rows,
)

__all__ = [
    "SweepConfig", "Sweep", "SweepResult", "SWEEP_COLUMNS", "CONFIG_COLUMNS", "RUN_COLUMNS",
    "SerialExecutor", "make_pool", "make_executor", "run_task", "run_sweep", "read_rows", "SweepProgress",
    "count_finished_runs", "sweep_rows", "DASK_TIMEOUT",
]


@functools.lru_cache(maxsize=16)
def _network(spec: str):
    # one network object per problem and process: its caches (tables, compiled circuits) are reused
    return load(spec)


def _config_agent(config: SweepConfig, ddn) -> Agent:
    """The agent of ``config`` on ``ddn`` (its problem's network).

    The configuration's names (agent kind, protocol, backend, schedule) become objects here, once:
    :func:`run_task` calls this once per run, and the agent's planner holds its belief estimator
    (for a quantum agent, the executor and schedule) for every step of the episode.
    """
    agent, = protocol_agents(
        config.protocol, [config.agent], ddn, budget=config.budget, horizon=config.horizon,
        samples=config.samples, backend=config.backend, schedule=config.schedule,
        reward_samples=config.reward_samples, observation_samples=config.observation_samples,
    )
    return agent


def run_task(config: SweepConfig, seed: int, run: int) -> tuple[list[dict], float]:
    """Run ``config`` once (run index ``run`` of seed ``seed``): ``(rows, wall seconds)``.

    A pure function of its arguments (up to wall time): executors may run it anywhere.
    """
    t0 = time.perf_counter()
    ddn = _network(config.problem)
    agent = _config_agent(config, ddn)
    env_seed, agent_seed = run_seeds(seed, run)
    env = Environment(ddn, np.random.default_rng(env_seed))
    episode = run_episode(agent, env, config.steps, rng=np.random.default_rng(agent_seed), run=run)
    head = {"config_hash": config.hash(), **{k: getattr(config, k) for k in CONFIG_COLUMNS[1:-1]},
            "seed": seed}
    rows = []
    for row in step_rows(ddn, episode):
        row["agent_name"] = row.pop("agent")
        row.pop("problem")
        row.pop("plan_wall_s")
        rows.append({**head, **row})
    return rows, time.perf_counter() - t0


def SweepProgress(label: str = "sweep", **options) -> Progress:  # noqa: N802 - kept name
    """The progress bar over a sweep's runs (see :class:`qbrl.experiments.progress.Progress`)."""
    return Progress(label, unit="runs", **options)


@dataclass(frozen=True)
class SweepResult:
    """What :func:`run_sweep` did: files, runs done now, runs skipped as already finished."""

    path: Path
    runs_path: Path
    done: int
    skipped: int
    total: int
    complete: bool
    wall_s: float
    kept: int = 0  # finished runs of other seeds, run counts or configurations kept in the file


MAX_POOL_RESTARTS = 3  # local pools started again after a worker died, per sweep call


class _Pools:
    """The executor a sweep runs on (a local process pool when none is given) and the pools it
    starts again after a worker died; on exit it shuts down those it started."""

    def __init__(self, executor: cf.Executor | None) -> None:
        self.current = make_pool() if executor is None else executor
        self.owned = [self.current] if executor is None else []

    def restart(self) -> cf.Executor:
        """A fresh local pool of the same size as the current one (which lost a worker)."""
        self.current = make_pool("process", workers=getattr(self.current, "_max_workers", None))
        self.owned.append(self.current)
        return self.current

    def __enter__(self) -> _Pools:
        return self

    def __exit__(self, *exc) -> None:
        for e in self.owned:
            e.shutdown(wait=True, cancel_futures=True)


class _Tally:
    """Writes finished runs and counts them: ``new`` this call, ``done`` in all (with the skipped
    ones) out of ``total``, reported to ``progress(done, total)`` after each."""

    def __init__(self, out: _RunWriter, *, done: int, total: int,
                 progress: Callable[[int, int], None] | None) -> None:
        self.out, self.new, self.done, self.total, self.progress = out, 0, done, total, progress

    def record(self, task: tuple[SweepConfig, int], rows: list[dict], wall: float) -> None:
        self.out.write(task, rows, wall)
        self.new, self.done = self.new + 1, self.done + 1
        if self.progress is not None:
            self.progress(self.done, self.total)


def _salvage(futures: dict[cf.Future, tuple[SweepConfig, int]], tally: _Tally) -> list[tuple[SweepConfig, int]]:
    """After a worker died: record the runs that had finished but were not written yet; return
    the runs to do again (every submitted one not written)."""
    saved = [f for f, t in futures.items() if f.done() and not f.cancelled() and f.exception() is None
             and not tally.out.has(*t)]
    for f in saved:
        tally.record(futures[f], *f.result())
    return [t for t in futures.values() if not tally.out.has(*t)]


def _run_tasks(todo: list[tuple[SweepConfig, int]], seed: int, pools: _Pools, tally: _Tally, path: Path) -> None:
    """Run every task of ``todo``, recording each as it finishes; a local pool that lost a worker
    (killed, out of memory) is started again, at most :data:`MAX_POOL_RESTARTS` times, and what
    it lost is done again."""
    pending, restarts, ex = list(todo), 0, pools.current
    while pending:
        futures = {ex.submit(run_task, c, seed, r): (c, r) for c, r in pending}
        try:
            for fut in cf.as_completed(futures):
                tally.record(futures[fut], *fut.result())
            pending = []
        except BrokenProcessPool:  # a worker died (killed, out of memory): redo what it lost
            restarts += 1
            if restarts > MAX_POOL_RESTARTS:
                raise RuntimeError(f"sweep workers died {restarts} times; the {tally.done} finished run(s) are "
                                   f"kept in {path}: rerun to resume") from None
            pending = _salvage(futures, tally)
            ex = pools.restart()


def run_sweep(
    sweep: Sweep, path: str | os.PathLike, *, executor: cf.Executor | None = None, resume: bool = True,
    progress: Callable[[int, int], None] | None = None, stop_after: int | None = None,
) -> SweepResult:
    """Run every unfinished (configuration, run) of ``sweep`` on ``executor``; rows go to ``path``.

    ``executor`` defaults to a local process pool (shut down on return; a given one is left to
    the caller). ``resume=False`` starts the file afresh. ``progress(done, total)`` is called as
    runs finish (counting skipped ones). ``stop_after=N`` stops after N new runs, as an
    interruption would (for tests): the file then holds complete runs in completion order.
    ``path`` is locked for the call (:func:`qbrl.io.output_lock`): a second sweep on the same file
    is refused with the holder's pid. Each finished run is appended in one write, then flushed and
    fsynced, so a kill never leaves a torn row.
    """
    with output_lock(path):
        return _run_sweep(sweep, path, executor=executor, resume=resume, progress=progress, stop_after=stop_after)


def _run_sweep(
    sweep: Sweep, path: str | os.PathLike, *, executor: cf.Executor | None, resume: bool,
    progress: Callable[[int, int], None] | None, stop_after: int | None,
) -> SweepResult:
    path = Path(path)
    runs_path = _runs_path(path)
    t0 = time.perf_counter()
    existing, others = _start_files(path, sweep, resume)
    tasks = sweep.tasks()
    todo = [(c, r) for c, r in tasks if (c.hash(), str(sweep.seed), r) not in existing]
    total, skipped = len(tasks), len(tasks) - len(todo)
    if progress is not None:
        progress(skipped, total)
    if stop_after is not None:
        todo = todo[: max(int(stop_after), 0)]
    with _Pools(executor) as pools, open(path, "a", newline="") as fh, open(runs_path, "a", newline="") as fr:
        tally = _Tally(_RunWriter(fh, fr, sweep.seed), done=skipped, total=total, progress=progress)
        _run_tasks(todo, sweep.seed, pools, tally, path)
    complete = tally.done == total
    if complete:
        _canonicalise(path, runs_path, sweep)
    return SweepResult(path=path, runs_path=runs_path, done=tally.new, skipped=skipped, total=total,
                       complete=complete, wall_s=time.perf_counter() - t0, kept=len(others))
