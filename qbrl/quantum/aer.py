"""The ``"aer"`` executor: Qiskit Aer's ``AerSimulator`` run directly, one call per round.

See :mod:`qbrl.quantum.backends` for the executor protocol and what a round is; this module holds
what is Aer-specific: the circuits of a round with the beliefs as parameter sets (Aer's runtime
parameter binding), outcomes read as counts, and a simulator that prepares each cached circuit
once (assembly and Parameter positions) instead of in every job.
"""

from __future__ import annotations

import functools
import time
from typing import Any

import numpy as np

from ..compile import CompileCache
from ..guards import check_statevector_memory
from ..rng import seed_int
from .backends import AER_BASIS, SMALL_QUBITS, CircuitExecutor, JobInfo, decode_into

__all__ = ["AerExecutor"]


@functools.cache
def _assembling_simulator_class():
    """``AerSimulator`` that converts each circuit to Aer's form once, not in every job.

    Aer's ``run`` re-assembles every circuit (QuantumCircuit -> AerCircuit) in every job, which
    costs about 2 ms per small circuit, more than simulating it. Our circuits are immutable and
    cached (:class:`qbrl.compile.CompileCache`), so the assembled form is kept per circuit object
    and only the parameter sets and the seed change between jobs. Jobs with a noise model, or
    anything unusual, take Aer's own path. This relies on Aer's ``_execute_circuits_job`` steps
    (qiskit-aer 0.15-0.18); the Aer tests compare the samples with exact inference.
    """
    import datetime

    from qiskit.circuit import ParameterExpression
    from qiskit_aer import AerSimulator
    from qiskit_aer.backends.aer_compiler import assemble_circuits, generate_aer_config
    from qiskit_aer.backends.aerbackend import AerConfig

    class AssemblingAerSimulator(AerSimulator):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self._qbrl_assembled: dict[int, tuple] = {}
            self._qbrl_params: dict[int, tuple] = {}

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
                entry = self._qbrl_params[id(circuit)] = (circuit, slots)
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
                    entry = self._qbrl_assembled[id(c)] = (c, ac, im)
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
    """Qiskit Aer's ``AerSimulator`` run directly; see the module docstring."""

    label = "aer"

    def __init__(self, *, threads: int | None = None, target: Any = None, opt: int = 1,
                 cache: CompileCache | None = None, memory_limit: Any = None, **options: Any) -> None:
        super().__init__(target=list(AER_BASIS) if target is None else target, opt=opt, cache=cache,
                         memory_limit=memory_limit)
        self.threads = threads
        # fusion merges gates for wide circuits; on the small ones it costs more than it saves
        self._options = dict(options)
        self.simulator = _assembling_simulator_class()(**options)

    def run(self, groups, gen):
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
