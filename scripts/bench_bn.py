#!/usr/bin/env python
"""qbrl's quantum rejection sampling beside its peers on bnlearn networks (issue 18, part 4).

For each network of ``--networks`` and each query of the fixed rule below, every method of
:data:`METHODS` answers P(target | e) with ``--samples`` posterior samples (default 1000):

- ``qbrl``: :func:`qbrl.bn.query` on Aer;
- ``pyagrum-qbn``: pyAgrum's ``qBNSampling.qBNRejection`` (Low et al.'s quantum rejection sampling,
  one Aer shot per attempt) on the fragment that its own ``useFragmentBN`` keeps;
- ``qbayesian``: qiskit-machine-learning's ``QBayesian`` with an Aer ``SamplerV2`` of ``--samples``
  shots, binary networks only (it maps every variable to one qubit);
- ``pgmpy-rejection``: classical rejection sampling (``BayesianModelSampling.rejection_sample``);
- ``pgmpy-exact``: variable elimination, the reference every TVD is measured against.

Query rule (:func:`make_queries`, nothing tuned to any method): the targets are the named
diagnostic variables of :data:`NETWORKS`; for each target the evidence is up to
:data:`EVIDENCE_LEAVES` of its leaf descendants (all of them if fewer), picked by the seeded RNG,
each at a value drawn uniformly by the same RNG; a draw with P(e) < :data:`MIN_P_EVIDENCE` is
redrawn (at most :data:`MAX_DRAWS` times). The RNG of a network is ``SeedSequence([seed, i])``
with ``i`` its position in :data:`NETWORKS`, so ``--networks`` picks a subset without changing the
queries.

Measured per (network, query, method): ``tvd`` of the target's estimated posterior from the exact
one, ``samples`` (returned posterior samples), ``queries_per_sample`` (uses of the network's
state preparation A or A^dagger per returned sample; classical: forward samples drawn per accepted
one), ``simulator_calls`` (invocations of ``AerBackend.run``, counted by wrapping that method for
the duration of the call: the same instrument for every method), ``sampler_calls`` (``run`` of the
sampler primitive the method uses), ``wall_s`` and ``qubits``. Each call has a time budget
(``--budget`` seconds: no new sample is started after it where the method draws sample by sample,
i.e. pyAgrum) and a hard limit (``--hard-limit``): the quantum methods run in a worker subprocess
that is killed at that limit and started afresh, so nothing keeps running behind the next call. A
method that fails or runs out is a row with its ``status`` and ``error``, never dropped. ``tvd_floor`` is the expected TVD of the same number of
exact i.i.d. samples (Monte Carlo), the noise floor every sampler shares.

``--json PATH`` writes ``{"config", "machine", "versions", "queries", "rows", "summary", "goals"}``
atomically; progress goes to stderr. ``--quick``: the cancer network, one query, 200 samples,
a 3 s budget (20-50 s, mostly imports, on a shared 2-core machine).
"""

from __future__ import annotations

import argparse
import importlib.util
import itertools
import json
import logging
import math
import os
import platform
import select
import statistics
import subprocess
import sys
import time
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

import qbrl
from qbrl.io import check_output_file, write_text

DATA = Path(qbrl.__file__).resolve().parent / "problems" / "data"

# network -> its named diagnostic variables (the targets); the order fixes the networks' seeds
NETWORKS: dict[str, tuple[str, ...]] = {
    "asia": ("lung", "tub", "bronc"),
    "cancer": ("Cancer",),
    "earthquake": ("Burglary", "Earthquake"),
    "sachs": ("PKC", "PKA"),
    "child": ("Disease", "LungParench"),
    "alarm": ("LVFAILURE", "HYPOVOLEMIA"),
    "insurance": ("Accident", "DrivingSkill"),
}
DEFAULT_NETWORKS = ("asia", "cancer", "earthquake", "sachs", "child")  # alarm: --networks (see docs/peers.md)
QUICK_NETWORKS = ("cancer",)
GOAL_NETWORKS = ("asia", "sachs", "child")
EVIDENCE_LEAVES = 2
MIN_P_EVIDENCE = 1e-3
MAX_DRAWS = 50
TVD_GOAL, CALLS_GOAL = 0.02, 10.0
QUANTUM_PEERS = ("pyagrum-qbn", "qbayesian")

log: Callable[[str], None] = lambda msg: print(msg, file=sys.stderr, flush=True)  # noqa: E731


# --- networks and queries ------------------------------------------------------------------------

@dataclass(frozen=True)
class Net:
    """A bnlearn network as pgmpy reads it, with the tables the peers' builders need."""

    name: str
    model: Any  # pgmpy DiscreteBayesianNetwork
    order: tuple[str, ...]  # topological
    states: dict[str, tuple[str, ...]]
    parents: dict[str, tuple[str, ...]]  # in the CPD's axis order
    tables: dict[str, np.ndarray]  # (card, *parent cards), pgmpy's TabularCPD.values

    @property
    def binary(self) -> bool:
        return all(len(s) == 2 for s in self.states.values())

    def leaves(self) -> list[str]:
        return [v for v in self.order if not list(self.model.successors(v))]

    def descendants(self, v: str) -> set[str]:
        import networkx as nx
        return set(nx.descendants(self.model, v))

    def ancestral(self, names) -> list[str]:
        """``names`` and their ancestors, in topological order."""
        import networkx as nx
        keep = set(names)
        for n in names:
            keep |= nx.ancestors(self.model, n)
        return [v for v in self.order if v in keep]


def load_net(name: str) -> Net:
    import networkx as nx
    from pgmpy.readwrite import BIFReader
    model = BIFReader(str(DATA / f"{name}.bif")).get_model()
    order = tuple(nx.topological_sort(model))
    states, parents, tables = {}, {}, {}
    for v in order:
        cpd = model.get_cpds(v)
        states[v] = tuple(str(s) for s in cpd.state_names[v])
        parents[v] = tuple(cpd.variables[1:])
        tables[v] = np.asarray(cpd.values, dtype=float)
    return Net(name, model, order, states, parents, tables)


@dataclass(frozen=True)
class Query:
    network: str
    id: str
    target: str
    evidence: dict[str, str]  # variable -> value label
    p_evidence: float
    exact: dict[str, float]  # target label -> P(target | e), pgmpy variable elimination
    draws: int  # evidence draws the rule needed

    def index_evidence(self, net: Net) -> dict[str, int]:
        return {v: net.states[v].index(s) for v, s in self.evidence.items()}

    def to_dict(self) -> dict:
        return {"network": self.network, "id": self.id, "target": self.target, "evidence": self.evidence,
                "p_evidence": self.p_evidence, "exact": self.exact, "draws": self.draws}


def p_evidence(net: Net, evidence: Mapping[str, str]) -> float:
    from pgmpy.inference import VariableElimination
    f = VariableElimination(net.model).query(list(evidence), joint=True, show_progress=False)
    return float(f.get_value(**dict(evidence)))


def exact_posterior(net: Net, target: str, evidence: Mapping[str, str]) -> dict[str, float]:
    from pgmpy.inference import VariableElimination
    f = VariableElimination(net.model).query([target], evidence=dict(evidence), show_progress=False)
    return {str(s): float(f.get_value(**{target: s})) for s in f.state_names[target]}


def make_queries(net: Net, seed: int) -> tuple[list[Query], list[dict]]:
    """The fixed queries of ``net`` (module docstring); targets the rule cannot serve come back as
    ``{"target", "why"}`` records."""
    idx = list(NETWORKS).index(net.name)
    gen = np.random.default_rng(np.random.SeedSequence([seed, idx]))
    leaves = set(net.leaves())
    out, skipped = [], []
    for qi, target in enumerate(NETWORKS[net.name]):
        cands = sorted(net.descendants(target) & leaves)
        if not cands:
            skipped.append({"target": target, "why": "no leaf descendant to observe"})
            continue
        m = min(EVIDENCE_LEAVES, len(cands))
        for draw in range(1, MAX_DRAWS + 1):
            chosen = sorted(gen.choice(cands, size=m, replace=False).tolist())
            ev = {v: net.states[v][int(gen.integers(len(net.states[v])))] for v in chosen}
            pe = p_evidence(net, ev)
            if pe >= MIN_P_EVIDENCE:
                out.append(Query(net.name, f"{net.name}-{qi}", target, ev, pe,
                                 exact_posterior(net, target, ev), draw))
                break
        else:
            skipped.append({"target": target, "why": f"no evidence with P(e) >= {MIN_P_EVIDENCE} in {MAX_DRAWS} draws"})
    return out, skipped


def tvd(est: Mapping[str, float], exact: Mapping[str, float]) -> float:
    return 0.5 * sum(abs(float(est.get(k, 0.0)) - p) for k, p in exact.items()) + 0.5 * sum(
        abs(float(v)) for k, v in est.items() if k not in exact)


def tvd_floor(exact: Mapping[str, float], n: int, *, seed: int, reps: int = 4000) -> float | None:
    """E[TVD] of the empirical law of ``n`` i.i.d. exact samples (Monte Carlo, ``reps`` draws)."""
    if not n:
        return None
    p = np.array(list(exact.values()))
    counts = np.random.default_rng(seed).multinomial(n, p / p.sum(), size=reps)  # (reps, card)
    return float(0.5 * np.abs(counts / n - p).sum(axis=1).mean())


def histogram(labels: list[str], states: tuple[str, ...]) -> dict[str, float]:
    n = len(labels)
    return {s: labels.count(s) / n for s in states} if n else {}


# --- instrumentation and limits ------------------------------------------------------------------

class Counter:
    """Counts calls of ``cls.name`` (wrapped in place, restored on exit): instrumentation only, the
    wrapped method runs unchanged."""

    def __init__(self, cls: type, name: str = "run") -> None:
        self.cls, self.name, self.n = cls, name, 0

    def __enter__(self) -> Counter:
        self.own = self.name in self.cls.__dict__
        self.orig = self.cls.__dict__.get(self.name)
        orig = getattr(self.cls, self.name)

        def counted(obj, *a, **k):
            self.n += 1
            return orig(obj, *a, **k)

        setattr(self.cls, self.name, counted)
        return self

    def __exit__(self, *exc) -> None:
        if self.own:
            setattr(self.cls, self.name, self.orig)
        else:
            delattr(self.cls, self.name)


@dataclass(frozen=True)
class Limits:
    samples: int
    budget_s: float  # no new sample after this (methods that draw one sample at a time)
    hard_s: float  # the worker running the call is killed after this

    def to_dict(self) -> dict:
        return {"samples": self.samples, "budget_s": self.budget_s, "hard_s": self.hard_s}


# --- methods -------------------------------------------------------------------------------------

@dataclass
class Outcome:
    """What a method hands back; :func:`run_one` adds the counters, the wall time and the TVD."""

    posterior: dict[str, float]
    samples: int
    status: str = "ok"  # ok | partial (budget reached) ; errors are raised
    queries_per_sample: float | None = None
    qubits: int | None = None
    post_selected: bool | None = True
    sampler_calls: int | None = None
    reported_calls: int | None = None
    extra: dict = field(default_factory=dict)


Progress = Callable[[dict], None]


def _quiet(d: dict) -> None:
    pass


def _missing(module: str) -> str | None:
    """Why ``module`` cannot be found (None if it can). Cheap: nothing is imported here; an import
    that fails on a version clash fails in :meth:`Method.prepare` and the row says so."""
    try:
        found = importlib.util.find_spec(module) is not None
    except (ImportError, ValueError) as exc:
        return f"{module} not found: {exc}"
    return None if found else f"{module} is not installed"


class Method:
    """A way to answer a query. ``quantum`` methods run in a :class:`Worker` subprocess (killed at
    the hard limit); the classical ones in this process."""

    name: str = ""
    quantum: bool = False

    def applicable(self, net: Net) -> str | None:
        """None, or why the method cannot answer queries on ``net``."""
        return None

    def prepare(self, net: Net) -> None:
        """Untimed per-network set-up: imports and reading the network into the method's own
        model type (what every method's user does once); circuits are built in :meth:`run`."""

    def run(self, net: Net, q: Query, lim: Limits, seed: int, progress: Progress = _quiet) -> Outcome:
        raise NotImplementedError


class QbrlMethod(Method):
    name, quantum = "qbrl", True

    def __init__(self) -> None:
        self._nets: dict[str, Any] = {}

    def applicable(self, net: Net) -> str | None:
        return _missing("qbrl.bn")

    def prepare(self, net: Net) -> None:
        import qbrl.bn as qbn
        if net.name not in self._nets:
            self._nets[net.name] = qbn.read(net.name)

    def run(self, net: Net, q: Query, lim: Limits, seed: int, progress: Progress = _quiet) -> Outcome:
        import qbrl.bn as qbn
        ans = qbn.query(self._nets[net.name], [q.target], dict(q.evidence), backend="aer",
                        samples=lim.samples, rng=seed)
        d = ans.to_dict() if hasattr(ans, "to_dict") else {}
        acc = int(ans.accepted)
        return Outcome(
            posterior={str(k): float(v) for k, v in ans.posterior.items()}, samples=acc,
            queries_per_sample=float(ans.queries) / acc if acc else None, qubits=int(ans.qubits),
            sampler_calls=int(ans.calls), reported_calls=int(ans.calls),
            extra={"shots": int(ans.shots), "iterations": _plain(ans.iterations), "reported_tvd": float(ans.tvd),
                   "reported_wall_s": float(ans.wall_s), "p_accept": _plain(d.get("p_accept")),
                   "circuit_qubits": _plain(d.get("circuit_qubits")), "pubs": _plain(d.get("pubs")),
                   "compiled": _plain(d.get("compiled")), "backend": _plain(d.get("backend")),
                   "k_histogram": _plain(d.get("stats", {}).get("k_histogram"))},
        )


def _plain(x: Any) -> Any:
    """JSON-ready copy of a small value (numpy scalars, tuples, dicts with odd keys)."""
    if isinstance(x, Mapping):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    return x if x is None or isinstance(x, (int, float, str, bool)) else repr(x)


def to_pyagrum(net: Net, names: list[str] | None = None):
    """pyAgrum BayesNet of ``net`` built from pgmpy's tables (pyAgrum's BIF parser rejects some
    bnlearn labels, e.g. child's ``Asy/Patch``)."""
    import pyagrum as gum
    names = list(net.order) if names is None else names
    bn = gum.BayesNet(net.name)
    for v in names:
        bn.add(gum.LabelizedVariable(v, v, list(net.states[v])))
    for v in names:
        for p in net.parents[v]:
            bn.addArc(p, v)
    for v in names:
        pars, table = net.parents[v], net.tables[v]
        cpt = bn.cpt(v)
        for cfg in itertools.product(*(range(len(net.states[p])) for p in pars)):
            cpt[dict(zip(pars, cfg, strict=True))] = table[(slice(None), *cfg)].tolist()
    return bn


class PyAgrumQBN(Method):
    """pyAgrum's qBNRejection: ``makeInference``'s loop (``getSample`` per sample, its own A and G)
    run here so that a time budget can stop it between samples; ``useFragmentBN`` first."""

    name, quantum = "pyagrum-qbn", True

    def __init__(self) -> None:
        self._bns: dict[str, Any] = {}

    def prepare(self, net: Net) -> None:
        import pyagrum.qBNSampling  # noqa: F401
        if net.name not in self._bns:
            self._bns[net.name] = to_pyagrum(net)

    def applicable(self, net: Net) -> str | None:
        return _missing("pyagrum.qBNSampling")

    def run(self, net: Net, q: Query, lim: Limits, seed: int, progress: Progress = _quiet) -> Outcome:
        from pyagrum.qBNSampling import _qBNMC as mc_module
        from pyagrum.qBNSampling import qBNMC, qBNRejection
        t0 = time.perf_counter()
        rej = qBNRejection(qBNMC(self._bns[net.name]))
        rej.setEvidence(q.index_evidence(net))
        rej.useFragmentBN(target={q.target})
        rej.setMaxIter(lim.samples)
        rej.getGates()
        bn = rej.qbn.bn
        tid = bn.idFromName(q.target)
        qubits = int(rej.qbn.getTotNumQBits())
        labels: list[str] = []
        status = "ok"
        progress({"qubits": qubits, "fragment_nodes": sorted(bn.names())})
        with Counter(mc_module.SamplerV2) as sc:  # qiskit_ibm_runtime.SamplerV2, local mode on Aer
            for _ in range(lim.samples):
                if time.perf_counter() - t0 > lim.budget_s:
                    status = "partial"
                    break
                s = rej.getSample(rej.A, rej.G, rej.evidence)
                labels.append(net.states[q.target][s[tid]])
                progress({"samples": len(labels), "posterior": histogram(labels, net.states[q.target]),
                          "sampler_calls": sc.n, "queries": rej.log["A"] + 2 * rej.log["G"], "log": dict(rej.log)})
        n = len(labels)
        queries = rej.log["A"] + 2 * rej.log["G"]  # one A per run, A and A^dagger in each G
        return Outcome(
            posterior=histogram(labels, net.states[q.target]), samples=n, status=status,
            queries_per_sample=queries / n if n else None, qubits=qubits,
            sampler_calls=sc.n, reported_calls=int(rej.log["A"]),
            extra={"log": dict(rej.log), "fragment_nodes": sorted(bn.names()),
                   "gates_A": sum(v for k, v in rej.A.count_ops().items() if k != "barrier")},
        )


def qbayesian_circuit(net: Net, names: list[str]):
    """One single-qubit register per variable, named after it, in topological order; value index
    = qubit value; roots by RY(2 asin sqrt P(1)), a child by one multi-controlled RY per parent
    configuration between X gates on the parents at 0 (Borujeni et al.'s construction, as in
    qiskit-machine-learning's QBayesian tutorial)."""
    from qiskit import QuantumCircuit, QuantumRegister
    regs = {v: QuantumRegister(1, v) for v in names}
    qc = QuantumCircuit(*regs.values())
    for v in names:
        pars, table = net.parents[v], net.tables[v]
        for cfg in itertools.product(*(range(2) for _ in pars)):
            theta = 2 * math.asin(math.sqrt(min(1.0, max(0.0, float(table[(1, *cfg)])))))
            if not pars:
                qc.ry(theta, regs[v][0])
                continue
            zeros = [regs[p][0] for p, c in zip(pars, cfg, strict=True) if c == 0]
            if zeros:
                qc.x(zeros)
            qc.mcry(theta, [regs[p][0] for p in pars], regs[v][0])
            if zeros:
                qc.x(zeros)
    return qc


class QBayesianMethod(Method):
    """qiskit-machine-learning's QBayesian on an Aer SamplerV2 with ``samples`` shots; a full-
    coupling pass manager compiles its circuits for Aer (its own ``pass_manager`` hook)."""

    name, quantum = "qbayesian", True

    def prepare(self, net: Net) -> None:
        import qiskit_aer.primitives  # noqa: F401
        import qiskit_machine_learning.algorithms  # noqa: F401

    def applicable(self, net: Net) -> str | None:
        why = _missing("qiskit_machine_learning")
        if why:
            return why
        if not net.binary:
            multi = sorted(v for v, s in net.states.items() if len(s) > 2)
            return (f"QBayesian maps each variable to one qubit (binary only); {len(multi)} variables "
                    f"of {net.name} have more than two values, e.g. {multi[0]}")
        return None

    def run(self, net: Net, q: Query, lim: Limits, seed: int, progress: Progress = _quiet) -> Outcome:
        from qiskit.transpiler import CouplingMap, generate_preset_pass_manager
        from qiskit_aer.primitives import SamplerV2
        from qiskit_machine_learning.algorithms import QBayesian
        names = net.ancestral([q.target, *q.evidence])
        qc = qbayesian_circuit(net, names)
        progress({"qubits": qc.num_qubits})
        pm = generate_preset_pass_manager(optimization_level=1, basis_gates=["u", "cx"],
                                          coupling_map=CouplingMap.from_full(qc.num_qubits), seed_transpiler=seed)
        sampler = SamplerV2(default_shots=lim.samples, seed=seed)
        with Counter(SamplerV2) as sc:
            qb = QBayesian(qc, sampler=sampler, pass_manager=pm)
            qb.rejection_sampling(q.index_evidence(net))
            post = {s: float(qb.inference({q.target: i})) for i, s in enumerate(net.states[q.target])}
        # runs: k = 0..K with 2^k Grover iterates (the evidence test), then the last circuit again
        k_last = sc.n - 2
        per_shot = sum(2 * 2**k + 1 for k in range(k_last + 1)) + (2 * 2**k_last + 1)
        return Outcome(
            posterior=post, samples=lim.samples, queries_per_sample=float(per_shot),
            qubits=qc.num_qubits, post_selected=False, sampler_calls=sc.n,
            extra={"converged": bool(qb.converged), "k_last": k_last, "threshold": qb.threshold,
                   "limit": qb.limit, "shots_total": sc.n * lim.samples},
        )


class PgmpyRejection(Method):
    name = "pgmpy-rejection"

    def run(self, net: Net, q: Query, lim: Limits, seed: int, progress: Progress = _quiet) -> Outcome:
        from pgmpy.factors.discrete import State
        from pgmpy.sampling import BayesianModelSampling
        sampler = BayesianModelSampling(net.model)
        drawn = [0]
        forward = sampler.forward_sample

        def counted(size=1, *a, **k):  # counts the forward samples rejection_sample draws
            drawn[0] += int(size)
            return forward(size, *a, **k)

        sampler.forward_sample = counted
        df = sampler.rejection_sample(evidence=[State(v, s) for v, s in q.evidence.items()], size=lim.samples,
                                      seed=seed % 2**32, show_progress=False)
        labels = [str(x) for x in df[q.target].tolist()]
        return Outcome(posterior=histogram(labels, net.states[q.target]), samples=len(labels),
                       queries_per_sample=drawn[0] / len(labels), post_selected=True,
                       extra={"drawn": drawn[0], "expected_draws_per_sample": 1 / q.p_evidence})


class PgmpyExact(Method):
    name = "pgmpy-exact"

    def run(self, net: Net, q: Query, lim: Limits, seed: int, progress: Progress = _quiet) -> Outcome:
        return Outcome(posterior=exact_posterior(net, q.target, q.evidence), samples=0, post_selected=None)


METHODS: dict[str, Method] = {m.name: m for m in (QbrlMethod(), PyAgrumQBN(), QBayesianMethod(),
                                                  PgmpyRejection(), PgmpyExact())}


def empty_row(method: str, net: str, q: Query, lim: Limits) -> dict:
    return {"network": net, "query": q.id, "method": method, "samples_requested": lim.samples,
            "status": None, "error": None, "tvd": None, "tvd_floor": None, "samples": None,
            "queries_per_sample": None, "simulator_calls": None, "sampler_calls": None, "reported_calls": None,
            "wall_s": None, "qubits": None, "post_selected": None, "posterior": None, "extra": {}}


def _error(exc: BaseException, limit: int = 600) -> str:
    text = f"{type(exc).__name__}: {exc}"
    return text if len(text) <= limit else text[: limit // 2] + " [...] " + text[-limit // 2:]


def add_tvd(row: dict, q: Query, seed: int) -> dict:
    if row["posterior"] and row["samples"] != 0:
        row["tvd"] = tvd(row["posterior"], q.exact)
        row["tvd_floor"] = tvd_floor(q.exact, row["samples"], seed=seed) if row["samples"] else None
    elif row["posterior"]:  # exact
        row["tvd"] = tvd(row["posterior"], q.exact)
    return row


def run_one(method: Method, net: Net, q: Query, lim: Limits, seed: int, *, progress: Progress = _quiet,
            started: Callable[[], None] = lambda: None) -> dict:
    """One call, in this process: set-up (untimed), then the timed run with ``AerBackend.run``
    counted; a failure is a row with its error."""
    from qiskit_aer.backends.aerbackend import AerBackend
    row = empty_row(method.name, net.name, q, lim)
    why = method.applicable(net)
    if why:
        row.update(status="not_applicable", error=why)
        return row
    try:
        method.prepare(net)
    except Exception as exc:  # e.g. an import that clashes with the installed Qiskit
        row.update(status="error", error="set-up failed: " + _error(exc))
        return row
    started()
    t0 = time.perf_counter()
    aer = Counter(AerBackend)
    try:
        with warnings.catch_warnings(), aer:
            warnings.simplefilter("ignore")
            out = method.run(net, q, lim, seed, lambda d: progress({**d, "simulator_calls": aer.n}))
    except Exception as exc:  # a peer's failure is a result
        row.update(status="error", error=_error(exc), wall_s=time.perf_counter() - t0,
                   simulator_calls=aer.n if method.quantum else None)
        return row
    wall = time.perf_counter() - t0
    row.update(status=out.status, samples=out.samples, queries_per_sample=out.queries_per_sample,
               simulator_calls=aer.n if method.quantum else None, sampler_calls=out.sampler_calls,
               reported_calls=out.reported_calls, wall_s=wall, qubits=out.qubits, post_selected=out.post_selected,
               posterior=out.posterior, extra=out.extra)
    if out.status == "partial":
        row["error"] = f"time budget of {lim.budget_s:g} s reached after {out.samples} of {lim.samples} samples"
    return add_tvd(row, q, seed)


# --- worker subprocesses -------------------------------------------------------------------------

READY_S = 180.0  # a worker's imports and warm-up
SETUP_S = 60.0  # a call's untimed set-up (reading the network)


def worker_main() -> int:
    """``bench_bn.py --worker``: answers calls of the quantum methods, one JSON line in and a stream
    of JSON lines out (``ready``, then per call ``started``, ``progress``..., ``row``) on the original
    stdout; everything the libraries print goes to stderr."""
    proto = os.fdopen(os.dup(1), "w", buffering=1)
    os.dup2(2, 1)
    logging.disable(logging.WARNING)
    warnings.filterwarnings("ignore")

    def send(kind: str, data: Any) -> None:
        proto.write(json.dumps([kind, data], default=_plain) + "\n")
        proto.flush()

    warm_up()
    send("ready", None)
    nets: dict[str, Net] = {}
    for line in sys.stdin:
        msg = json.loads(line)
        if msg["network"] not in nets:
            nets[msg["network"]] = load_net(msg["network"])
        q, lim = Query(**msg["query"]), Limits(**msg["limits"])
        row = run_one(METHODS[msg["method"]], nets[msg["network"]], q, lim, msg["seed"],
                      progress=lambda d: send("progress", d), started=lambda: send("started", None))
        send("row", row)
    return 0


class WorkerDied(Exception):
    pass


class Worker:
    """The ``--worker`` subprocess that runs the quantum methods, started on first use and again
    after a kill (so a call past its hard limit leaves nothing running behind the next one)."""

    def __init__(self) -> None:
        self.proc, self.buf = None, b""

    def _start(self) -> None:
        self.proc = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), "--worker"],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        self.buf = b""
        msg = self._recv(time.monotonic() + READY_S)
        if not msg or msg[0] != "ready":
            self.kill()
            raise WorkerDied(f"the worker did not start within {READY_S:g} s")

    def _recv(self, deadline: float) -> list | None:
        while b"\n" not in self.buf:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self.proc.stdout], [], [], left)[0]:
                return None
            chunk = os.read(self.proc.stdout.fileno(), 1 << 16)
            if not chunk:
                raise WorkerDied(f"the worker exited with code {self.proc.wait()}")
            self.buf += chunk
        line, self.buf = self.buf.split(b"\n", 1)
        return json.loads(line)

    def kill(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        self.proc = None

    def close(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.stdin.close()
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.kill()
        self.proc = None

    def call(self, method: str, net: str, q: Query, lim: Limits, seed: int) -> dict:
        row = empty_row(method, net, q, lim)
        try:
            if self.proc is None or self.proc.poll() is not None:
                self._start()
            self.proc.stdin.write((json.dumps({"method": method, "network": net, "query": q.to_dict(), "limits": lim.to_dict(),
                                               "seed": seed}) + "\n").encode())
            self.proc.stdin.flush()
            deadline, t0, prog = time.monotonic() + SETUP_S + lim.hard_s, None, {}
            while True:
                msg = self._recv(deadline)
                if msg is None:
                    break
                kind, data = msg
                if kind == "row":
                    return data
                if kind == "started":
                    t0 = time.monotonic()
                    deadline = t0 + lim.hard_s
                elif kind == "progress":
                    prog.update(data)
        except (WorkerDied, OSError) as exc:
            self.kill()
            row.update(status="error", error=_error(exc))
            return row
        self.kill()
        n = prog.get("samples")
        row.update(status="timeout", wall_s=None if t0 is None else time.monotonic() - t0,
                   error=(f"hard limit of {lim.hard_s:g} s reached (worker killed)" if t0 is not None
                          else f"set-up took over {SETUP_S:g} s (worker killed)")
                   + (f" after {n} of {lim.samples} samples" if n is not None else ""),
                   samples=n, posterior=prog.get("posterior") if n else None, qubits=prog.get("qubits"),
                   simulator_calls=prog.get("simulator_calls"), sampler_calls=prog.get("sampler_calls"),
                   queries_per_sample=prog["queries"] / n if n and prog.get("queries") is not None else None,
                   extra={k: v for k, v in prog.items() if k not in ("posterior", "samples", "qubits")})
        return add_tvd(row, q, seed)


# --- summary -------------------------------------------------------------------------------------

def _sum(rows, key):
    vals = [r[key] for r in rows if r[key] is not None]
    return sum(vals) if vals else None


def summarize(rows: list[dict], networks: list[str]) -> dict:
    out = {}
    for net in networks:
        rs = [r for r in rows if r["network"] == net]
        if not rs:
            continue
        per = {}
        for name in METHODS:
            mr = [r for r in rs if r["method"] == name]
            if not mr:
                continue
            done = [r for r in mr if r["tvd"] is not None]
            samples = _sum(done, "samples")
            calls, wall = _sum(mr, "simulator_calls"), _sum(mr, "wall_s")
            sampled = [r for r in done if r["samples"]]
            per[name] = {
                "queries": len(mr), "status": {s: sum(r["status"] == s for r in mr) for s in {r["status"] for r in mr}},
                "complete": all(r["status"] == "ok" for r in mr),
                "median_tvd": statistics.median(r["tvd"] for r in done) if done else None,
                "max_tvd": max(r["tvd"] for r in done) if done else None,
                "median_tvd_floor": statistics.median(r["tvd_floor"] for r in sampled) if sampled else None,
                "total_samples": samples, "total_simulator_calls": calls, "total_wall_s": wall,
                "simulator_calls_per_sample": (_sum(sampled, "simulator_calls") / samples
                                               if samples and _sum(sampled, "simulator_calls") is not None else None),
                "wall_s_per_sample": _sum(sampled, "wall_s") / samples if samples else None,
                "median_queries_per_sample": (statistics.median(r["queries_per_sample"] for r in sampled
                                                                if r["queries_per_sample"] is not None)
                                              if any(r["queries_per_sample"] is not None for r in sampled) else None),
            }
        out[net] = {"methods": per, "qbrl_vs": {peer: versus(rs, peer) for peer in QUANTUM_PEERS}}
    return out


def versus(rows: list[dict], peer: str) -> dict:
    """qbrl against ``peer`` on the queries both answered with samples (pooled per-sample rates:
    peer / qbrl, so > 1 means qbrl needs less), and lower bounds on the queries where the peer
    produced no sample in its time (its wall spent, and at least one simulator call per sample:
    pyAgrum runs one shot per attempt)."""
    by = {(r["query"], r["method"]): r for r in rows}
    paired, bounds = [], []
    for (qid, m), qr in by.items():
        if m != "qbrl" or not qr["samples"]:
            continue
        pr = by.get((qid, peer))
        if pr is None or pr["status"] == "not_applicable":
            continue
        if pr["samples"]:
            paired.append((qr, pr))
        elif pr["wall_s"]:
            q_wall, q_calls = qr["wall_s"] / qr["samples"], qr["simulator_calls"] / qr["samples"]
            bounds.append({"query": qid, "peer_status": pr["status"],
                           "wall_per_sample_at_least": pr["wall_s"] / q_wall,
                           "calls_per_sample_at_least": (max(pr["simulator_calls"] or 0, 1) / q_calls
                                                         if q_calls else None)})
    if not paired and not bounds:
        return {"why": "no query answered by both"}

    def pooled(key: str) -> float | None:
        if not paired or any(pr[key] is None or qr[key] is None for qr, pr in paired):
            return None
        pq = sum(qr[key] for qr, _ in paired) / sum(qr["samples"] for qr, _ in paired)
        pp = sum(pr[key] for _, pr in paired) / sum(pr["samples"] for _, pr in paired)
        return _ratio(pp, pq)

    return {
        "paired_queries": [qr["query"] for qr, _ in paired],
        "like_for_like": bool(paired) and not bounds and all(pr["status"] == "ok" for _, pr in paired),
        "calls_per_sample": pooled("simulator_calls"),
        "wall_per_sample": pooled("wall_s"),
        "total_calls": _ratio(sum(pr["simulator_calls"] or 0 for _, pr in paired),
                              sum(qr["simulator_calls"] or 0 for qr, _ in paired)) if paired else None,
        "total_wall": _ratio(sum(pr["wall_s"] for _, pr in paired), sum(qr["wall_s"] for qr, _ in paired))
        if paired else None,
        "median_tvd": _ratio(statistics.median(pr["tvd"] for _, pr in paired),
                             statistics.median(qr["tvd"] for qr, _ in paired)) if paired else None,
        "bounds": bounds,
    }


def _met(v: dict, key: str, goal: float) -> bool | None:
    """Pooled ratio >= goal on the paired queries and every bound >= goal (None: nothing to judge)."""
    vals = ([v[key]] if v.get(key) is not None else []) + [b[f"{key}_at_least"] for b in v.get("bounds", [])
                                                          if b.get(f"{key}_at_least") is not None]
    return all(x >= goal for x in vals) if vals else None


def _ratio(a, b):
    """a / b: "how many times more the peer needs than qbrl" (None where undefined)."""
    if a is None or b is None:
        return None
    return math.inf if b == 0 and a > 0 else (a / b if b else None)


def goals(rows: list[dict], summary: dict) -> dict:
    out = {}
    for net in GOAL_NETWORKS:
        s = summary.get(net)
        if not s or "qbrl" not in s["methods"]:
            out[net] = {"why": "not run"}
            continue
        qrows = [r for r in rows if r["network"] == net and r["method"] == "qbrl"]
        tvds = [r["tvd"] for r in qrows]
        tvd_met = bool(tvds) and all(t is not None and t <= TVD_GOAL for t in tvds)
        pa = s["qbrl_vs"].get("pyagrum-qbn", {})
        peers = {p: s["qbrl_vs"][p] for p in QUANTUM_PEERS if "why" not in s["qbrl_vs"].get(p, {"why": 1})}
        wall_met = {p: _met(v, "wall_per_sample", 1.0) for p, v in peers.items()}
        out[net] = {
            "tvd": {"goal": f"every query's TVD <= {TVD_GOAL} at {qrows[0]['samples_requested']} samples",
                    "values": tvds, "floors": [r["tvd_floor"] for r in qrows], "met": tvd_met},
            "calls_vs_pyagrum": {"goal": f">= {CALLS_GOAL:g}x fewer simulator calls per sample than pyagrum-qbn",
                                 "ratio": pa.get("calls_per_sample"),
                                 "bounds": [b["calls_per_sample_at_least"] for b in pa.get("bounds", [])],
                                 "like_for_like": pa.get("like_for_like"), "met": _met(pa, "calls_per_sample", CALLS_GOAL)},
            "wall_vs_peers": {"goal": "less wall time per sample than every quantum peer that answers here",
                              "ratios": {p: v.get("wall_per_sample") for p, v in peers.items()},
                              "bounds": {p: [b["wall_per_sample_at_least"] for b in v.get("bounds", [])]
                                         for p, v in peers.items()},
                              "met_per_peer": wall_met,
                              "met": bool(wall_met) and all(m is True for m in wall_met.values())},
        }
    return out


# --- environment ---------------------------------------------------------------------------------

def versions() -> dict:
    out = {"python": sys.version.split()[0]}
    for dist in ("qbrl", "qiskit", "qiskit-aer", "qiskit-ibm-runtime", "pyagrum", "qiskit-machine-learning",
                 "pgmpy", "numpy", "networkx", "pandas"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = None
    out["qbrl"] = out["qbrl"] or qbrl.__version__
    return out


def machine() -> dict:
    return {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
            "cpu_count": os.cpu_count(),
            "cpu_affinity": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
            "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None}


def seed_of(seed: int, q: Query, method: str) -> int:
    """The seed of one call: ``SeedSequence([seed, network, target, method])`` by registry positions,
    so a subset of networks or methods leaves every other call's seed as it is."""
    key = [seed, list(NETWORKS).index(q.network), NETWORKS[q.network].index(q.target), list(METHODS).index(method)]
    return int(np.random.SeedSequence(key).generate_state(1)[0])


def call(method: Method, net: Net, q: Query, lim: Limits, seed: int, worker: Worker | None) -> dict:
    """One row: quantum methods in their worker (killed at the hard limit), the others here."""
    if not method.quantum or worker is None:
        return run_one(method, net, q, lim, seed)
    why = method.applicable(net)
    if why:
        return {**empty_row(method.name, net.name, q, lim), "status": "not_applicable", "error": why}
    return worker.call(method.name, net.name, q, lim, seed)


def warm_up() -> None:
    """One tiny transpile-and-run on Aer before anything is timed, so that no method pays for
    Qiskit's and Aer's first-call start-up."""
    from qiskit import QuantumCircuit, transpile
    from qiskit_aer import AerSimulator
    qc = QuantumCircuit(2)
    qc.h(0)
    qc.cx(0, 1)
    qc.measure_all()
    sim = AerSimulator()
    sim.run(transpile(qc, sim), shots=10).result()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=None, metavar="PATH", help="write the results here (atomically)")
    ap.add_argument("--force", action="store_true", help="replace an existing --json file")
    ap.add_argument("--quick", action="store_true", help="one tiny network and query (about 20 s)")
    ap.add_argument("--networks", default=None,
                    help=f"comma-separated, from {', '.join(NETWORKS)} (default {','.join(DEFAULT_NETWORKS)})")
    ap.add_argument("--methods", default=",".join(METHODS), help=f"comma-separated, from {', '.join(METHODS)}")
    ap.add_argument("--samples", type=int, default=None, help="posterior samples per query (default 1000)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--budget", type=float, default=None,
                    help="seconds per peer call after which no new sample starts (default 20; --quick 3)")
    ap.add_argument("--hard-limit", type=float, default=None,
                    help="seconds per call before it is stopped (the worker is killed; default 90; --quick 20)")
    ap.add_argument("--in-process", action="store_true",
                    help="run the quantum methods in this process (no hard limit; for debugging)")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        return worker_main()
    if args.json:
        check_output_file(args.json, force=args.force, flag="--json")
    nets = (args.networks.split(",") if args.networks else list(QUICK_NETWORKS if args.quick else DEFAULT_NETWORKS))
    nets = [n.strip() for n in nets if n.strip()]
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    for n in nets:
        if n not in NETWORKS:
            ap.error(f"unknown network {n!r}; choose from {', '.join(NETWORKS)}")
    for m in methods:
        if m not in METHODS:
            ap.error(f"unknown method {m!r}; choose from {', '.join(METHODS)}")
    samples = args.samples or (200 if args.quick else 1000)
    lim = Limits(samples=samples, budget_s=args.budget or (3.0 if args.quick else 20.0),
                 hard_s=args.hard_limit or (20.0 if args.quick else 90.0))
    logging.disable(logging.WARNING)  # pgmpy's and pyAgrum's chatter
    warnings.filterwarnings("ignore", category=FutureWarning)
    t0 = time.perf_counter()
    if args.in_process:
        warm_up()
    queries, skipped, rows = [], [], []
    worker = None if args.in_process else Worker()
    try:
        for name in nets:
            net = load_net(name)
            qs, sk = make_queries(net, args.seed)
            if args.quick:
                qs = qs[:1]
            queries += qs
            skipped += [{"network": name, **s} for s in sk]
            for q in qs:
                log(f"[{time.perf_counter() - t0:6.1f}s] {q.id}: P({q.target} | {q.evidence}), P(e) = {q.p_evidence:.4g}")
                for mname in methods:
                    rows.append(call(METHODS[mname], net, q, lim, seed_of(args.seed, q, mname), worker))
                    r = rows[-1]
                    tv = f"{r['tvd']:.4f}" if r["tvd"] is not None else "-"
                    log(f"    {mname:16s} {r['status']:14s} tvd {tv:>7s}  samples {r['samples']}  "
                        f"calls {r['simulator_calls']}  wall {r['wall_s'] or 0:.2f}s"
                        + (f"  ({r['error'][:100]})" if r["error"] else ""))
    finally:
        if worker is not None:
            worker.close()
    summary = summarize(rows, nets)
    out = {
        "config": {"networks": nets, "methods": methods, "samples": samples, "seed": args.seed, "quick": args.quick,
                   "budget_s": lim.budget_s, "hard_limit_s": lim.hard_s,
                   "query_rule": {"targets": {n: list(NETWORKS[n]) for n in nets}, "evidence_leaves": EVIDENCE_LEAVES,
                                  "min_p_evidence": MIN_P_EVIDENCE, "max_draws": MAX_DRAWS,
                                  "values": "uniform over the leaf's values", "rng": "SeedSequence([seed, network index])"},
                   "wall_s": time.perf_counter() - t0},
        "machine": machine(),
        "versions": versions(),
        "queries": [q.to_dict() for q in queries],
        "skipped_targets": skipped,
        "rows": rows,
        "summary": summary,
        "goals": goals(rows, summary),
    }
    text = json.dumps(out, indent=1, default=_plain) + "\n"
    if args.json:
        write_text(args.json, text)
        log(f"wrote {args.json} in {time.perf_counter() - t0:.0f} s")
    else:
        print(json.dumps({"summary": summary, "goals": out["goals"]}, indent=1, default=_plain))
    return 0


if __name__ == "__main__":
    sys.exit(main())
