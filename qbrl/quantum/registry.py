"""The strategies of quantum rejection sampling, by name: one registry per kind.

- :data:`BACKENDS`: backend name → :class:`~qbrl.quantum.backends.Executor` factory
  (:func:`make_executor`);
- :data:`SCHEDULES`: schedule name → :class:`~qbrl.quantum.schedules.Schedule` factory
  (:func:`make_schedule`);
- :class:`QuantumSampler`: the frozen pair (executor, schedule) that
  :func:`qbrl.quantum.sample_many` runs.

Names are resolved here, once, at the edges that take them (``rejection_sample``, the ``make_*``
functions, the CLI, sweep configs); every layer below holds objects. CLI choices, sweep checks and
error messages read the keys of these tables, so a name is listed in one place. Importing this
module imports no Qiskit (the CLI builds its parser from it): the factories are imported when a
strategy is built.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # typing only: the classes are imported when a strategy is built
    from .backends import Executor
    from .schedules import Schedule

__all__ = [
    "Strategy", "BACKENDS", "SCHEDULES", "BACKEND_NAMES", "SCHEDULE_NAMES", "backend_names", "schedule_names",
    "make_executor", "make_schedule", "QuantumSampler",
]


@dataclass(frozen=True)
class Strategy:
    """One registered strategy: ``factory`` ("module:attribute" inside :mod:`qbrl.quantum`),
    fixed keyword arguments, a one-line ``summary`` (CLI help), and ``tags`` ("circuits": runs
    circuits; "aer": on Qiskit Aer; "cli": offered as a CLI choice)."""

    name: str
    factory: str
    summary: str
    options: Mapping[str, Any] = field(default_factory=dict)
    tags: frozenset[str] = frozenset({"cli"})

    def load(self):
        module, _, attr = self.factory.partition(":")
        return getattr(importlib.import_module(f"qbrl.quantum.{module}"), attr)


def _table(*entries: Strategy) -> Mapping[str, Strategy]:
    return MappingProxyType({e.name: e for e in entries})


BACKENDS: Mapping[str, Strategy] = _table(
    Strategy("aer", "aer:AerExecutor", "real circuits on Qiskit Aer's statevector simulator (default)",
             tags=frozenset({"cli", "circuits", "aer"})),
    Strategy("aer-mps", "aer:AerExecutor", "Aer's exact matrix-product-state method (faster on weakly "
             "entangled factored networks)", {"method": "matrix_product_state", "label": "aer-mps"},
             tags=frozenset({"cli", "circuits", "aer"})),
    Strategy("ideal", "backends:IdealExecutor", "no circuit: the circuits' exact distribution"),
    Strategy("statevector", "backends:StatevectorExecutor", "Qiskit's reference StatevectorSampler",
             tags=frozenset({"cli", "circuits"})),
)

SCHEDULES: Mapping[str, Strategy] = _table(
    Strategy("exponential", "schedules:Exponential", "exponential search (BBHT): P(e) unknown (default)"),
    Strategy("warm", "schedules:Warm", "exponential search started from the planner's estimate of P(e)"),
    Strategy("optimal", "schedules:Optimal", "the cost-optimal fixed k for the estimate of P(e)"),
    Strategy("oracle", "schedules:Oracle", "the cost-optimal k for the exact P(e) (a ceiling, not a method)"),
    Strategy("noise-aware", "noise_aware:NoiseAware", "the k of least predicted noisy cost within a posterior "
             "error bound"),
    Strategy("adaptive", "adaptive:Adaptive", "Bayesian k from the shots seen so far"),
    Strategy("fixed-point", "fixed_point:FixedPoint", "fixed-point amplification (Yoder-Low-Chuang); needs "
             "lower_bound=", tags=frozenset()),
)

BACKEND_NAMES: tuple[str, ...] = tuple(BACKENDS)
SCHEDULE_NAMES: tuple[str, ...] = tuple(SCHEDULES)


def backend_names(tag: str | None = None) -> tuple[str, ...]:
    """Registered backend names, those carrying ``tag`` only if given ("circuits", "aer", "cli").

    >>> backend_names("aer")
    ('aer', 'aer-mps')
    """
    return tuple(n for n, e in BACKENDS.items() if tag is None or tag in e.tags)


def schedule_names(tag: str | None = None) -> tuple[str, ...]:
    """Registered schedule names (``tag="cli"``: those a CLI flag offers)."""
    return tuple(n for n, e in SCHEDULES.items() if tag is None or tag in e.tags)


def _check_threads(threads: Any) -> None:
    if threads is None:
        return
    import numpy as np

    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1:
        raise ValueError(f"threads must be a positive int (or None for Aer's choice), got {threads!r}")


def _from_sampler(sampler: Any, *, target: Any, opt: int, cache: Any, memory_limit: Any) -> Executor:
    """A :class:`~qbrl.quantum.backends.SamplerExecutor` around a user's ``BaseSamplerV2``."""
    import numpy as np
    from qiskit.primitives import StatevectorSampler
    from qiskit_aer.primitives import SamplerV2 as AerSamplerV2

    from .backends import SamplerExecutor

    fixed = (isinstance(sampler, AerSamplerV2) and sampler.seed is not None) or (
        isinstance(sampler, StatevectorSampler) and isinstance(sampler.seed, (int, np.integer)))
    if fixed:
        raise ValueError(
            f"{type(sampler).__name__} was built with a fixed integer seed: it would repeat the same "
            "random numbers in every job, so rounds would not be independent. Build it with seed=None "
            "(qbrl then seeds every Aer job from rng=) or, for StatevectorSampler, a numpy Generator"
        )
    simulated = isinstance(sampler, (AerSamplerV2, StatevectorSampler))
    # a sampler may carry its own transpile target and label (qbrl.quantum.noise.noisy_backend)
    target = getattr(sampler, "qbrl_target", None) if target is None else target
    return SamplerExecutor(sampler, target=target, opt=opt, cache=cache, label=getattr(sampler, "qbrl_label", None),
                           memory_limit=memory_limit if simulated else float("inf"))


def _is_executor(backend: Any) -> bool:
    from .backends import CircuitExecutor, Executor, IdealExecutor

    return isinstance(backend, (IdealExecutor, CircuitExecutor)) or (
        not isinstance(backend, str) and isinstance(backend, Executor))


_SHARED: dict[tuple, Any] = {}  # (name, settings) -> the executor that names resolve to with shared=True


def _shared(backend: str, build, *, target: Any, opt: int, threads: Any, memory_limit: Any) -> Executor:
    """One executor per (name, settings) in this process, so a name given call after call keeps
    its simulator's caches (assembled circuits, ladders) instead of starting cold each time."""
    key = (backend, target, opt, threads, memory_limit)
    try:
        hash(key)
    except TypeError:  # a list or device target: not shared
        return build()
    exe = _SHARED.get(key)
    if exe is None:
        exe = _SHARED[key] = build()
    return exe


def make_executor(backend: Any = "aer", *, target: Any = None, opt: int = 1, threads: int | None = None,
                  cache: Any = None, memory_limit: Any = None, options: Any = None, shared: bool = False) -> Executor:
    """An executor for ``backend``: a name of :data:`BACKENDS` ("aer", "aer-mps", "ideal",
    "statevector"), a ``BaseSamplerV2`` or an :class:`~qbrl.quantum.backends.Executor` (returned as
    is). Called once, where a name enters the program.

    ``threads`` caps Aer's threads; ``memory_limit`` caps the statevector a simulator may hold
    (:mod:`qbrl.guards`); a user sampler other than Aer's or Qiskit's statevector one (a device)
    is not limited. ``options`` (a ``BaseSamplerV2`` only): set on the sampler first, checked by
    name (e.g. qiskit-ibm-runtime's ``{"twirling": {"enable_gates": True}}``; see
    :func:`qbrl.quantum.sampler_options.apply_sampler_options`).

    ``shared=True`` (a name and the default compile cache only): the same executor for the same
    name and settings in this process, so repeated calls by name (``rejection_sample``,
    :func:`qbrl.bn.query`) are as fast as calls with one reused executor. Executors hold no state
    across calls but their caches, so sharing changes no result; it is not thread-safe."""
    if options is not None:
        from qiskit.primitives import BaseSamplerV2

        from .sampler_options import apply_sampler_options

        if not isinstance(backend, BaseSamplerV2):
            raise ValueError(f"options= sets the options of a SamplerV2 backend; {backend!r} is not one")
        apply_sampler_options(backend, options)
    if _is_executor(backend):
        return backend
    _check_threads(threads)
    if isinstance(backend, str):
        entry = BACKENDS.get(backend)
        if entry is None:
            raise ValueError(f"unknown backend {backend!r}: use one of {BACKEND_NAMES}, a qiskit BaseSamplerV2 "
                             "or a qbrl Executor")
        kw: dict[str, Any] = {"target": target, "opt": opt, "cache": cache, "memory_limit": memory_limit}
        if "aer" in entry.tags:
            kw["threads"] = threads
        if "circuits" not in entry.tags:
            kw = {}

        def build():
            return entry.load()(**kw, **entry.options)

        if shared and cache is None:
            return _shared(backend, build, target=target, opt=opt, threads=threads, memory_limit=memory_limit)
        return build()
    from qiskit.primitives import BaseSamplerV2

    if isinstance(backend, BaseSamplerV2):
        return _from_sampler(backend, target=target, opt=opt, cache=cache, memory_limit=memory_limit)
    raise ValueError(f"unknown backend {backend!r}: use one of {BACKEND_NAMES}, a qiskit BaseSamplerV2 or a qbrl "
                     "Executor")


def make_schedule(schedule: Any = "exponential", **options: Any) -> Schedule:
    """A :class:`~qbrl.quantum.schedules.Schedule` from a name of :data:`SCHEDULES` (``options``
    go to its constructor), an int k (a fixed power), or a Schedule (returned as is)."""
    import numpy as np

    from .schedules import Fixed, Schedule

    if isinstance(schedule, Schedule):
        if options:
            raise ValueError("options apply to a schedule given by name, not to a Schedule object")
        return schedule
    if isinstance(schedule, (int, np.integer)) and not isinstance(schedule, bool):
        return Fixed(int(schedule), **options)
    entry = SCHEDULES.get(schedule) if isinstance(schedule, str) else None
    if entry is None:
        raise ValueError(f"unknown schedule {schedule!r}: use one of {sorted(SCHEDULES)}, an int k, or a Schedule")
    return entry.load()(**entry.options, **options)


@dataclass(frozen=True, eq=False)
class QuantumSampler:
    """What runs quantum rejection sampling: an executor and a schedule, both objects.

    Build it from names once with :meth:`from_names`; :func:`qbrl.quantum.sample_many` and the
    planner's :class:`~qbrl.planning.QuantumRejection` take it as it is.

    >>> s = QuantumSampler.from_names("ideal", "warm")
    >>> s.describe()
    {'backend': 'ideal', 'schedule': 'warm'}
    """

    executor: Executor
    schedule: Schedule

    def __post_init__(self) -> None:
        from .schedules import Schedule

        if isinstance(self.executor, str) or not _is_executor(self.executor):
            raise TypeError(f"QuantumSampler.executor must be an Executor (build one with make_executor or "
                            f"QuantumSampler.from_names), got {self.executor!r}")
        if isinstance(self.schedule, (str, int)) or not isinstance(self.schedule, Schedule):
            raise TypeError(f"QuantumSampler.schedule must be a Schedule (build one with make_schedule or "
                            f"QuantumSampler.from_names), got {self.schedule!r}")

    @classmethod
    def from_names(cls, backend: Any = "aer", schedule: Any = "exponential", *, target: Any = None, opt: int = 1,
                   threads: int | None = None, cache: Any = None, memory_limit: Any = None,
                   options: Any = None, shared: bool = False) -> QuantumSampler:
        """Resolve a backend (name, sampler or executor) and a schedule (name, int k or
        Schedule) once; the keywords configure the executor (:func:`make_executor`)."""
        return cls(make_executor(backend, target=target, opt=opt, threads=threads, cache=cache,
                                 memory_limit=memory_limit, options=options, shared=shared), make_schedule(schedule))

    @property
    def backend(self) -> str:
        """The executor's label: what stats and reports call the backend."""
        return str(getattr(self.executor, "label", type(self.executor).__name__))

    def describe(self) -> dict:
        return {"backend": self.backend, "schedule": str(getattr(self.schedule, "name", type(self.schedule).__name__))}
