"""Executors: what runs one round of grouped attempts. Each group is (query, k, belief, shots).

An executor is a settings object behind the :class:`Executor` protocol: built once (names are
resolved by :func:`qbrl.quantum.make_executor` from :data:`qbrl.quantum.registry.BACKENDS`, at the
edge), then handed every round with the caller's rng.

- :class:`IdealExecutor` (``"ideal"``): no circuits. Acceptance per shot is
  Bernoulli(sin²((2k+1)θ)) with sin²θ the exact P(e); accepted values come from the exact
  conditional. Exact P(e) and posteriors are computed once per (belief, action, observation),
  vectorised over all queries of a call (:meth:`IdealExecutor.prepare`). The same distribution
  as executing the circuits; always labelled "ideal".
- :class:`~qbrl.quantum.aer.AerExecutor` (``"aer"``, in :mod:`qbrl.quantum.aer`): Qiskit Aer's ``AerSimulator`` run directly. A round's groups
  that share (template, k) form ONE circuit whose belief Parameters carry every belief of the
  round as parameter sets (Aer's runtime parameter binding), all circuits of a round go in ONE
  ``run`` call with a fresh ``seed_simulator`` drawn from the caller's rng, and outcomes are read
  as counts: the shots of one (circuit, belief) are i.i.d., so a uniformly random subset of the
  requested size (a multivariate hypergeometric draw) in random order is the same law as the
  first shots of an ordered record, without Aer's per-shot memory strings. Circuits are
  transpiled to Aer's ``u, cx`` unless a target is given. Aer's own simulation time (result
  metadata ``time_taken_execute``) is kept per call.
- :class:`SamplerExecutor`: any ``BaseSamplerV2`` (a device, a fake backend, a user's Aer
  ``SamplerV2``): one PUB per (template, k) with the round's beliefs as parameter sets, one job
  per round. :class:`StatevectorExecutor` (``"statevector"``) is Qiskit's ``StatevectorSampler``
  seeded per job.

Circuit executors own a :class:`qbrl.compile.CompileCache` (default: the shared one), so templates
are compiled once per network, action, observation, target and level, and only when used.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ..compile import CompileCache, belief_update_template
from ..compile.cache import DEFAULT_CACHE
from ..compile.template import bitarray_ints
from ..exact import batch_updates, impossible_evidence
from ..guards import check_belief_update_circuit, check_statevector_memory
from ..rng import seed_int
from .costs import acceptance_probability

__all__ = [
    "Group", "Executor", "IdealExecutor", "CircuitExecutor", "SamplerExecutor",
    "StatevectorExecutor", "AER_BASIS", "JobInfo",
]

# Aer executes the circuits transpiled to its native u + cx (the same unitaries as the cx, rz, sx,
# x circuits that resources are reported in, with about half the instructions to simulate)
AER_BASIS = ("cx", "u")
SMALL_QUBITS = 16  # below this width Aer runs single-threaded unless threads= is given


class Group:
    """Attempts of one round that share (template, k, belief): ``shots`` shots of one circuit.

    ``circuit``: None for B·G^k, or the circuit that runs instead, recorded at k (a
    :class:`~qbrl.quantum.fixed_point.FixedPointCircuit`: ``success(p)``, ``phases``)."""

    __slots__ = ("query", "k", "belief_key", "shots", "circuit")

    def __init__(self, query, k: int, belief_key: bytes, shots: int, circuit=None):
        self.query, self.k, self.belief_key, self.shots = query, k, belief_key, shots
        self.circuit = circuit


@dataclass(frozen=True)
class JobInfo:
    """One executed round: PUBs (circuits × parameter sets for circuit executors) and the
    backend's own simulation seconds (Aer's result metadata; 0 where unknown)."""

    pubs: int = 0
    simulation_s: float = 0.0


@runtime_checkable
class Executor(Protocol):
    """Runs rounds: ``run(groups, gen)`` -> per group ``(accept (shots,) bool, values (shots, |S'|))``.

    ``label`` names it in stats; ``lookahead`` says whether a round costs enough (a simulator or
    device call) that exponential search should draw several attempts per sample in one round.
    ``prepare(queries)`` is called once per :func:`~qbrl.quantum.sample_many` call before any round.
    """

    label: str
    lookahead: bool

    def prepare(self, queries: list) -> None: ...

    def run(self, groups: list[Group], gen: np.random.Generator) -> tuple[list[tuple[np.ndarray, np.ndarray]], JobInfo]: ...


class IdealExecutor:
    """Exact-law sampling without circuits: the speed limit of the circuit path."""

    label = "ideal"
    lookahead = False

    def __init__(self) -> None:
        self._law: dict = {}
        self._acc: dict = {}
        self._cdf: dict = {}

    def prepare(self, queries: list) -> None:
        """Exact P(e) and posterior of every distinct (belief, action, observation) of a call,
        vectorised. Laws are kept for the call only (beliefs rarely repeat across calls)."""
        self._law.clear()
        self._acc.clear()
        self._cdf.clear()
        self._fill(queries)

    def _fill(self, queries: list) -> None:
        todo, keys, seen = [], [], set()
        for q in queries:
            key = (id(q.ddn), q.action, q.observation, q.belief_key)
            if key not in self._law and key not in seen:
                seen.add(key)
                todo.append(q)
                keys.append(key)
        by_net: dict[int, list[int]] = {}
        for i, q in enumerate(todo):
            by_net.setdefault(id(q.ddn), []).append(i)
        for rows in by_net.values():
            ddn = todo[rows[0]].ddn
            beliefs = np.stack([todo[i].belief.reshape(-1) for i in rows])
            p, post = batch_updates(ddn, beliefs, np.array([todo[i].action for i in rows]),
                                    np.array([todo[i].observation for i in rows]))
            for j, i in enumerate(rows):
                if not p[j] > 0:
                    raise impossible_evidence(ddn, todo[i].action, todo[i].observation, "; no circuit was run")
                self._law[keys[i]] = (float(p[j]), post[j])

    def run(self, groups, gen):
        # Draws exactly what ``gen.random(shots) < sin²((2k+1)θ)`` then ``gen.choice(S, n, p=post)``
        # draw, in that order (choice with p is a search of its normalised CDF for uniforms), with
        # the CDF and the acceptance probabilities computed once per law.
        out = []
        for g in groups:
            q = g.query
            key = (id(q.ddn), q.action, q.observation, g.belief_key)
            law = self._law.get(key)
            if law is None:  # a query run without prepare()
                self._fill([q])
                law = self._law[key]
            p, post = law[0], law[1]
            acc = self._acc.get((p, g.k, g.circuit))
            if acc is None:
                acc = self._acc[(p, g.k, g.circuit)] = float(
                    acceptance_probability(g.k, p) if g.circuit is None else g.circuit.success(p))
            accept = gen.random(g.shots) < acc
            shape = q.ddn.state_shape
            values = np.zeros((g.shots, len(shape)), dtype=np.int64)
            n = int(np.count_nonzero(accept))
            if n:
                cdf = self._cdf.get(key)
                if cdf is None:
                    cdf = post.cumsum()
                    cdf /= cdf[-1]
                    self._cdf[key] = cdf
                joint = cdf.searchsorted(gen.random(n), side="right")
                if len(shape) == 1:
                    values[accept, 0] = joint
                else:
                    values[accept] = np.stack(np.unravel_index(joint, shape), axis=1)
            out.append((accept, values))
        return out, JobInfo(pubs=len(groups))


class CircuitExecutor:
    """Shared part of the executors that run circuits: templates from a compile cache, the
    round's groups merged into one circuit per (template, k) with the beliefs as parameter sets."""

    lookahead = True
    label = "circuits"

    def __init__(self, *, target: Any = None, opt: int = 1, cache: CompileCache | None = None,
                 memory_limit: Any = None) -> None:
        self.target, self.opt = target, opt
        self.cache = DEFAULT_CACHE if cache is None else cache
        self.memory_limit = memory_limit  # bytes (or "16GiB"); None: qbrl.guards.MEMORY_LIMIT
        self._checked: weakref.WeakSet = weakref.WeakSet()  # networks whose circuit size was checked
        self._params: dict = {}

    def prepare(self, queries: list) -> None:
        """Parameter rows are kept for one call (the beliefs of a call), not across calls."""
        self._params.clear()

    def template(self, q):
        if q.ddn not in self._checked:  # guard, once per network: before compiling
            check_belief_update_circuit(q.ddn, memory_limit=self.memory_limit)
            self._checked.add(q.ddn)
        return belief_update_template(q.ddn, q.action, q.observation, cache=self.cache)

    def _merge(self, groups: list[Group]):
        """``[(template, circuit, parameter rows (n, P) or None, [(group index, row)])]``: one
        entry per (template, k); each distinct belief of it is one parameter row."""
        pubs: dict[tuple, dict] = {}
        for i, g in enumerate(groups):
            tpl = self.template(g.query)
            key = (id(tpl), g.k, g.circuit)
            e = pubs.get(key)
            if e is None:
                circ = (tpl.amplified(g.k, target=self.target, opt=self.opt) if g.circuit is None
                        else tpl.fixed_point(g.circuit.phases, target=self.target, opt=self.opt))
                e = pubs[key] = {"tpl": tpl, "circ": circ,
                                 "queries": [], "rows": {}, "members": []}
            bk = g.belief_key if e["circ"].num_parameters else b""  # no belief qubits: one row
            if bk not in e["rows"]:
                e["rows"][bk] = len(e["queries"])
                e["queries"].append(g.query)
            e["members"].append((i, e["rows"][bk]))
        out = []
        for e in pubs.values():
            table = self._parameter_rows(e["tpl"], e["queries"]) if e["circ"].num_parameters else None
            out.append((e["tpl"], e["circ"], table, e["members"]))
        return out

    def _parameter_rows(self, tpl, queries) -> np.ndarray:
        missing = [q for q in queries if (id(tpl), q.belief_key) not in self._params]
        if missing:
            table = tpl.parameter_table(np.stack([q.belief.reshape(-1) for q in missing]))
            for q, row in zip(missing, table):
                self._params[(id(tpl), q.belief_key)] = row
        return np.stack([self._params[(id(tpl), q.belief_key)] for q in queries])

    def _fail(self, groups, exc):
        names = sorted({f"{g.query.ddn.name}[a={g.query.action},o={g.query.observation},k={g.k}]" for g in groups})
        return RuntimeError(f"{self.label} sampler job failed on circuits {names}: {exc}")


def decode_into(out, groups, tpl, members, ints_per_row):
    for i, row in members:
        accept, vals = tpl.decode(ints_per_row[row][: groups[i].shots])
        out[i] = (np.asarray(accept, dtype=bool), np.asarray(vals, dtype=np.int64))


class SamplerExecutor(CircuitExecutor):
    """Any ``BaseSamplerV2``: one PUB per (template, k), the beliefs as parameter sets, one job a round."""

    def __init__(self, sampler: Any, *, target: Any = None, opt: int = 1, cache: CompileCache | None = None,
                 label: str | None = None, memory_limit: Any = None) -> None:
        super().__init__(target=target, opt=opt, cache=cache, memory_limit=memory_limit)
        self.sampler = sampler
        self.label = label or type(sampler).__name__
        from qiskit_aer.primitives import SamplerV2 as AerSamplerV2

        self._aer = isinstance(sampler, AerSamplerV2)

    def _sampler(self, gen):
        return self.sampler

    def run(self, groups, gen):
        merged = self._merge(groups)
        pubs = []
        for _tpl, circ, table, members in merged:
            shots = max(groups[i].shots for i, _ in members)
            pubs.append((circ, table, shots) if table is not None else (circ, None, shots))
        check_statevector_memory(max(c.num_qubits for c, _, _ in pubs), limit=self.memory_limit)  # guard
        sampler = self._sampler(gen)
        if self._aer:  # a fresh seed per job keeps rounds independent
            sampler.options.run_options["seed_simulator"] = seed_int(gen)
        try:
            result = sampler.run(pubs).result()
        except Exception as exc:
            raise self._fail(groups, exc) from exc
        out: list = [None] * len(groups)
        n_sets = 0
        for (tpl, _circ, table, members), res in zip(merged, result):
            arr = res.data.meas
            rows = 1 if table is None else table.shape[0]
            n_sets += rows
            ints = [bitarray_ints(arr[r] if table is not None else arr) for r in range(rows)]
            decode_into(out, groups, tpl, members, ints)
        return out, JobInfo(pubs=n_sets)


class StatevectorExecutor(SamplerExecutor):
    """Qiskit's ``StatevectorSampler``, seeded per job from the caller's rng (exact, for tests)."""

    def __init__(self, *, target: Any = None, opt: int = 1, cache: CompileCache | None = None,
                 memory_limit: Any = None) -> None:
        from qiskit.primitives import StatevectorSampler

        super().__init__(StatevectorSampler(), target=target, opt=opt, cache=cache, label="statevector",
                         memory_limit=memory_limit)

    def _sampler(self, gen):
        from qiskit.primitives import StatevectorSampler

        return StatevectorSampler(seed=gen.spawn(1)[0])
