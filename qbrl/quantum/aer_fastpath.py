"""The guarded Aer fast path of the ``"aer"`` executor (:mod:`qbrl.quantum.aer`), and its bounded caches.

Aer's ``run`` re-assembles every circuit (QuantumCircuit -> AerCircuit) in every job; the fast path
is an ``AerSimulator`` that prepares each cached circuit once (assembly and Parameter positions)
instead (:func:`_assembling_simulator_class`). It overrides private Aer methods, so it is guarded
(:func:`simulator_class`): on an untested qiskit-aer (:func:`fast_path_problem`), or with
``QBRL_AER_FAST_PATH=0``, the stock ``AerSimulator`` runs instead, with the same counts. What the
simulator keeps between jobs is bounded (:class:`SizedLRU`; docs/quantum.md). The names here are
also importable from :mod:`qbrl.quantum.aer`.
"""

from __future__ import annotations

import datetime
import functools
import inspect
import os
import re
import time
import warnings
from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Any

__all__ = [
    "FAST_PATH_ENV", "FAST_PATH_TESTED", "AER_BYTES_PER_INSTRUCTION", "ASSEMBLED_CACHE_BYTES", "SizedLRU",
    "fast_path_enabled_by_env", "fast_path_problem", "simulator_class",
]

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

# --- what the simulator keeps (estimates, measured with qiskit 2.6 / qiskit-aer 0.18) --------
AER_BYTES_PER_INSTRUCTION = 800  # an assembled AerCircuit of u/cx gates (~740 B measured)
ASSEMBLED_CACHE_BYTES = 48 * 2**20  # the simulator's assembled circuits: ~60k instructions


# --- the guard -------------------------------------------------------------------------------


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
    """The simulator class an :class:`~qbrl.quantum.aer.AerExecutor` builds: the fast path when it
    is usable, else Aer's stock ``AerSimulator`` (same counts for the same seed, slower on small
    circuits).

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


# --- bounded caches --------------------------------------------------------------------------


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


def _assembled_size(entry) -> int:
    """Estimated bytes of an assembled-circuit entry ``(circuit, AerCircuit, idx_map)``."""
    return 512 + AER_BYTES_PER_INSTRUCTION * len(entry[0].data)


def _slots_size(entry) -> int:
    """Estimated bytes of a Parameter-positions entry ``(circuit, [(position, parameter)])``."""
    return 256 + 128 * len(entry[1])


# --- the fast path ---------------------------------------------------------------------------


class _AssemblingSteps:
    """The methods :func:`_assembling_simulator_class` adds to ``AerSimulator`` (a mixin placed
    before it, so ``super()`` is Aer's own). The overrides follow ``AerBackend._execute_circuits_job``
    and ``_convert_circuit_binds`` of the series in :data:`FAST_PATH_TESTED` (read from qiskit-aer
    0.18.2 and 0.18.4, where they are the same) step by step; the ``_qbrl_*`` methods are those
    steps, and jobs they do not cover go to ``super()``."""

    def __init__(self, *args, cache_bytes: int = ASSEMBLED_CACHE_BYTES, **kwargs):
        super().__init__(*args, **kwargs)
        # id(circuit) -> (circuit, AerCircuit, idx_map); the circuit is held so its id stays its own
        self._qbrl_assembled = SizedLRU(cache_bytes, _assembled_size)
        # id(circuit) -> (circuit, [(position, Parameter or expression)])
        self._qbrl_params = SizedLRU(max(cache_bytes // 16, 1 << 20), _slots_size)

    def _convert_circuit_binds(self, circuit, binds, idx_map):
        # Aer walks every instruction of every circuit in every job to find the Parameters;
        # the positions are fixed per (cached) circuit, so find them once.
        slots = self._qbrl_parameter_slots(circuit, idx_map)
        out = []
        n_rows = len(next(iter(binds.values()))) if binds else 0
        for pos, prm in slots:
            if prm in binds:
                out.append([pos, binds[prm]])
            else:  # an expression of the belief Parameters: bound row by row, as Aer does
                rows = [{q: binds[q][i] for q in prm.parameters & binds.keys()} for i in range(n_rows)]
                out.append([pos, [float(prm.bind(r)) for r in rows]])
        return out

    def _qbrl_parameter_slots(self, circuit, idx_map):
        """``[(position, Parameter or expression)]`` of ``circuit``'s unbound parameters, from the
        cache or found (and cached) now."""
        entry = self._qbrl_params.get(id(circuit))
        if entry is None or entry[0] is not circuit:
            entry = (circuit, self._qbrl_find_slots(circuit, idx_map))
            self._qbrl_params.put(id(circuit), entry)
        return entry[1]

    @staticmethod
    def _qbrl_find_slots(circuit, idx_map):
        """Aer's walk in ``_convert_circuit_binds``: the global phase, then every parameter of
        every parameterised instruction, at Aer's positions; the unbound expressions kept."""
        from qiskit.circuit import ParameterExpression
        from qiskit_aer.backends.aerbackend import AerConfig

        slots = [((AerConfig.GLOBAL_PHASE_POS, -1), circuit.global_phase)]
        for index, instruction in enumerate(circuit.data):
            if instruction.operation.is_parameterized():
                for bind_pos, param in enumerate(instruction.operation.params):
                    slots.append(((idx_map[index] if idx_map else index, bind_pos), param))
        return [(pos, prm) for pos, prm in slots if isinstance(prm, ParameterExpression) and prm.parameters]

    def _execute_circuits_job(self, circuits, parameter_binds, run_options, job_id="", format_result=True):
        if self._qbrl_needs_stock_job(circuits, run_options):
            return super()._execute_circuits_job(circuits, parameter_binds, run_options, job_id, format_result)
        start = time.time()
        aer_circuits, idx_maps = self._qbrl_assemble(circuits, run_options)
        if parameter_binds:
            run_options["parameterizations"] = self._convert_binds(circuits, parameter_binds, idx_maps)
        elif any(c.parameters for c in circuits):  # unbound: Aer's own path raises its error
            return super()._execute_circuits_job(circuits, parameter_binds, run_options, job_id, format_result)
        output = self._qbrl_simulate(circuits, aer_circuits, run_options)
        self._qbrl_fill_output(output, circuits, job_id)
        output["time_taken"] = time.time() - start
        return self._format_results(output) if format_result else output

    def _qbrl_needs_stock_job(self, circuits, run_options) -> bool:
        """Whether the job takes Aer's own path: a noise model, a target, or one circuit twice."""
        return (getattr(self.options, "noise_model", None) is not None or run_options.get("noise_model") is not None
                or self._target is not None or len({id(c) for c in circuits}) != len(circuits))

    def _qbrl_assemble(self, circuits, run_options):
        """Aer's compile and ``assemble_circuits`` steps, once per circuit: ``(AerCircuits, idx_maps)``."""
        from qiskit_aer.backends.aer_compiler import assemble_circuits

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
        return aer_circuits, idx_maps

    def _qbrl_simulate(self, circuits, aer_circuits, run_options) -> dict:
        """Aer's steps from numbering the circuits to the validated output (no noise model)."""
        from qiskit_aer.backends.aer_compiler import generate_aer_config

        for i, ac in enumerate(aer_circuits):
            ac.circ_id = i
        config = generate_aer_config(circuits, self.options, **run_options)
        output = self._execute_circuits(aer_circuits, None, config)
        if not isinstance(output, dict):
            raise RuntimeError("Aer simulation terminated without returning valid output")
        return output

    def _qbrl_fill_output(self, output: dict, circuits, job_id) -> None:
        """Aer's result formatting: the job's fields and each circuit's metadata in its header."""
        metadata = {i: c.metadata for i, c in enumerate(circuits)}
        output["job_id"] = job_id
        output["date"] = datetime.datetime.now().isoformat()
        output["backend_name"] = self.name
        output["backend_version"] = self.configuration().backend_version
        for result in output["results"]:
            if "header" in result:
                result["header"]["metadata"] = metadata[result.pop("circ_id")]


@functools.cache
def _assembling_simulator_class():
    """``AerSimulator`` that converts each circuit to Aer's form once, not in every job.

    Aer's ``run`` re-assembles every circuit (QuantumCircuit -> AerCircuit) in every job, which
    costs about 2 ms per small circuit, more than simulating it. Our circuits are immutable and
    cached (:class:`qbrl.compile.CompileCache`), so the assembled form is kept per circuit object
    (in a :class:`SizedLRU` of ``cache_bytes``, default :data:`ASSEMBLED_CACHE_BYTES`) and only
    the parameter sets and the seed change between jobs. Jobs with a noise model, or anything
    unusual, take Aer's own path. This copies the steps of Aer's private ``_execute_circuits_job``
    (qiskit-aer 0.17-0.18, :data:`FAST_PATH_TESTED`; :class:`_AssemblingSteps`);
    :func:`simulator_class` uses it only where :func:`fast_path_problem` finds nothing, and
    tests/test_aer_fastpath.py checks that its counts equal the stock simulator's bit for bit.
    """
    from qiskit_aer import AerSimulator

    class AssemblingAerSimulator(_AssemblingSteps, AerSimulator):
        pass

    return AssemblingAerSimulator
