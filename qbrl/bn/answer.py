"""Quantum rejection sampling of P(X | e) on a static network: :func:`query` and :class:`BNAnswer`.

The query is converted once into a one-slice DDN (:mod:`qbrl.bn.slicing`) and answered by the
same machinery as a belief update: :class:`qbrl.quantum.BeliefQuery` and
:func:`qbrl.quantum.sample_many` with the package's schedules and executors (B, S_e, S_0, G of
:mod:`qbrl.compile`; Aer, any ``SamplerV2``, ``statevector`` or ``ideal``). Nothing here builds a
circuit or draws a Grover power itself.

Costs are the package's units: ``queries`` counts applications of B or B† (a shot with k Grover
iterations costs 2k + 1), ``calls`` the sampler jobs (one per round of the round-synchronous
engine), ``qubits`` the register of B (Σ ceil(log2 card) over the compiled variables).
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..quantum import BeliefQuery, QuantumSampler, sample_many
from ..quantum.backends import CircuitExecutor
from ..quantum.engine import DEFAULT_MAX_QUERIES
from ..quantum.queries import executed_resources
from ..rng import RngLike, as_generator
from ..stats import SamplingStats
from .inference import check_query, posterior_keys, posterior_table
from .network import StaticNetwork
from .readers import read
from .slicing import one_slice

__all__ = ["BNAnswer", "query", "total_variation"]


def total_variation(p: Mapping[str, float], q: Mapping[str, float]) -> float:
    """½ Σ |p(x) − q(x)| over the union of keys."""
    keys = set(p) | set(q)
    return 0.5 * float(sum(abs(p.get(k, 0.0) - q.get(k, 0.0)) for k in keys))


@dataclass(frozen=True)
class BNAnswer:
    """The answer to one query: the sampled posterior beside the exact one, and what it cost.

    ``posterior`` and ``exact`` are ``{value label: probability}`` (labels of several targets
    joined by ","), over every joint value in the same order; ``tvd`` is their total variation
    distance. ``queries``/``shots``/``accepted``/``iterations`` are the totals of ``stats``
    (queries = Σ over shots of 2k + 1); ``calls`` the sampler jobs; ``qubits`` the register of B
    without the ancilla, ``circuit_qubits`` the width of the executed circuits (``None`` on
    ``ideal``, which runs none). ``p_evidence`` is P(e) in the network, ``p_accept`` the
    acceptance probability sin²θ of the sampler: P(e) over P(root evidence), which is absorbed
    classically.
    """

    network: str
    targets: tuple[str, ...]
    evidence: dict[str, str]
    posterior: dict[str, float]
    exact: dict[str, float]
    tvd: float
    p_evidence: float
    p_accept: float
    queries: int
    shots: int
    accepted: int
    iterations: int
    calls: int
    qubits: int
    stats: SamplingStats
    wall_s: float
    backend: str = ""
    circuit_qubits: int | None = None
    pubs: int = 0
    compiled: tuple[str, ...] = field(default=())

    @property
    def queries_per_sample(self) -> float:
        return self.queries / self.accepted if self.accepted else float("inf")

    def to_dict(self) -> dict:
        """A JSON-ready dict of every field (``stats`` as :meth:`SamplingStats.to_dict`)."""
        return {
            "network": self.network, "targets": list(self.targets), "evidence": dict(self.evidence),
            "posterior": dict(self.posterior), "exact": dict(self.exact), "tvd": self.tvd,
            "p_evidence": self.p_evidence, "p_accept": self.p_accept, "queries": self.queries, "shots": self.shots,
            "accepted": self.accepted, "iterations": self.iterations, "calls": self.calls, "pubs": self.pubs,
            "qubits": self.qubits, "circuit_qubits": self.circuit_qubits, "compiled": list(self.compiled),
            "backend": self.backend, "queries_per_sample": self.queries_per_sample,
            "stats": self.stats.to_dict(), "wall_s": self.wall_s,
        }


def _root_probability(net: StaticNetwork, roots: tuple[str, ...], fixed: Mapping[str, int]) -> float:
    """P(root evidence): roots are independent, so the product of their priors."""
    return float(np.prod([net.cpts[r][fixed[r]] for r in roots])) if roots else 1.0


def _check_samples(samples: Any) -> int:
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples <= 0:
        raise ValueError(f"samples must be a positive int (accepted samples wanted), got {samples!r}")
    return int(samples)


def _posterior(samples: np.ndarray, cols: tuple[int, ...], shape: tuple[int, ...]) -> np.ndarray:
    """Empirical joint of the target columns of ``samples`` ``(n, |states|)``, flat row-major."""
    size = int(np.prod(shape))
    if not len(samples):
        return np.zeros(size)
    idx = np.ravel_multi_index(tuple(samples[:, c] for c in cols), shape)
    return np.bincount(idx, minlength=size) / len(samples)


def _circuit_facts(executor: Any, q: BeliefQuery, stats: SamplingStats, schedule: Any = None
                   ) -> tuple[SamplingStats, int | None]:
    """For circuit executors: the executed CX (composed from the pieces; ``schedule`` says which
    circuit ran at each k, e.g. the fixed-point one) and the circuit width."""
    if not isinstance(executor, CircuitExecutor) or not stats.shots:
        return stats, None
    tpl = executor.template(q)
    gates = executed_resources(q, stats, target=executor.target, opt=executor.opt, cache=executor.cache,
                               schedule=schedule)
    return replace(stats, cx=gates.cx), tpl.layout.num_qubits


def query(net: Any, targets: Any, evidence: Mapping[str, Any] | None = None, *, backend: Any = "aer",
          samples: int = 1000, rng: RngLike = None, schedule: Any = "exponential",
          max_queries: int | None = None) -> BNAnswer:
    """P(targets | evidence) by quantum rejection sampling of ``samples`` accepted samples.

    ``net``: a :class:`StaticNetwork` or anything :func:`qbrl.bn.read` takes. ``targets``: a name
    or a sequence of names; ``evidence``: ``{name: value label or index}``. ``backend``: "aer",
    "aer-mps", "ideal", "statevector", a ``BaseSamplerV2`` or an executor; ``schedule``:
    "exponential", "warm", "optimal", "oracle", an int k or a Schedule (see
    :func:`qbrl.quantum.sample_many`). ``rng`` fixes every draw (schedule and sampler seeds).
    ``max_queries`` caps the queries (default :data:`qbrl.quantum.DEFAULT_MAX_QUERIES`); reaching
    it raises :class:`qbrl.BudgetExhausted`. Impossible evidence raises
    :class:`qbrl.ImpossibleEvidence` before any circuit.
    """
    t0 = time.perf_counter()
    net = read(net)
    targets, fixed = check_query(net, targets, evidence)
    n = _check_samples(samples)
    sampler = QuantumSampler.from_names(backend, schedule, shared=True)  # a name: one executor per process
    sched, executor = sampler.schedule, sampler.executor
    cap = DEFAULT_MAX_QUERIES if max_queries is None else max_queries
    gen = as_generator(rng)
    exact, p_e = posterior_table(net, targets, fixed)
    sl = one_slice(net, targets, fixed)
    q = BeliefQuery(sl.ddn, sl.belief(), sl.action_index(fixed), sl.observation_index(fixed), accepted=n)
    batch = sample_many([q], sampler, rng=gen, max_queries=cap)
    draws, stats = batch[0]
    stats, width = _circuit_facts(executor, q, stats, sched)
    keys = posterior_keys(net, targets)
    shape = tuple(net.card(t) for t in targets)
    sampled = dict(zip(keys, _posterior(draws, sl.target_columns, shape).tolist()))
    exact_d = dict(zip(keys, exact.reshape(-1).tolist()))
    return BNAnswer(
        network=net.name, targets=targets, evidence={k: net.values[k][v] for k, v in fixed.items()},
        posterior=sampled, exact=exact_d, tvd=total_variation(sampled, exact_d), p_evidence=p_e,
        p_accept=min(1.0, p_e / _root_probability(net, sl.actions, fixed)),
        queries=stats.queries, shots=stats.shots, accepted=stats.accepted, iterations=stats.grover_iterations,
        calls=batch.info.jobs, qubits=sl.qubits, stats=stats, wall_s=time.perf_counter() - t0,
        backend=stats.backend or sampler.backend, circuit_qubits=width, pubs=batch.info.pubs,
        compiled=sl.compiled,
    )
