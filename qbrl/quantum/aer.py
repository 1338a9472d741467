"""The ``"aer"`` executor: Qiskit Aer's ``AerSimulator`` run directly, one call per round.

See :mod:`qbrl.quantum.backends` for the executor protocol and what a round is; this module holds
what is Aer-specific: the circuits of a round with the beliefs as parameter sets (Aer's runtime
parameter binding), outcomes read as counts, and a simulator that prepares each cached circuit
once (assembly and Parameter positions) instead of in every job. That simulator overrides private
Aer methods, so it is guarded (:func:`simulator_class`, in :mod:`qbrl.quantum.aer_fastpath` with
the rest of the fast path and importable from here): on an untested qiskit-aer, or with
``QBRL_AER_FAST_PATH=0``, the stock ``AerSimulator`` runs instead, with the same counts. What an
executor keeps between calls is bounded (:class:`SizedLRU`; docs/quantum.md).

**Ladder mode** (``ladder=True``; the default at every width, :data:`LADDER_QUBITS`, on targets
without routing): per (template, belief) one circuit B, G, G, … up to the deepest k the call
needs, with Aer's ``save_probabilities`` of the measured qubits after B and after every G; the
shots of B·G^k are drawn (with the engine's rng) from the k-th saved distribution. That is the
same law as running B·G^k with shots, since Aer too samples the shots of a circuit measured at
the end from one final state; it saves only simulation time: a call's exponential search asks
for many k over many rounds at one belief, and a ladder simulates each G once. The saved
distributions are kept for one call (:meth:`prepare`); a later round that needs a deeper k
re-simulates the ladder to at least twice its depth; a first ladder goes as deep as
ceil(1/sqrt(P̂)) (the planner's estimate; exponential search's k rarely passes it). Costs are unchanged: every shot of B·G^k
is charged 2k + 1 queries, the executed gates are those of B·G^k, and ``circuits`` counts the
ladders simulated.
"""

from __future__ import annotations

import math
import weakref
from typing import Any

import numpy as np

from ..compile import CompileCache
from ..compile.targets import as_target
from ..guards import check_grover_power, check_statevector_memory
from ..rng import seed_int
from .aer_fastpath import (  # the fast path's names stay importable from here
    AER_BYTES_PER_INSTRUCTION,  # noqa: F401
    ASSEMBLED_CACHE_BYTES,
    FAST_PATH_ENV,
    FAST_PATH_TESTED,
    SizedLRU,
    _assembling_simulator_class,
    fast_path_enabled_by_env,  # noqa: F401
    fast_path_problem,
    simulator_class,
)
from .backends import AER_BASIS, SMALL_QUBITS, CircuitExecutor, JobInfo, decode_into

__all__ = [
    "AerExecutor", "LADDER_QUBITS", "FAST_PATH_ENV", "FAST_PATH_TESTED", "ASSEMBLED_CACHE_BYTES",
    "LADDER_CACHE_BYTES", "SizedLRU", "fast_path_problem", "simulator_class",
]

# ladder mode by default from this many qubits on: every width. Measured (warm lookahead decisions,
# H = 2, l = 5, one thread): tiger 21 -> 12 ms, robot 39 -> 29, 1d 25 -> 17, network 88 -> 64,
# shuttle.95 45 -> 31, 4x3.95 4959 -> 1900 ms; Aer's per-experiment cost dominates small circuits,
# and a ladder is one experiment per (template, belief) instead of one per (template, k)
LADDER_QUBITS = 1
MAX_FIRST_DEPTH = 64  # a first ladder goes to k = ceil(1/sqrt(P̂)) at most this deep

# --- what the executor keeps (estimates, measured with qiskit 2.6 / qiskit-aer 0.18; the
# simulator's assembled circuits: aer_fastpath.ASSEMBLED_CACHE_BYTES) -------------------------
CIRCUIT_BYTES_PER_INSTRUCTION = 200  # a QuantumCircuit (~150 B measured)
LADDER_CACHE_BYTES = 64 * 2**20  # the ladder circuits an AerExecutor keeps: ~330k instructions


class AerExecutor(CircuitExecutor):
    """Qiskit Aer's ``AerSimulator`` run directly; see the module docstring.

    What it keeps between calls is bounded (estimated bytes, least recently used first out):
    the simulator's assembled circuits (``cache_bytes``, default :data:`ASSEMBLED_CACHE_BYTES`)
    and the ladder circuits (:data:`LADDER_CACHE_BYTES`; they hold their template weakly, so
    they never keep a network alive). ``fast_path`` says which simulator class was built
    (:func:`simulator_class`).
    """

    label = "aer"

    def __init__(self, *, threads: int | None = None, target: Any = None, opt: int = 1,
                 cache: CompileCache | None = None, memory_limit: Any = None, ladder: bool | None = None,
                 cache_bytes: int | None = None, label: str | None = None, **options: Any) -> None:
        super().__init__(target=list(AER_BASIS) if target is None else target, opt=opt, cache=cache,
                         memory_limit=memory_limit)
        if label is not None:
            self.label = label
        self.threads = threads
        # fusion merges gates for wide circuits; on the small ones it costs more than it saves
        self._options = dict(options)
        cls = simulator_class()
        self.fast_path = cls is _assembling_simulator_class()
        if self.fast_path:
            options["cache_bytes"] = ASSEMBLED_CACHE_BYTES if cache_bytes is None else cache_bytes
        self.simulator = cls(**options)
        if ladder is not None and not isinstance(ladder, bool):
            raise TypeError(f"ladder must be True, False or None (automatic), got {ladder!r}")
        self.ladder = ladder
        self._ladders: dict[tuple, list[np.ndarray]] = {}  # (template id, belief key) -> cdf per k; one call
        # (template id, depth) -> (weakref to the template, circuit)
        self._ladder_cache = SizedLRU(LADDER_CACHE_BYTES,
                                      lambda e: 512 + CIRCUIT_BYTES_PER_INSTRUCTION * len(e[1].data))

    def prepare(self, queries: list) -> None:
        super().prepare(queries)
        self._ladders.clear()

    def _use_ladder(self, tpl) -> bool:
        if as_target(self.target).routed:
            return False
        if self.ladder is not None:
            return self.ladder
        return tpl.layout.num_qubits >= LADDER_QUBITS

    def run(self, groups, gen):
        tpls = [self.template(g.query) for g in groups]
        lad = [self._use_ladder(t) and g.circuit is None for t, g in zip(tpls, groups)]  # ladders hold B·G^k
        if not any(lad):
            return self._run_counts(groups, gen)
        if all(lad):
            return self._run_ladder(groups, tpls, gen)
        return self._run_mixed(groups, tpls, lad, gen)

    def _run_mixed(self, groups, tpls, lad, gen):
        """Mixed widths: the groups by counts first, then those by ladder, each part its own way."""
        out: list = [None] * len(groups)
        pubs, sim = 0, 0.0
        for flag in (False, True):
            idx = [i for i, f in enumerate(lad) if f == flag]
            sub = [groups[i] for i in idx]
            part, info = (self._run_ladder(sub, [tpls[i] for i in idx], gen) if flag
                          else self._run_counts(sub, gen))
            for i, o in zip(idx, part):
                out[i] = o
            pubs += info.pubs
            sim += info.simulation_s
        return out, JobInfo(pubs=pubs, simulation_s=sim)

    def _simulate(self, groups, circuits, *, shots: int, threads: int, gen, **kw):
        """One Aer job of ``circuits`` seeded from ``gen``: ``(result, simulation seconds)``; a
        failure names the groups' circuits."""
        check_statevector_memory(max(c.num_qubits for c in circuits), limit=self.memory_limit)  # guard
        try:
            result = self.simulator.run(circuits, shots=shots, seed_simulator=seed_int(gen),
                                        max_parallel_threads=threads, **kw).result()
        except Exception as exc:  # surface backend failures with the circuits named
            raise self._fail(groups, exc) from exc
        if not result.success:
            raise self._fail(groups, result.status)
        return result, float(result.metadata.get("time_taken_execute", 0.0) or 0.0)

    # --- ladder mode ---------------------------------------------------------------------------

    def _run_ladder(self, groups, tpls, gen):
        keys, need, first = self._ladder_needs(groups, tpls)
        circuits, binds, order = self._ladder_jobs(groups, tpls, need, first)
        rows, sim_s = self._simulate_ladders(groups, circuits, binds, order, gen)
        out = []
        for g, tpl, key in zip(groups, tpls, keys):
            cdf = self._ladders[key][g.k]
            ints = np.minimum(np.searchsorted(cdf, gen.random(g.shots), side="right"), cdf.size - 1)
            accept, vals = tpl.decode(ints.astype(np.int64))
            out.append((np.asarray(accept, dtype=bool), np.asarray(vals, dtype=np.int64)))
        return out, JobInfo(pubs=rows, simulation_s=sim_s)

    def _ladder_needs(self, groups, tpls):
        """``(keys, need, first)``: each group's ladder key (template, belief), the deepest k per
        key that its saved ladder lacks, and the first group of each key."""
        keys = []
        need: dict[tuple, int] = {}
        first: dict[tuple, int] = {}
        for i, (g, tpl) in enumerate(zip(groups, tpls)):
            key = (id(tpl), g.belief_key if tpl.B.num_parameters else b"")
            keys.append(key)
            first.setdefault(key, i)
            have = self._ladders.get(key)
            if have is None or len(have) <= g.k:
                need[key] = max(need.get(key, 0), g.k)
        return keys, need, first

    def _ladder_depth(self, key, k: int, query) -> int:
        """How deep the ladder of ``key`` is simulated to reach ``k``: a first one as deep as
        exponential search usually reaches, ~1/sqrt(P̂); a later one at least twice as deep."""
        have = self._ladders.get(key)
        if have is not None:
            return max(k, 2 * (len(have) - 1))
        p = query.p_estimate
        hint = min(math.ceil(1.0 / math.sqrt(p)), MAX_FIRST_DEPTH) if p and p > 0 else 0
        return max(k, hint)

    def _ladder_jobs(self, groups, tpls, need, first):
        """``(circuits, parameter rows per circuit, [(key, depth)] per circuit)``: one ladder
        circuit per (template, depth), the beliefs of its keys as its parameter rows."""
        circuits, binds, order = [], [], []
        by_depth: dict[tuple, int] = {}
        for key, k in need.items():
            query = groups[first[key]].query
            depth = self._ladder_depth(key, k, query)
            tpl = tpls[first[key]]
            ck = (id(tpl), depth)
            if ck not in by_depth:
                by_depth[ck] = len(circuits)
                circuits.append(self._ladder_circuit(tpl, depth))
                binds.append([])
                order.append([])
            c = by_depth[ck]
            order[c].append((key, depth))
            if tpl.B.num_parameters:
                binds[c].append(self._parameter_rows(tpl, [query])[0])
        return circuits, binds, order

    def _simulate_ladders(self, groups, circuits, binds, order, gen):
        """Simulate the ladder circuits (one shot each: only the saved distributions are read) and
        keep each key's cdf per k; ``(experiments, simulation seconds)``."""
        if not circuits:
            return 0, 0.0
        kw = {}
        if any(len(b) for b in binds):
            kw["parameter_binds"] = [
                {p: [row[j] for row in b] for j, p in enumerate(circ.parameters)} if b else {}
                for circ, b in zip(circuits, binds)]
        result, sim_s = self._simulate(groups, circuits, shots=1, threads=self.threads if self.threads else 0,
                                       gen=gen, **kw)
        exp = 0
        for members in order:
            for key, depth in members:
                self._ladders[key] = _saved_cdfs(result.data(exp), depth)
                exp += 1
        return exp, sim_s

    def _ladder_circuit(self, tpl, depth: int):
        """B, then ``depth`` times G, saving the measured qubits' probabilities ("k0".."k{depth}")
        after B and after every G; cached per (template, depth) like the other circuits."""
        key = (id(tpl), depth)
        hit = self._ladder_cache.get(key)
        if hit is not None and hit[0]() is tpl:
            return hit[1]
        from qiskit import QuantumCircuit, QuantumRegister
        from qiskit_aer.library import SaveProbabilities

        b, g = tpl.grover_pieces(target=self.target, opt=self.opt)
        check_grover_power(depth, instructions_per_iteration=len(g.data))  # guard: before composing
        n, meas = tpl.layout.num_qubits, tpl.measured_qubits
        qc = QuantumCircuit(QuantumRegister(n, "q"), name=f"ladder^{depth}")
        qc.compose(b, qubits=range(n), inplace=True)
        qc.append(SaveProbabilities(len(meas), label="k0"), [qc.qubits[j] for j in meas])
        for k in range(1, depth + 1):
            qc.compose(g, qubits=range(n), inplace=True)
            qc.append(SaveProbabilities(len(meas), label=f"k{k}"), [qc.qubits[j] for j in meas])
        self._ladder_cache.put(key, (weakref.ref(tpl), qc))
        return qc

    # --- counts --------------------------------------------------------------------------------

    def _run_counts(self, groups, gen):
        merged = self._merge(groups)
        circuits, binds, counts_rows = _counts_job(merged)
        need = max(g.shots for g in groups)
        wide = max(c.num_qubits for c in circuits) >= SMALL_QUBITS
        kw = {"parameter_binds": binds} if any(binds) else {}
        if not wide and "fusion_enable" not in self._options:
            kw["fusion_enable"] = False  # measured: fusion's set-up dominates small circuits
        result, sim_s = self._simulate(groups, circuits, shots=need,
                                       threads=self.threads if self.threads else (0 if wide else 1), gen=gen, **kw)
        out: list = [None] * len(groups)
        exp = 0
        for (tpl, _circ, _table, members), n_rows in zip(merged, counts_rows):
            want = _shots_wanted(groups, members)
            ints = [_row_shots(result.results[exp + row].data.counts, want.get(row, 0), need, gen)
                    for row in range(n_rows)]
            exp += n_rows
            decode_into(out, groups, tpl, members, ints)
        return out, JobInfo(pubs=sum(counts_rows), simulation_s=sim_s)


def _saved_cdfs(data, depth: int) -> list[np.ndarray]:
    """The cdfs of a ladder's saved distributions "k0".."k{depth}" (each checked to sum to 1)."""
    cdfs = []
    for j in range(depth + 1):
        p = np.asarray(data[f"k{j}"], dtype=float)
        cdf = np.cumsum(p)
        if not abs(cdf[-1] - 1.0) < 1e-6:
            raise RuntimeError(f"aer ladder: probabilities at k={j} sum to {cdf[-1]!r}")
        cdf /= cdf[-1]
        cdfs.append(cdf)
    return cdfs


def _counts_job(merged):
    """``(circuits, parameter binds, rows per circuit)`` of a counts job: a circuit without
    parameters binds ``{}`` and is one row."""
    circuits, binds, counts_rows = [], [], []
    for _tpl, circ, table, _members in merged:
        circuits.append(circ)
        if table is None:
            binds.append({})
            counts_rows.append(1)
        else:
            binds.append({p: table[:, j].tolist() for j, p in enumerate(circ.parameters)})
            counts_rows.append(table.shape[0])
    return circuits, binds, counts_rows


def _shots_wanted(groups, members) -> dict[int, int]:
    """The most shots a group of ``members`` wants of each parameter row."""
    want: dict[int, int] = {}
    for i, row in members:
        want[row] = max(want.get(row, 0), groups[i].shots)
    return want


def _row_shots(counts, want: int, need: int, gen) -> np.ndarray:
    """One parameter row's shots as integers in a random order: all ``need`` of its ``counts``, or
    ``want`` of them drawn without replacement when fewer are wanted."""
    keys = np.fromiter((int(k, 16) for k in counts), dtype=np.int64, count=len(counts))
    cnt = np.fromiter(counts.values(), dtype=np.int64, count=len(counts))
    take = gen.multivariate_hypergeometric(cnt, want) if want < need else cnt
    shots = np.repeat(keys, take)
    gen.shuffle(shots)
    return shots
