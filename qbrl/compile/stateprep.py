"""State preparation B: Σ_x sqrt(P(x)) |x> over the pruned, action-sliced network (paper §2.4, app. A).

- **Pruning**: only the query, the evidence and their ancestors get qubits; barren variables
  (e.g. R_{t+1} in a belief update) are dropped, which leaves the joint of the kept variables
  unchanged. The action is sliced out of the CPTs classically (no action qubits).
- **Belief** (the slice-t states, roots): a cascade over the belief qubits ``q_0 .. q_{m-1}``;
  qubit ``q_j`` is rotated by a uniformly controlled RY whose controls are ``q_0 .. q_{j-1}``, with
  angle ``φ_c = 2 atan(sqrt(P(q_j=1 | prefix c) / P(q_j=0 | prefix c)))`` for each prefix ``c``
  (the paper's eq. for θ, applied bit by bit). The angles are circuit **Parameters** (one vector
  ``belief``), so one compiled template serves every belief. Qiskit's ``UCRYGate`` takes no
  Parameters, so the cascade is built from RY + CX in the Gray-code (Möttönen) pattern; as the
  target starts in |0>, its closing CX is dropped (2^j - 1 CX instead of 2^j) and the angles are
  adjusted for it. :func:`belief_parameter_values` maps a belief to the Parameter values.
- **Every other kept variable** ``X`` (topological order), for each bit ``j`` (LSB first): one
  ``UCRYGate`` on ``X``'s qubit ``j`` controlled by the parents' qubits and ``X``'s bits
  ``0..j-1``, with ``φ = 2 atan(sqrt(P(bit_j=1 | parents, lower bits) / P(bit_j=0 | ...)))``.
  Controls on which the angle does not depend are removed first, treating configurations of
  probability zero (invalid codes ≥ card, impossible lower-bit prefixes) as "don't care"; a
  remaining single angle is an RY (or X for π), a single control with angles (0, π) a CX.
  Each bit therefore costs at most 2^(number of controls) CX.

Codes ≥ card always get amplitude 0, because every angle that could reach one is computed from
a distribution that gives it probability 0.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from qiskit.circuit import ParameterVector, QuantumCircuit
from qiskit.circuit.library import UCRYGate

from ..guards import pruned_names
from ..model import DynamicDecisionNetwork
from .layout import Layout, width

__all__ = [
    "pruned_variables",
    "network_layout",
    "belief_states",
    "state_preparation",
    "belief_parameter_values",
    "belief_codes",
    "belief_vectors",
    "parameter_values",
    "belief_angles",
    "cpt_rotations",
    "n_belief_parameters",
]

ANGLE_TOL = 1e-12  # angles closer than this are treated as equal when removing controls


def pruned_variables(ddn: DynamicDecisionNetwork, targets: Sequence[str]) -> tuple[str, ...]:
    """``targets`` and their ancestors, actions excluded: slice-t states first (in
    ``ddn.states`` order), then the rest in topological order. This is also the qubit order."""
    for t in targets:
        if t not in ddn.variables:
            raise KeyError(f"unknown variable {t!r}; known: {list(ddn.variables)}")
    keep = set(pruned_names(ddn, targets))  # the one pruning rule (qbrl.guards)
    roots = tuple(s for s in ddn.states if s in keep)
    rest = tuple(n for n in ddn.topological_order if n in keep and n not in roots)
    return roots + rest


def network_layout(ddn: DynamicDecisionNetwork, targets: Sequence[str], *, ancilla: bool = False) -> Layout:
    """The :class:`Layout` of the pruned network for ``targets`` (see :func:`pruned_variables`)."""
    names = pruned_variables(ddn, targets)
    return Layout(names, [ddn.card(n) for n in names], ancilla=ancilla)


def belief_states(ddn: DynamicDecisionNetwork, layout: Layout) -> tuple[str, ...]:
    """The slice-t states that have qubits in ``layout`` (the belief block, from qubit 0)."""
    return tuple(s for s in ddn.states if s in layout.variables)


def n_belief_parameters(ddn: DynamicDecisionNetwork, layout: Layout) -> int:
    """Number of belief Parameters: ``2**m - 1`` for ``m`` belief qubits."""
    m = len(layout.qubits_of(belief_states(ddn, layout)))
    return (1 << m) - 1 if m else 0


# ---------------------------------------------------------------------- angle maths
def _bit_angles(rows: np.ndarray, valid: np.ndarray, j: int) -> tuple[np.ndarray, np.ndarray]:
    """Angles of bit ``j`` for each (parent config r, lower-bit prefix p).

    ``rows``: ``(NP, 2**w)`` distributions over the padded codes; ``valid``: ``(NP,)``.
    Returns ``(angles, care)`` flat over the control index ``c = r + NP * p``.
    """
    n_par, size = rows.shape
    m = rows.reshape(n_par, size >> (j + 1), 2, 1 << j).sum(axis=1)  # (NP, 2, 2**j)
    p0, p1 = m[:, 0, :], m[:, 1, :]
    theta = 2.0 * np.arctan2(np.sqrt(p1), np.sqrt(p0))
    care = valid[:, None] & (p0 + p1 > 0)
    return theta.T.reshape(-1), care.T.reshape(-1)


def belief_angles(vec: np.ndarray) -> list[np.ndarray]:
    """Per belief qubit ``j``, the angles ``φ_c`` for the ``2**j`` prefixes ``c`` of a
    probability vector ``vec`` over ``2**m`` basis states (Qiskit index order)."""
    vec = np.asarray(vec, dtype=float).reshape(1, -1)
    m = int(vec.shape[1]).bit_length() - 1
    return [_bit_angles(vec, np.ones(1, dtype=bool), j)[0] for j in range(m)]


def _gray(i: int) -> int:
    return i ^ (i >> 1)


def _fresh_multiplexor_matrix(k: int) -> np.ndarray:
    """``Mᵀ / 2**k`` with ``M[c, i] = (-1)**popcount(c & gray(i))``: Gray-code angles from φ."""
    n = 1 << k
    c = np.arange(n)[:, None]
    g = np.array([_gray(i) for i in range(n)])[None, :]
    bits = np.bitwise_and(c, g)
    parity = np.zeros_like(bits)
    for b in range(k):
        parity ^= (bits >> b) & 1
    m = 1.0 - 2.0 * parity
    return m.T / n


def _fresh_angles(phi: np.ndarray) -> np.ndarray:
    """Gray-code RY angles α that make the CX-dropped multiplexor prepare RY(φ_c)|0> (see module)."""
    n = phi.size
    k = n.bit_length() - 1
    if k == 0:
        return phi.copy()
    top = (np.arange(n) >> (k - 1)) & 1  # the dropped CX is controlled by the last control
    theta = np.where(top == 1, np.pi - phi, phi)
    return _fresh_multiplexor_matrix(k) @ theta


def _append_fresh_multiplexor(qc: QuantumCircuit, alphas: Sequence[Any], controls: Sequence[int], target: int) -> None:
    """RY(α_0) CX RY(α_1) CX ... RY(α_{N-1}) on a target in |0>; CX controls follow the Gray code."""
    k = len(controls)
    n = 1 << k
    for i in range(n):
        qc.ry(alphas[i], target)
        if i < n - 1:
            flip = _gray(i) ^ _gray(i + 1)
            qc.cx(controls[flip.bit_length() - 1], target)


def belief_codes(ddn: DynamicDecisionNetwork, layout: Layout) -> tuple[tuple[int, ...], np.ndarray]:
    """``(drop, codes)``: slice-t state axes the layout prunes, and for every joint index of the
    kept states (C order) its basis code over the belief qubits (computed once per layout)."""
    kept = belief_states(ddn, layout)
    drop = tuple(i for i, s in enumerate(ddn.states) if s not in kept)
    shape = tuple(ddn.card(s) for s in kept)
    codes = np.zeros(int(np.prod(shape)) if shape else 1, dtype=np.int64)
    if shape:
        for s, idx in zip(kept, np.unravel_index(np.arange(codes.size), shape)):
            q = layout.qubits(s)
            codes += idx.astype(np.int64) << q[0]  # a variable's value in binary from its first qubit
    return drop, codes


def belief_vectors(ddn: DynamicDecisionNetwork, layout: Layout, beliefs: np.ndarray, *,
                   codes: tuple[tuple[int, ...], np.ndarray] | None = None) -> np.ndarray:
    """Beliefs ``(n, *state_shape)`` or ``(n, S)`` (validated) -> ``(n, 2**m)`` vectors over the
    belief basis states (the marginal of the kept states, placed by code). Vectorised."""
    drop, code = codes if codes is not None else belief_codes(ddn, layout)
    b = np.asarray(beliefs, dtype=float).reshape((-1,) + ddn.state_shape)
    if drop:
        b = b.sum(axis=tuple(d + 1 for d in drop))
    flat = b.reshape(b.shape[0], -1)
    m = len(layout.qubits_of(belief_states(ddn, layout)))
    out = np.zeros((flat.shape[0], 1 << m))
    out[:, code] = flat  # codes are distinct: one basis state per joint value
    return out


def _belief_vector(ddn: DynamicDecisionNetwork, layout: Layout, belief: Any) -> np.ndarray:
    """The belief marginal over the kept states as a vector over ``2**m`` belief basis states."""
    return belief_vectors(ddn, layout, ddn.validate_belief(belief)[None])[0]


def parameter_values(vectors: np.ndarray) -> np.ndarray:
    """``(n, 2**m)`` probability vectors -> ``(n, 2**m - 1)`` values of the ``belief``
    ParameterVector (Gray-code cascade angles), vectorised over the rows."""
    vec = np.asarray(vectors, dtype=float)
    n, size = vec.shape
    m = size.bit_length() - 1
    if m == 0:
        return np.zeros((n, 0))
    out = []
    for j in range(m):
        phi = _bit_angles(vec, np.ones(n, dtype=bool), j)[0].reshape(1 << j, n).T  # (n, 2**j)
        if j == 0:
            out.append(phi)
            continue
        top = (np.arange(1 << j) >> (j - 1)) & 1
        theta = np.where(top == 1, np.pi - phi, phi)
        out.append(theta @ _fresh_multiplexor_matrix(j).T)
    return np.concatenate(out, axis=1)


def belief_parameter_values(ddn: DynamicDecisionNetwork, layout: Layout, belief: Any) -> np.ndarray:
    """Values of the ``belief`` ParameterVector (in index order) that prepare ``belief``."""
    vec = _belief_vector(ddn, layout, belief)
    if vec.size == 1:
        return np.zeros(0)
    return parameter_values(vec[None])[0]


# ---------------------------------------------------------------------- CPT rotations
def _reduce_controls(angles: np.ndarray, care: np.ndarray, controls: list[int]) -> tuple[np.ndarray, list[int]]:
    """Drop controls the angle does not depend on (don't-care entries match anything)."""
    controls = list(controls)
    a = angles.reshape((2,) * len(controls))  # axis 0 = last control (most significant)
    c = care.reshape((2,) * len(controls))
    changed = True
    while changed and controls:
        changed = False
        for i in reversed(range(len(controls))):
            ax = len(controls) - 1 - i
            a0, a1 = np.take(a, 0, axis=ax), np.take(a, 1, axis=ax)
            c0, c1 = np.take(c, 0, axis=ax), np.take(c, 1, axis=ax)
            both = c0 & c1
            if np.all(np.abs(a0 - a1)[both] <= ANGLE_TOL):
                a, c = np.where(c0, a0, a1), c0 | c1
                del controls[i]
                changed = True
                break
    return np.where(c, a, 0.0).reshape(-1), controls


def cpt_rotations(ddn: DynamicDecisionNetwork, action: int, layout: Layout, var: str
                  ) -> list[tuple[int, list[int], np.ndarray, np.ndarray]]:
    """For each bit of ``var``: ``(target qubit, control qubits, angles, care)`` before reduction.

    Angle ``c`` applies when the controls (first = least significant) read ``c``.
    """
    parents, table = ddn.cpt_given_action(var, action)
    cards = [ddn.card(p) for p in parents]
    w = width(ddn.card(var))
    padded_shape = tuple(1 << width(c) for c in cards)
    tp = np.zeros(padded_shape + (1 << w,))
    tp[tuple(slice(0, c) for c in cards) + (slice(0, ddn.card(var)),)] = table
    vp = np.zeros(padded_shape, dtype=bool)
    vp[tuple(slice(0, c) for c in cards)] = True
    order = tuple(reversed(range(len(cards))))  # first parent least significant
    n_par = int(np.prod(padded_shape)) if cards else 1
    rows = tp.transpose(order + (len(cards),)).reshape(n_par, 1 << w)
    valid = vp.transpose(order).reshape(n_par)
    parent_qubits = list(layout.qubits_of(parents))
    own = layout.qubits(var)
    out = []
    for j in range(w):
        angles, care = _bit_angles(rows, valid, j)
        out.append((own[j], parent_qubits + list(own[:j]), angles, care))
    return out


def _append_rotation(qc: QuantumCircuit, target: int, controls: list[int], angles: np.ndarray,
                     care: np.ndarray) -> None:
    """One bit's uniformly controlled RY, simplified (see module docstring)."""
    angles, controls = _reduce_controls(angles, care, controls)
    if not controls:
        theta = float(angles[0])
        if abs(theta) <= ANGLE_TOL:
            return
        if abs(theta - np.pi) <= ANGLE_TOL:
            qc.x(target)  # equals RY(π) on the fresh |0> target
        else:
            qc.ry(theta, target)
        return
    if len(controls) == 1 and np.all((np.abs(angles) <= ANGLE_TOL) | (np.abs(angles - np.pi) <= ANGLE_TOL)):
        if abs(angles[0]) > ANGLE_TOL:  # (π, 0): target = NOT control
            qc.x(target)
        qc.cx(controls[0], target)
        return
    qc.append(UCRYGate([float(x) for x in angles]), [target] + controls)


def state_preparation(ddn: DynamicDecisionNetwork, action: Any, layout: Layout, *, belief: Any = None,
                      name: str = "B") -> QuantumCircuit:
    """B for the variables of ``layout`` under ``action``.

    ``belief=None`` gives the template: belief angles are the ``belief`` ParameterVector (bind
    with :func:`belief_parameter_values`). A belief array compiles it in with fixed ``UCRYGate``
    angles instead (same state; used to check the Parameter cascade).
    """
    a = ddn.action_index(action)
    qc = QuantumCircuit(layout.num_qubits, name=name)
    kept = belief_states(ddn, layout)
    bq = layout.qubits_of(kept)
    if bq:
        if belief is None:
            params = ParameterVector("belief", n_belief_parameters(ddn, layout))
            pos = 0
            for j, q in enumerate(bq):
                _append_fresh_multiplexor(qc, params[pos:pos + (1 << j)], list(bq[:j]), q)
                pos += 1 << j
        else:
            for j, phi in enumerate(belief_angles(_belief_vector(ddn, layout, belief))):
                qc.append(UCRYGate([float(x) for x in phi]), [bq[j]] + list(bq[:j]))
    for var in layout.variables:
        if var in kept:
            continue
        for target, controls, angles, care in cpt_rotations(ddn, a, layout, var):
            _append_rotation(qc, target, controls, angles, care)
    return qc
