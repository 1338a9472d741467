"""Transpile-and-inspect: resource reports of belief-update circuits and the ``circuits/`` folder.

:func:`inspect_query` compiles one belief update (problem, action, observation) at the problem's
initial belief and returns the report that ``qbrl inspect --json`` prints; :func:`write_circuits`
regenerates the committed folder (OpenQASM 3 of B·G^1 for every (action, observation) of the
bundled problems plus ``manifest.json``). The command line lives in :mod:`qbrl.commands.inspect`.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any

import qiskit
from qiskit import QuantumCircuit, qasm3

from ..io import write_text
from ..model import DynamicDecisionNetwork
from ..problems import load
from .targets import DEFAULT_BASIS, CompileTarget, as_target, check_opt, generic_backend
from .template import BeliefUpdateTemplate, belief_update_template

__all__ = [
    "COMPONENTS",
    "PAPER_ANCHOR",
    "inspect_query",
    "format_report",
    "resolve_target",
    "bound_circuit",
    "circuit_qasm",
    "manifest_entry",
    "write_circuits",
    "MANIFEST",
    "WRITE_PROBLEMS",
]

COMPONENTS = ("B", "S_e", "S_0", "G", "BG^k")
MANIFEST = "manifest.json"
WRITE_PROBLEMS = ("tiger", "robot", "gridworld")
# The paper's published code, tiger belief update (listen, uniform belief), basis cx,rz,sx,x,
# optimisation level 1 (shared/reference/ANCHORS.md).
PAPER_ANCHOR = {
    "qubits": 7,
    "B": {"size": 3037, "cx": 1010},
    "G": {"size": 6373, "cx": 2140, "depth": 4887},
}


def resolve_target(basis: str | None = None, target: str | None = None, *, num_qubits: int = 2) -> Any:
    """A compile target from CLI text: ``basis="cx,rz,sx,x"`` or ``target`` = ``generic-line``,
    ``generic-heavyhex`` or the name of a fake IBM backend (needs ``qiskit-ibm-runtime``)."""
    if basis is not None and target is not None:
        raise ValueError("give --basis or --target, not both")
    if target is None:
        return None if basis is None else [g for g in (s.strip() for s in basis.split(",")) if g]
    if target in ("generic-line", "generic-heavyhex"):
        backend = generic_backend(target.split("-")[1], num_qubits)
        return CompileTarget(as_target(backend).basis, backend, f"{target} ({backend.num_qubits} qubits)")
    return _fake_backend(target)


def _fake_backend(target: str) -> Any:
    """The fake IBM backend named ``target`` (case, dashes and a ``Fake`` prefix ignored)."""
    try:
        from qiskit_ibm_runtime import fake_provider
    except ImportError:
        raise ValueError(
            f"target {target!r}: fake IBM backends need qiskit-ibm-runtime, which is not installed "
            "(pip install qiskit-ibm-runtime); built-in targets: generic-line, generic-heavyhex"
        ) from None
    want = re.sub(r"[^a-z0-9]", "", target.lower())
    for name in dir(fake_provider):
        if name.startswith("Fake") and re.sub(r"[^a-z0-9]", "", name.lower()) in (want, "fake" + want):
            backend = getattr(fake_provider, name)()
            if hasattr(backend, "target"):
                return backend
    raise ValueError(f"unknown target {target!r}: use generic-line, generic-heavyhex or a fake backend such "
                     "as FakeSherbrooke")


def _template(problem: Any, action: Any, observation: Any) -> tuple[DynamicDecisionNetwork, BeliefUpdateTemplate]:
    ddn = problem if isinstance(problem, DynamicDecisionNetwork) else load(problem)
    return ddn, belief_update_template(ddn, action, observation)


def inspect_query(problem: Any, action: Any, observation: Any, *, k: int = 1, target: Any = None,
                  opt: int = 1) -> dict[str, Any]:
    """Resources of B, S_e, S_0, G and B·G^k for one belief update at the initial belief.

    Returns a JSON-able dict keyed by the component names (each with ``size``, ``cx``,
    ``depth``, ``two_qubit_depth``, ``qubits``, ``ops``) plus ``problem``, ``action``,
    ``observation``, ``k``, ``target``, ``opt``, ``num_qubits``, ``layout`` and ``p_evidence``.
    """
    ddn, tpl = _template(problem, action, observation)
    opt = check_opt(opt)
    tgt = as_target(target)
    out: dict[str, Any] = {
        "problem": ddn.name,
        "action": ddn.action_labels[tpl.action],
        "observation": ddn.observation_labels[tpl.observation],
        "k": int(k),
        "target": tgt.label,
        "opt": opt,
        "num_qubits": tpl.layout.num_qubits,
        "layout": {v: list(tpl.layout.qubits(v)) for v in tpl.layout.variables},
        "ancilla": tpl.layout.ancilla,
        "p_evidence": tpl.p_evidence(ddn.initial_belief()),
    }
    for c in COMPONENTS:
        r = tpl.resources(c, k=k, target=tgt, opt=opt) if c == "BG^k" else tpl.resources(c, target=tgt, opt=opt)
        out[c] = r.as_dict()
    return out


def format_report(rep: dict[str, Any]) -> str:
    """The human-readable table of an :func:`inspect_query` report."""
    lay = ", ".join(f"{v}: {q}" for v, q in rep["layout"].items())
    anc = f", ancilla: {rep['ancilla']}" if rep["ancilla"] is not None else ""
    lines = [
        f"{rep['problem']}: belief update, action {rep['action']!r}, observation {rep['observation']!r}, "
        f"k={rep['k']}, target {rep['target']}, optimisation level {rep['opt']}",
        f"qubits {rep['num_qubits']} ({lay}{anc}); P(e) = {rep['p_evidence']:.6g} at the initial belief",
        f"{'component':<10}{'qubits':>7}{'size':>8}{'cx':>7}{'depth':>8}{'2q-depth':>10}  ops",
    ]
    for c in COMPONENTS:
        r = rep[c]
        name = c.replace("^k", f"^{rep['k']}")
        ops = " ".join(f"{g}:{n}" for g, n in r["ops"].items())
        lines.append(f"{name:<10}{r['qubits']:>7}{r['size']:>8}{r['cx']:>7}{r['depth']:>8}"
                     f"{r['two_qubit_depth']:>10}  {ops}")
    return "\n".join(lines)


def bound_circuit(tpl: BeliefUpdateTemplate, *, k: int = 1, target: Any = None, opt: int = 1,
                  belief: Any = None) -> QuantumCircuit:
    """The compiled, measured B·G^k with ``belief`` (default: the initial belief) bound in."""
    b = tpl.ddn.initial_belief() if belief is None else belief
    return tpl.bind(tpl.amplified(k, target=target, opt=opt), b)


def circuit_qasm(tpl: BeliefUpdateTemplate, *, k: int = 1, target: Any = None, opt: int = 1,
                 belief: Any = None) -> str:
    """OpenQASM 3 of :func:`bound_circuit` (already in basis gates, so no UCRY reaches the exporter)."""
    return qasm3.dumps(bound_circuit(tpl, k=k, target=target, opt=opt, belief=belief))


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9-]+", "-", text).strip("-") or "x"


def manifest_entry(ddn: DynamicDecisionNetwork, action: int, observation: int, *, file: str, k: int = 1
                   ) -> dict[str, Any]:
    """One ``circuits/manifest.json`` entry (basis cx, rz, sx, x; optimisation level 1)."""
    tpl = belief_update_template(ddn, action, observation)
    rep = inspect_query(ddn, action, observation, k=k)
    ev_bits = tpl.evidence_bits
    entry = {
        "file": file,
        "problem": ddn.name,
        "action": rep["action"],
        "action_index": tpl.action,
        "observation": rep["observation"],
        "observation_index": tpl.observation,
        "k": k,
        "p_evidence": rep["p_evidence"],
        "evidence_qubits": list(tpl.evidence_qubits),
        "evidence_value": "".join(str(b) for b in reversed(ev_bits)),
        "query_qubits": {v: list(tpl.layout.qubits(v)) for v in tpl.query},
        "meas_register": list(tpl.measured_variables),
        "layout": rep["layout"],
        "ancilla": rep["ancilla"],
        "num_qubits": rep["num_qubits"],
        "basis": list(DEFAULT_BASIS),
        "opt": 1,
        "qiskit": qiskit.__version__,
        "resources": {c: rep[c] for c in COMPONENTS},
    }
    if ddn.name == "tiger" and rep["action"] == "listen":
        ours = rep["G"]
        entry["paper_anchor"] = {
            **PAPER_ANCHOR,
            "G_size_ratio": round(PAPER_ANCHOR["G"]["size"] / ours["size"], 1),
            "G_cx_ratio": round(PAPER_ANCHOR["G"]["cx"] / max(ours["cx"], 1), 1),
            "B_size_ratio": round(PAPER_ANCHOR["B"]["size"] / rep["B"]["size"], 1),
        }
    return entry


def write_circuits(directory: str | os.PathLike, *, problems: tuple[str, ...] = WRITE_PROBLEMS, k: int = 1
                   ) -> list[dict[str, Any]]:
    """Regenerate ``directory``: one ``.qasm`` per (problem, action, observation) and ``manifest.json``.

    Stale ``.qasm`` files of earlier runs are removed. Returns the manifest entries.
    """
    root = Path(directory)
    root.mkdir(parents=True, exist_ok=True)
    for old in root.glob("*.qasm"):
        old.unlink()
    entries = []
    for name in problems:
        ddn = load(name)
        for a in range(ddn.n_actions):
            for o in range(ddn.n_observations):
                file = f"{_slug(ddn.name)}_{_slug(ddn.action_labels[a])}_{_slug(ddn.observation_labels[o])}.qasm"
                tpl = belief_update_template(ddn, a, o)
                write_text(root / file, circuit_qasm(tpl, k=k))
                entries.append(manifest_entry(ddn, a, o, file=file, k=k))
    write_text(root / MANIFEST, json.dumps(entries, indent=1) + "\n")
    return entries
