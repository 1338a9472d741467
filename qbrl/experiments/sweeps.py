"""Sweeps: configurations × runs on any ``concurrent.futures.Executor``, streamed to a tidy CSV.

A :class:`SweepConfig` is one agent setting (problem, agent kind, backend, protocol, horizon,
samples or budget, steps); a :class:`Sweep` is a list of them, a number of runs and a seed.
Run r of every configuration uses :func:`qbrl.experiments.run_seeds` (seed, r): the environment
stream is the same for every agent (common random numbers), so configurations compare paired.

Execution (:func:`run_sweep`) submits one task per (configuration, run) to an executor — serial
(:class:`SerialExecutor`), a local process pool (the default, one worker per core) or a Dask
cluster (:func:`make_executor` with ``"tcp://HOST:PORT"``, through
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
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import csv
import functools
import hashlib
import io
import json
import multiprocessing
import os
import signal
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..io import atomic_write, output_lock
from ..problems import load
from .agents import AGENT_KINDS, PROTOCOLS, protocol_agents
from .environment import Environment
from .episodes import run_episode, run_seeds
from .progress import Progress
from .summary import STEP_COLUMNS, step_rows

__all__ = [
    "SweepConfig", "Sweep", "SweepResult", "SWEEP_COLUMNS", "CONFIG_COLUMNS", "RUN_COLUMNS",
    "SerialExecutor", "make_executor", "run_task", "run_sweep", "read_rows", "SweepProgress",
    "count_finished_runs", "sweep_rows", "DASK_TIMEOUT",
]

DASK_TIMEOUT = 10.0  # seconds to wait for a Dask scheduler before giving up with one line

CONFIG_COLUMNS = ("config_hash", "label", "problem", "agent", "backend", "protocol", "schedule",
                  "horizon", "samples", "budget", "reward_samples", "observation_samples", "steps", "seed")
_STEP_ONLY = tuple(c for c in STEP_COLUMNS if c not in ("problem", "agent", "plan_wall_s"))
SWEEP_COLUMNS = CONFIG_COLUMNS + ("agent_name",) + _STEP_ONLY
RUN_COLUMNS = ("config_hash", "label", "seed", "run", "steps", "wall_s")


@dataclass(frozen=True)
class SweepConfig:
    """One agent setting of a sweep (see the module docstring).

    ``agent`` is a kind of :data:`qbrl.experiments.AGENT_KINDS`, configured for ``protocol`` by
    :func:`qbrl.experiments.protocol_agents` (under ``emulated`` a quantum agent becomes the
    emulated one; under ``budget`` the budget is ``budget`` or ceil(l / P̂)). ``runs`` overrides
    the sweep's run count for this configuration (e.g. fewer runs for the slow ``aer`` agent) and
    is not part of the hash, so more runs can be added later and resumed.
    """

    problem: str
    agent: str
    backend: str = "ideal"
    protocol: str = "samples"
    schedule: str = "exponential"
    horizon: int = 2
    samples: int = 5
    budget: int | None = None
    reward_samples: int | None = None
    observation_samples: int | None = None
    steps: int = 50
    label: str | None = None
    runs: int | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if self.agent not in AGENT_KINDS:
            raise ValueError(f"unknown agent {self.agent!r}; choose from {AGENT_KINDS}")
        if self.protocol not in PROTOCOLS:
            raise ValueError(f"unknown protocol {self.protocol!r}; choose from {PROTOCOLS}")
        for name in ("horizon", "samples", "steps", "budget", "runs", "reward_samples", "observation_samples"):
            v = getattr(self, name)
            if v is None and name in ("budget", "runs", "reward_samples", "observation_samples"):
                continue
            low = 0 if name in ("steps", "reward_samples", "observation_samples") else 1
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < low:
                raise ValueError(f"SweepConfig.{name} must be an int >= {low}, got {v!r}")
            object.__setattr__(self, name, int(v))
        if self.label is None:
            object.__setattr__(self, "label", f"{self.problem}/{self.protocol}/{self.agent}"
                               + (f"-{self.backend}" if self.agent == "quantum" else "") + f"/l={self.samples}")

    def key(self) -> dict:
        """The fields that define the records (everything but ``label`` and ``runs``)."""
        d = asdict(self)
        d.pop("label")
        d.pop("runs")
        return d

    def hash(self) -> str:
        """12 hex digits of SHA-256 over the canonical JSON of :meth:`key`."""
        text = json.dumps(self.key(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:12]


@dataclass(frozen=True)
class Sweep:
    """Configurations × runs from one seed; run r of each uses ``run_seeds(seed, r)``."""

    configs: tuple[SweepConfig, ...]
    runs: int
    seed: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "configs", tuple(self.configs))
        if not self.configs:
            raise ValueError("a sweep needs at least one configuration")
        if isinstance(self.runs, bool) or int(self.runs) != self.runs or self.runs < 1:
            raise ValueError(f"runs must be a positive int, got {self.runs!r}")
        if isinstance(self.seed, bool) or int(self.seed) != self.seed or self.seed < 0:
            raise ValueError(f"seed must be a non-negative int, got {self.seed!r}")
        hashes = [c.hash() for c in self.configs]
        if len(set(hashes)) != len(hashes):
            dup = sorted({c.label for c, h in zip(self.configs, hashes) if hashes.count(h) > 1})
            raise ValueError(f"configurations listed twice: {dup}")
        labels = [c.label for c in self.configs]
        if len(set(labels)) != len(labels):
            raise ValueError(f"configuration labels must be unique: {labels}")

    def runs_of(self, config: SweepConfig) -> int:
        return int(config.runs if config.runs is not None else self.runs)

    def tasks(self) -> list[tuple[SweepConfig, int]]:
        """Every (configuration, run) in canonical order."""
        return [(c, r) for c in self.configs for r in range(self.runs_of(c))]


@functools.lru_cache(maxsize=16)
def _network(spec: str):
    # one network object per problem and process: its caches (tables, compiled circuits) are reused
    return load(spec)


def run_task(config: SweepConfig, seed: int, run: int) -> tuple[list[dict], float]:
    """Run ``config`` once (run index ``run`` of seed ``seed``): ``(rows, wall seconds)``.

    A pure function of its arguments (up to wall time): executors may run it anywhere.
    """
    t0 = time.perf_counter()
    ddn = _network(config.problem)
    agent, = protocol_agents(
        config.protocol, [config.agent], ddn, budget=config.budget, horizon=config.horizon,
        samples=config.samples, backend=config.backend, schedule=config.schedule,
        reward_samples=config.reward_samples, observation_samples=config.observation_samples,
    )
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


class SerialExecutor(cf.Executor):
    """Runs each task at submission, in this process (for tests and debugging)."""

    def submit(self, fn, /, *args, **kwargs):  # noqa: D102
        fut: cf.Future = cf.Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # handed to the caller through the future
            fut.set_exception(exc)
        return fut


def _ignore_sigint() -> None:
    """Pool workers leave Ctrl-C to the parent, which stops them (no traceback from every worker)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def make_executor(scheduler: str | None = None, *, workers: int | None = None,
                  timeout: float = DASK_TIMEOUT) -> cf.Executor:
    """``"serial"``, ``"process"``/``None`` (a process pool, ``workers`` = cores by default) or a
    Dask scheduler address ``"tcp://HOST:PORT"`` (needs the ``distributed`` extra). A scheduler that
    does not answer within ``timeout`` seconds (default :data:`DASK_TIMEOUT`) raises ``ValueError``.

    The caller owns the executor and must shut it down (``with make_executor(...) as ex:``).
    """
    if scheduler in (None, "process", "processes"):
        n = workers or os.cpu_count() or 1
        return cf.ProcessPoolExecutor(max_workers=n, mp_context=multiprocessing.get_context("spawn"),
                                      initializer=_ignore_sigint)
    if scheduler == "serial":
        return SerialExecutor()
    if isinstance(scheduler, str) and "://" in scheduler:
        try:
            from distributed import Client
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise ValueError("--scheduler needs dask.distributed: pip install 'qbrl[distributed]'") from exc
        try:
            client = Client(scheduler, timeout=f"{float(timeout)}s")
        except (OSError, TimeoutError) as exc:
            raise ValueError(f"cannot reach the Dask scheduler {scheduler} within {float(timeout):g} s "
                             f"({type(exc).__name__}); is it running? (--scheduler-timeout waits longer)") from None
        except ValueError as exc:
            raise ValueError(f"bad Dask scheduler address {scheduler!r}: {exc}") from None
        return _DaskExecutor(client)
    raise ValueError(f"scheduler must be 'serial', 'process' or a Dask address tcp://HOST:PORT, got {scheduler!r}")


class _DaskExecutor(cf.Executor):
    """``Client.get_executor()`` that also closes its client on shutdown."""

    def __init__(self, client) -> None:
        self.client, self._ex = client, client.get_executor()

    def submit(self, fn, /, *args, **kwargs):  # noqa: D102
        return self._ex.submit(fn, *args, **kwargs)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._ex.shutdown(wait=wait)
        self.client.close()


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


def read_rows(path: str | os.PathLike) -> list[dict[str, str]]:
    """The rows of a sweep CSV as dicts of strings (no type conversion)."""
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _key(row: dict) -> tuple[str, str, int]:
    return row["config_hash"], str(row["seed"]), int(row["run"])


def _finished(path: Path, columns: Sequence[str]) -> dict[tuple, list[dict]]:
    """Every finished run in ``path``: ``{(hash, seed, run): rows}``. A run is finished when it has
    one row per step 0..steps-1 (``steps`` is a column); truncated and incomplete runs are dropped."""
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            lines = fh.read().splitlines(keepends=True)
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not a sweep CSV (not UTF-8 text); use another --out or resume=False") from None
    if not lines:
        return {}
    if not lines[-1].endswith("\n"):
        lines = lines[:-1]  # a kill mid-write: the last line is truncated
    reader = csv.DictReader(lines)
    if reader.fieldnames is not None and tuple(reader.fieldnames) != tuple(columns):
        raise ValueError(f"{path}: columns differ from a sweep CSV; use a new file or resume=False")
    groups: dict[tuple, list[dict]] = {}
    for row in reader:
        if None in row or any(v is None for v in row.values()):
            continue  # malformed (truncated) row
        try:
            groups.setdefault(_key(row), []).append(row)
        except ValueError:
            continue  # a run index that is not a number: not a row we wrote
    out = {}
    for k, rows in groups.items():
        try:
            steps = int(rows[0]["steps"])
            ts = sorted(int(r["t"]) for r in rows)
        except ValueError:
            continue
        if ts == list(range(steps)) and all(r["steps"] == rows[0]["steps"] for r in rows):
            out[k] = rows
    return out


def count_finished_runs(path: str | os.PathLike) -> int:
    """Number of finished runs in a sweep CSV (0 for a file that is not one)."""
    try:
        return len(_finished(Path(path), SWEEP_COLUMNS))
    except (OSError, ValueError):
        return 0


def sweep_rows(rows: Iterable[dict], sweep: Sweep) -> list[dict]:
    """The rows of ``sweep`` alone (its configurations, seed and run indices)."""
    wanted = {(c.hash(), str(sweep.seed), r) for c, r in sweep.tasks()}
    return [r for r in rows if _key(r) in wanted]


def _load_existing(path: Path, columns: Sequence[str], sweep: Sweep) -> tuple[dict[tuple, list[dict]], dict[tuple, list[dict]]]:
    """Finished runs already in ``path``, split into ``(this sweep's, others)``; incomplete runs dropped."""
    done = _finished(path, columns)
    wanted = {(c.hash(), str(sweep.seed), r) for c, r in sweep.tasks()}
    steps = {c.hash(): c.steps for c in sweep.configs}
    mine = {k: v for k, v in done.items() if k in wanted and int(v[0]["steps"]) == steps[k[0]]}
    others = {k: v for k, v in done.items() if k not in mine}
    return mine, others


def _write(path: Path, columns: Sequence[str], rows: Iterable[dict]) -> None:
    with atomic_write(path, newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(columns))
        w.writeheader()
        w.writerows(rows)


MAX_POOL_RESTARTS = 3  # local pools started again after a worker died, per sweep call


class _RunWriter:
    """Appends finished runs to the sweep CSV and its ``.runs.csv``, each in one write, flushed
    and fsynced: a kill leaves a run either whole on disk or absent, never a torn row."""

    def __init__(self, fh, fr, seed: int) -> None:
        self.fh, self.fr, self.seed = fh, fr, seed
        self.buf = io.StringIO()
        self.rows = csv.DictWriter(self.buf, fieldnames=list(SWEEP_COLUMNS))
        self.runs = csv.DictWriter(self.buf, fieldnames=list(RUN_COLUMNS))
        self.written: set[tuple[str, int]] = set()

    def _append(self, fh, writer: csv.DictWriter, rows: list[dict]) -> None:
        self.buf.seek(0)
        self.buf.truncate()
        writer.writerows(rows)
        fh.write(self.buf.getvalue())
        fh.flush()
        os.fsync(fh.fileno())

    def has(self, config: SweepConfig, run: int) -> bool:
        return (config.hash(), int(run)) in self.written

    def write(self, task: tuple[SweepConfig, int], rows: list[dict], wall: float) -> None:
        """The run's wall-time row first, then its rows: a kill between the two leaves a stray
        timing row (dropped on resume, as its run is not finished), never a finished run without
        its timing row."""
        self.written.add((task[0].hash(), int(task[1])))
        if rows:
            r0 = rows[0]
            self._append(self.fr, self.runs, [{"config_hash": r0["config_hash"], "label": r0["label"],
                                               "seed": self.seed, "run": r0["run"], "steps": len(rows),
                                               "wall_s": f"{wall:.4f}"}])
        self._append(self.fh, self.rows, rows)


def _runs_path(path: Path) -> Path:
    return path.with_name(path.stem + ".runs.csv")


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
    existing: dict[tuple, list[dict]] = {}
    others: dict[tuple, list[dict]] = {}
    walls: dict[tuple, dict] = {}
    if resume and path.exists():
        existing, others = _load_existing(path, SWEEP_COLUMNS, sweep)
        if runs_path.exists():
            with contextlib.suppress(ValueError, KeyError, csv.Error):
                walls = {_key(r): r for r in read_rows(runs_path) if _key(r) in existing or _key(r) in others}
    _write(path, SWEEP_COLUMNS, (r for rows in (*existing.values(), *others.values()) for r in rows))
    _write(runs_path, RUN_COLUMNS, walls.values())
    tasks = sweep.tasks()
    todo = [(c, r) for c, r in tasks if (c.hash(), str(sweep.seed), r) not in existing]
    total, done = len(tasks), len(tasks) - len(todo)
    skipped = done
    if progress is not None:
        progress(done, total)
    own = executor is None
    if stop_after is not None:
        todo = todo[: max(int(stop_after), 0)]
    ex = first = make_executor() if own else executor
    replacements: list[cf.Executor] = []  # pools started after a worker died: ours to shut down
    new = 0
    try:
        with open(path, "a", newline="") as fh, open(runs_path, "a", newline="") as fr:
            out = _RunWriter(fh, fr, sweep.seed)
            pending, restarts = list(todo), 0
            while pending:
                futures = {ex.submit(run_task, c, sweep.seed, r): (c, r) for c, r in pending}
                try:
                    for fut in cf.as_completed(futures):
                        out.write(futures[fut], *fut.result())
                        new, done = new + 1, done + 1
                        if progress is not None:
                            progress(done, total)
                    pending = []
                except BrokenProcessPool:  # a worker died (killed, out of memory): redo what it lost
                    restarts += 1
                    if restarts > MAX_POOL_RESTARTS:
                        raise RuntimeError(f"sweep workers died {restarts} times; the {done} finished run(s) are "
                                           f"kept in {path}: rerun to resume") from None
                    saved = [f for f, t in futures.items() if f.done() and not f.cancelled() and f.exception() is None
                             and not out.has(*t)]
                    for f in saved:
                        out.write(futures[f], *f.result())
                        new, done = new + 1, done + 1
                        if progress is not None:
                            progress(done, total)
                    pending = [t for t in futures.values() if not out.has(*t)]
                    ex = make_executor("process", workers=getattr(ex, "_max_workers", None))
                    replacements.append(ex)
    finally:
        for e in ([first] if own else []) + replacements:
            e.shutdown(wait=True, cancel_futures=True)
    complete = done == total
    if complete:
        _canonicalise(path, runs_path, sweep)
    return SweepResult(path=path, runs_path=runs_path, done=new, skipped=skipped, total=total,
                       complete=complete, wall_s=time.perf_counter() - t0, kept=len(others))


def _canonicalise(path: Path, runs_path: Path, sweep: Sweep) -> None:
    """Rewrite both files in canonical order: this sweep's rows by configuration order, run, t;
    then kept rows of other seeds, runs or configurations by (hash, seed, run, t)."""
    order = {c.hash(): i for i, c in enumerate(sweep.configs)}
    wanted = {(c.hash(), str(sweep.seed), r) for c, r in sweep.tasks()}

    def key(r):
        if _key(r) in wanted:
            return (0, order[r["config_hash"]], "", int(r["run"]), int(r.get("t", 0)))
        return (1, 0, f"{r['config_hash']}/{int(r['seed']):012d}", int(r["run"]), int(r.get("t", 0)))

    rows = read_rows(path)
    rows.sort(key=key)
    _write(path, SWEEP_COLUMNS, rows)
    runs = read_rows(runs_path)
    runs.sort(key=key)
    _write(runs_path, RUN_COLUMNS, runs)
