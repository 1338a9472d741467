"""The ``"aer"`` executor: Qiskit Aer's ``AerSimulator`` run directly, one call per round.

See :mod:`qbrl.quantum.backends` for the executor protocol and what a round is; this module holds
what is Aer-specific: the circuits of a round with the beliefs as parameter sets (Aer's runtime
parameter binding), outcomes read as counts, and a simulator that prepares each cached circuit
once (assembly and Parameter positions) instead of in every job. That simulator overrides private
Aer methods, so it is guarded (:func:`simulator_class`): on an untested qiskit-aer, or with
``QBRL_AER_FAST_PATH=0``, the stock ``AerSimulator`` runs instead, with the same counts. What an
executor keeps between calls is bounded (:class:`SizedLRU`; docs/quantum.md).

**Ladder mode** (``ladder=True``; the default from :data:`LADDER_QUBITS` qubits on, where
simulation dominates): per (template, belief) one circuit B, G, G, … up to the deepest k the call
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

import functools
import inspect
import math
import os
import re
import time
import warnings
import weakref
from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Any

import numpy as np

from ..compile import CompileCache
from ..compile.targets import as_target
from ..guards import check_grover_power, check_statevector_memory
from ..rng import seed_int
from .backends import AER_BASIS, SMALL_QUBITS, CircuitExecutor, JobInfo, decode_into

__all__ = [
    "AerExecutor", "LADDER_QUBITS", "FAST_PATH_ENV", "FAST_PATH_TESTED", "ASSEMBLED_CACHE_BYTES",
    "LADDER_CACHE_BYTES", "SizedLRU", "fast_path_problem", "simulator_class",
]

LADDER_QUBITS = 16  # ladder mode by default from this many qubits on (where simulation dominates)
MAX_FIRST_DEPTH = 64  # a first ladder goes to k = ceil(1/sqrt(P̂)) at most this deep

# --- the guarded fast path -------------------------------------------------------------------
FAST_PATH_ENV = "QBRL_AER_FAST_PATH"  # "0" (or false/no/off): always Aer's stock AerSimulator
FAST_PATH_TESTED = ((0, 17), (0, 18))  # qiskit-aer (major, minor) series the fast path is tested on
# the private Aer methods and helpers the fast path calls or overrides, by parameter names
_PRIVATE_SIGNATURES = {
    "AerBackend._execute_circuits_job": ("self", "circuits", "parameter_binds", "run_options", "job_id",
                                         "format_result"),
    "AerBackend._convert_circuit_binds": ("self", "circuit", "binds", "idx_map"),
    "AerBackend._convert_binds": ("self", "circuits", "parameter_binds", "idx_maps"),
    "AerBackend._compile": ("self", "circuits", "run_options"),
    "AerBackend._format_results": ("output",),
    "AerSimulator._execute_circuits": ("self", "aer_circuits", "noise_model", "config"),
    "aer_compiler.assemble_circuits": ("circuits", "basis_gates"),
    "aer_compiler.generate_aer_config": ("circuits", "backend_options", "run_options"),
}
_WARNED = False  # the fallback warns once per process

# --- what the executors keep (estimates, measured with qiskit 2.6 / qiskit-aer 0.18) ---------
AER_BYTES_PER_INSTRUCTION = 800  # an assembled AerCircuit of u/cx gates (~740 B measured)
CIRCUIT_BYTES_PER_INSTRUCTION = 200  # a QuantumCircuit (~150 B measured)
ASSEMBLED_CACHE_BYTES = 48 * 2**20  # the simulator's assembled circuits: ~60k instructions
LADDER_CACHE_BYTES = 64 * 2**20  # the ladder circuits an AerExecutor keeps: ~330k instructions


def _installed_version() -> str:
    import qiskit_aer

    return str(getattr(qiskit_aer, "__version__", "unknown"))


def _signature_problem() -> str | None:
    """Why the private Aer API the fast path relies on differs from the tested one, or None."""
    try:
        from qiskit_aer import AerSimulator
        from qiskit_aer.backends import aer_compiler
        from qiskit_aer.backends.aerbackend import AerBackend, AerConfig
    except ImportError as exc:  # a module moved
        return f"cannot import Aer's internals ({exc})"
    owners = {"AerBackend": AerBackend, "AerSimulator": AerSimulator, "aer_compiler": aer_compiler}
    found = tuple(getattr(owners[name.split(".")[0]], name.split(".")[1], None) for name in _PRIVATE_SIGNATURES)
    return _check_signatures(found, hasattr(AerConfig, "GLOBAL_PHASE_POS"))


@functools.lru_cache(maxsize=8)
def _check_signatures(found: tuple, has_phase_pos: bool) -> str | None:
    """:func:`_signature_problem` for the functions ``found`` (cached per set of functions)."""
    for (name, params), fn in zip(_PRIVATE_SIGNATURES.items(), found):
        if fn is None:
            return f"{name} is missing"
        try:
            got = tuple(inspect.signature(fn).parameters)
        except (TypeError, ValueError):
            return f"{name} has no readable signature"
        if got != params:
            return f"{name} takes {got}, the fast path was written for {params}"
    if not has_phase_pos:
        return "AerConfig.GLOBAL_PHASE_POS is missing"
    return None


def fast_path_problem() -> str | None:
    """Why the fast path cannot be used with the installed qiskit-aer (None: it can).

    The fast path (:func:`_assembling_simulator_class`) overrides private ``AerBackend`` methods,
    so it is used only on the qiskit-aer series in :data:`FAST_PATH_TESTED` and only when those
    methods have the parameters it was written for (checked with :func:`inspect.signature`).
    """
    version = _installed_version()
    m = re.match(r"(\d+)\.(\d+)", version)
    if m is None or (int(m[1]), int(m[2])) not in FAST_PATH_TESTED:
        tested = ", ".join(f"{a}.{b}" for a, b in FAST_PATH_TESTED)
        return f"qiskit-aer {version} is outside the series the fast path is tested on ({tested})"
    why = _signature_problem()
    return None if why is None else f"qiskit-aer {version}: {why}"


def fast_path_enabled_by_env() -> bool:
    """False when :data:`FAST_PATH_ENV` is "0", "false", "no" or "off" (any case)."""
    return os.environ.get(FAST_PATH_ENV, "1").strip().lower() not in ("0", "false", "no", "off")


def simulator_class():
    """The simulator class an :class:`AerExecutor` builds: the fast path when it is usable,
    else Aer's stock ``AerSimulator`` (same counts for the same seed, slower on small circuits).

    ``QBRL_AER_FAST_PATH=0`` chooses the stock class silently; an untested or changed
    qiskit-aer chooses it with one ``UserWarning`` per process.
    """
    from qiskit_aer import AerSimulator

    if not fast_path_enabled_by_env():
        return AerSimulator
    why = fast_path_problem()
    if why is None:
        return _assembling_simulator_class()
    global _WARNED
    if not _WARNED:
        _WARNED = True
        warnings.warn(f"qbrl: {why}; using the stock AerSimulator (same results, slower on small "
                      f"circuits). Set {FAST_PATH_ENV}=0 to choose it without this warning.",
                      UserWarning, stacklevel=3)
    return AerSimulator


class SizedLRU:
    """A least-recently-used map bounded by the summed ``size(value)`` (an estimate in bytes).

    Inserting evicts the oldest entries until the total is within ``max_bytes``; the newest entry
    always stays, even alone above the bound (it is the one in use). ``hits``/``misses`` count
    :meth:`get` calls, for tests and benchmarks.
    """

    def __init__(self, max_bytes: int, size: Callable[[Any], int]) -> None:
        if isinstance(max_bytes, bool) or not isinstance(max_bytes, int) or max_bytes < 0:
            raise ValueError(f"max_bytes must be a non-negative int, got {max_bytes!r}")
        self.max_bytes, self._size = max_bytes, size
        self._data: OrderedDict[Hashable, tuple[Any, int]] = OrderedDict()
        self.nbytes = 0
        self.hits = self.misses = self.evictions = 0

    def get(self, key: Hashable) -> Any:
        entry = self._data.get(key)
        if entry is None:
            self.misses += 1
            return None
        self._data.move_to_end(key)
        self.hits += 1
        return entry[0]

    def put(self, key: Hashable, value: Any) -> None:
        old = self._data.pop(key, None)
        if old is not None:
            self.nbytes -= old[1]
        n = int(self._size(value))
        self._data[key] = (value, n)
        self.nbytes += n
        while self.nbytes > self.max_bytes and len(self._data) > 1:
            _, (_, m) = self._data.popitem(last=False)
            self.nbytes -= m
            self.evictions += 1

    def pop(self, key: Hashable) -> None:
        old = self._data.pop(key, None)
        if old is not None:
            self.nbytes -= old[1]

    def clear(self) -> None:
        self._data.clear()
        self.nbytes = 0

    def __len__(self) -> int:
        return len(self._data)

    def __contains__(self, key: Hashable) -> bool:
        return key in self._data

    def __repr__(self) -> str:
        return f"SizedLRU(entries={len(self)}, nbytes={self.nbytes}, max_bytes={self.max_bytes})"


@functools.cache
def _assembling_simulator_class():
    """``AerSimulator`` that converts each circuit to Aer's form once, not in every job.

    Aer's ``run`` re-assembles every circuit (QuantumCircuit -> AerCircuit) in every job, which
    costs about 2 ms per small circuit, more than simulating it. Our circuits are immutable and
    cached (:class:`qbrl.compile.CompileCache`), so the assembled form is kept per circuit object
    (in a :class:`SizedLRU` of ``cache_bytes``, default :data:`ASSEMBLED_CACHE_BYTES`) and only
    the parameter sets and the seed change between jobs. Jobs with a noise model, or anything
    unusual, take Aer's own path. This copies the steps of Aer's private ``_execute_circuits_job``
    (qiskit-aer 0.17-0.18, :data:`FAST_PATH_TESTED`); :func:`simulator_class` uses it only where
    :func:`fast_path_problem` finds nothing, and tests/test_aer_fastpath.py checks that its
    counts equal the stock simulator's bit for bit.
    """
    import datetime

    from qiskit.circuit import ParameterExpression
    from qiskit_aer import AerSimulator
    from qiskit_aer.backends.aer_compiler import assemble_circuits, generate_aer_config
    from qiskit_aer.backends.aerbackend import AerConfig

    def assembled_size(entry) -> int:
        return 512 + AER_BYTES_PER_INSTRUCTION * len(entry[0].data)

    def slots_size(entry) -> int:
        return 256 + 128 * len(entry[1])

    class AssemblingAerSimulator(AerSimulator):
        def __init__(self, *args, cache_bytes: int = ASSEMBLED_CACHE_BYTES, **kwargs):
            super().__init__(*args, **kwargs)
            # id(circuit) -> (circuit, AerCircuit, idx_map); the circuit is held so its id stays its own
            self._qbrl_assembled = SizedLRU(cache_bytes, assembled_size)
            # id(circuit) -> (circuit, [(position, Parameter or expression)])
            self._qbrl_params = SizedLRU(max(cache_bytes // 16, 1 << 20), slots_size)

        def _convert_circuit_binds(self, circuit, binds, idx_map):
            # Aer walks every instruction of every circuit in every job to find the Parameters;
            # the positions are fixed per (cached) circuit, so find them once.
            entry = self._qbrl_params.get(id(circuit))
            if entry is None or entry[0] is not circuit:
                slots = [((AerConfig.GLOBAL_PHASE_POS, -1), circuit.global_phase)]
                for index, instruction in enumerate(circuit.data):
                    if instruction.operation.is_parameterized():
                        for bind_pos, param in enumerate(instruction.operation.params):
                            slots.append(((idx_map[index] if idx_map else index, bind_pos), param))
                slots = [(pos, prm) for pos, prm in slots
                         if isinstance(prm, ParameterExpression) and prm.parameters]
                entry = (circuit, slots)
                self._qbrl_params.put(id(circuit), entry)
            out = []
            n_rows = len(next(iter(binds.values()))) if binds else 0
            for pos, prm in entry[1]:
                if prm in binds:
                    out.append([pos, binds[prm]])
                else:  # an expression of the belief Parameters: bound row by row, as Aer does
                    rows = [{q: binds[q][i] for q in prm.parameters & binds.keys()} for i in range(n_rows)]
                    out.append([pos, [float(prm.bind(r)) for r in rows]])
            return out

        def _execute_circuits_job(self, circuits, parameter_binds, run_options, job_id="", format_result=True):
            if (getattr(self.options, "noise_model", None) is not None or run_options.get("noise_model") is not None
                    or self._target is not None or len({id(c) for c in circuits}) != len(circuits)):
                return super()._execute_circuits_job(circuits, parameter_binds, run_options, job_id, format_result)
            start = time.time()
            aer_circuits, idx_maps = [], []
            for c in circuits:
                entry = self._qbrl_assembled.get(id(c))
                if entry is None or entry[0] is not c:
                    compiled, _ = self._compile([c], **run_options)
                    (ac,), (im,) = assemble_circuits(compiled)
                    entry = (c, ac, im)
                    self._qbrl_assembled.put(id(c), entry)
                aer_circuits.append(entry[1])
                idx_maps.append(entry[2])
            if parameter_binds:
                run_options["parameterizations"] = self._convert_binds(circuits, parameter_binds, idx_maps)
            elif any(c.parameters for c in circuits):
                return super()._execute_circuits_job(circuits, parameter_binds, run_options, job_id, format_result)
            for i, ac in enumerate(aer_circuits):
                ac.circ_id = i
            config = generate_aer_config(circuits, self.options, **run_options)
            metadata = {i: c.metadata for i, c in enumerate(circuits)}
            output = self._execute_circuits(aer_circuits, None, config)
            if not isinstance(output, dict):
                raise RuntimeError("Aer simulation terminated without returning valid output")
            output["job_id"] = job_id
            output["date"] = datetime.datetime.now().isoformat()
            output["backend_name"] = self.name
            output["backend_version"] = self.configuration().backend_version
            for result in output["results"]:
                if "header" in result:
                    result["header"]["metadata"] = metadata[result.pop("circ_id")]
            output["time_taken"] = time.time() - start
            return self._format_results(output) if format_result else output

    return AssemblingAerSimulator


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
                 cache_bytes: int | None = None, **options: Any) -> None:
        super().__init__(target=list(AER_BASIS) if target is None else target, opt=opt, cache=cache,
                         memory_limit=memory_limit)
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
        out: list = [None] * len(groups)  # mixed widths: each part its own way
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

    def _run_ladder(self, groups, tpls, gen):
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
        circuits, binds, order = [], [], []
        by_depth: dict[tuple, int] = {}
        for key, k in need.items():
            have = self._ladders.get(key)
            if have is None:  # first ladder: as deep as exponential search usually reaches, ~1/sqrt(P̂)
                p = groups[first[key]].query.p_estimate
                hint = min(math.ceil(1.0 / math.sqrt(p)), MAX_FIRST_DEPTH) if p and p > 0 else 0
                depth = max(k, hint)
            else:
                depth = max(k, 2 * (len(have) - 1))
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
                binds[c].append(self._parameter_rows(tpl, [groups[first[key]].query])[0])
        sim_s, rows = 0.0, 0
        if circuits:
            check_statevector_memory(max(c.num_qubits for c in circuits), limit=self.memory_limit)  # guard
            kw = {}
            if any(len(b) for b in binds):
                kw["parameter_binds"] = [
                    {p: [row[j] for row in b] for j, p in enumerate(circ.parameters)} if b else {}
                    for circ, b in zip(circuits, binds)]
            threads = self.threads if self.threads else 0
            try:
                result = self.simulator.run(circuits, shots=1, seed_simulator=seed_int(gen),
                                            max_parallel_threads=threads, **kw).result()
            except Exception as exc:
                raise self._fail(groups, exc) from exc
            if not result.success:
                raise self._fail(groups, result.status)
            sim_s = float(result.metadata.get("time_taken_execute", 0.0) or 0.0)
            exp = 0
            for members in order:
                for key, depth in members:
                    data = result.data(exp)
                    cdfs = []
                    for j in range(depth + 1):
                        p = np.asarray(data[f"k{j}"], dtype=float)
                        cdf = np.cumsum(p)
                        if not abs(cdf[-1] - 1.0) < 1e-6:
                            raise RuntimeError(f"aer ladder: probabilities at k={j} sum to {cdf[-1]!r}")
                        cdf /= cdf[-1]
                        cdfs.append(cdf)
                    self._ladders[key] = cdfs
                    exp += 1
                    rows += 1
        out: list = [None] * len(groups)
        for i, (g, tpl, key) in enumerate(zip(groups, tpls, keys)):
            cdf = self._ladders[key][g.k]
            ints = np.minimum(np.searchsorted(cdf, gen.random(g.shots), side="right"), cdf.size - 1)
            accept, vals = tpl.decode(ints.astype(np.int64))
            out[i] = (np.asarray(accept, dtype=bool), np.asarray(vals, dtype=np.int64))
        return out, JobInfo(pubs=rows, simulation_s=sim_s)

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

    def _run_counts(self, groups, gen):
        merged = self._merge(groups)
        circuits, binds, counts_rows = [], [], []
        need = max(g.shots for g in groups)
        for _tpl, circ, table, _members in merged:
            circuits.append(circ)
            if table is None:
                binds.append({})
                counts_rows.append(1)
            else:
                binds.append({p: table[:, j].tolist() for j, p in enumerate(circ.parameters)})
                counts_rows.append(table.shape[0])
        wide = max(c.num_qubits for c in circuits) >= SMALL_QUBITS
        threads = self.threads if self.threads else (0 if wide else 1)
        kw = {"parameter_binds": binds} if any(binds) else {}
        check_statevector_memory(max(c.num_qubits for c in circuits), limit=self.memory_limit)  # guard
        try:
            if not wide and "fusion_enable" not in self._options:
                kw["fusion_enable"] = False  # measured: fusion's set-up dominates small circuits
            result = self.simulator.run(circuits, shots=need, seed_simulator=seed_int(gen),
                                        max_parallel_threads=threads, **kw).result()
        except Exception as exc:  # surface backend failures with the circuits named
            raise self._fail(groups, exc) from exc
        if not result.success:
            raise self._fail(groups, result.status)
        sim_s = float(result.metadata.get("time_taken_execute", 0.0) or 0.0)
        out: list = [None] * len(groups)
        exp = 0
        for (tpl, _circ, _table, members), n_rows in zip(merged, counts_rows):
            want: dict[int, int] = {}
            for i, row in members:
                want[row] = max(want.get(row, 0), groups[i].shots)
            ints = []
            for row in range(n_rows):
                data = result.results[exp + row].data.counts
                keys = np.fromiter((int(k, 16) for k in data), dtype=np.int64, count=len(data))
                cnt = np.fromiter(data.values(), dtype=np.int64, count=len(data))
                take = gen.multivariate_hypergeometric(cnt, want.get(row, 0)) if want.get(row, 0) < need else cnt
                shots = np.repeat(keys, take)
                gen.shuffle(shots)
                ints.append(shots)
            exp += n_rows
            decode_into(out, groups, tpl, members, ints)
        return out, JobInfo(pubs=sum(counts_rows), simulation_s=sim_s)
