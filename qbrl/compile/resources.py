"""Resource accounting: gate counts of compiled circuits, as records that add up.

A :class:`Resources` counts one transpiled circuit: ``ops`` (gate name -> count, measurements
included, barriers excluded), ``size`` (their total), ``cx`` (two-qubit gates, whatever their
name), ``depth``, ``two_qubit_depth`` (depth counting only two-qubit gates) and ``qubits`` (qubits
touched by at least one operation). ``a + b`` is the cost of running ``a`` then ``b``: counts and
depths add, qubits is the larger. ``n * r`` is ``r`` run ``n`` times, so a planner can total
the gates of all the shots of a decision.

>>> r = Resources(ops={"cx": 2, "rz": 3}, size=5, cx=2, depth=4, two_qubit_depth=2, qubits=2)
>>> (r + 3 * r).cx, (r + r).depth, dict((2 * r).ops)
(8, 8, {'cx': 4, 'rz': 6})
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass, field
from itertools import chain, compress
from types import MappingProxyType
from typing import Any

import numpy as np
from qiskit import QuantumCircuit

from .gates import GateList
from .targets import transpile_to

__all__ = ["Resources", "Profile", "PowerSeries", "count", "resources", "powers_depths", "power_resources"]

_FIELDS = ("size", "cx", "depth", "two_qubit_depth", "qubits")


def _is_count(n: Any) -> bool:
    """A non-negative integer (an int-valued number; not a bool)."""
    return not isinstance(n, bool) and int(n) == n and n >= 0


@dataclass(frozen=True)
class Resources:
    """Gate counts of a circuit (see module docstring); frozen, validated, additive."""

    ops: Mapping[str, int] = field(default_factory=dict)
    size: int = 0
    cx: int = 0
    depth: int = 0
    two_qubit_depth: int = 0
    qubits: int = 0

    def __post_init__(self) -> None:
        ops = {}
        for name, n in dict(self.ops).items():
            if not _is_count(n):
                raise ValueError(f"Resources: count of {name!r} must be a non-negative integer, got {n!r}")
            if n:
                ops[str(name)] = int(n)
        object.__setattr__(self, "ops", MappingProxyType(dict(sorted(ops.items()))))
        for f in _FIELDS:
            v = getattr(self, f)
            if not _is_count(v):
                raise ValueError(f"Resources: {f} must be a non-negative integer, got {v!r}")
            object.__setattr__(self, f, int(v))
        if sum(ops.values()) != self.size:
            raise ValueError(f"Resources: size {self.size} differs from the sum of ops {sum(ops.values())}")
        if self.cx > self.size or self.two_qubit_depth > self.depth:
            raise ValueError("Resources: two-qubit counts exceed the totals")

    def __add__(self, other: Resources) -> Resources:
        if not isinstance(other, Resources):
            return NotImplemented
        ops = dict(self.ops)
        for k, v in other.ops.items():
            ops[k] = ops.get(k, 0) + v
        return Resources(ops, self.size + other.size, self.cx + other.cx, self.depth + other.depth,
                         self.two_qubit_depth + other.two_qubit_depth, max(self.qubits, other.qubits))

    def __radd__(self, other: Any) -> Resources:
        if isinstance(other, int) and other == 0:  # so that sum([...]) works
            return self
        return NotImplemented

    def __mul__(self, n: int) -> Resources:
        if isinstance(n, bool) or not isinstance(n, int):
            return NotImplemented
        if n < 0:
            raise ValueError(f"Resources can be scaled by a non-negative integer only, got {n}")
        if n == 0:
            return Resources()
        return Resources({k: v * n for k, v in self.ops.items()}, self.size * n, self.cx * n,
                         self.depth * n, self.two_qubit_depth * n, self.qubits)

    __rmul__ = __mul__

    def __hash__(self) -> int:
        return hash((tuple(self.ops.items()),) + tuple(getattr(self, f) for f in _FIELDS))

    def as_dict(self) -> dict[str, Any]:
        """Plain JSON-able dict: ``size, cx, depth, two_qubit_depth, qubits, ops``."""
        out: dict[str, Any] = {f: getattr(self, f) for f in _FIELDS}
        out["ops"] = dict(self.ops)
        return out

    @classmethod
    def weighted_sum(cls, terms) -> Resources:
        """Σ n_i · r_i over ``(n_i, r_i)`` pairs in one pass (the same value as chaining ``+``)."""
        ops: dict[str, int] = {}
        size = cx = depth = depth2 = qubits = 0
        for n, r in terms:
            n = int(n)
            if n <= 0:
                continue
            for k, v in r.ops.items():
                ops[k] = ops.get(k, 0) + n * v
            size += n * r.size
            cx += n * r.cx
            depth += n * r.depth
            depth2 += n * r.two_qubit_depth
            qubits = max(qubits, r.qubits)
        return cls(ops, size, cx, depth, depth2, qubits)

    @classmethod
    def zero(cls) -> Resources:
        """The empty record (the neutral element of ``+``)."""
        return cls()

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Resources:
        return cls(dict(d["ops"]), *(d[f] for f in _FIELDS))


def _is_op(inst: Any) -> bool:
    return not getattr(inst.operation, "_directive", False)


_NEG = -np.inf


@dataclass(frozen=True, eq=False)
class Profile:
    """Exact, composable cost profile of a circuit over its wires (qubits, then clbits).

    ``counts`` are the additive fields (``ops``, ``size``, ``cx``); ``touched`` the qubits used;
    ``depth`` and ``two_qubit_depth`` are max-plus matrices ``D[i, j]`` = the largest number of
    (counted) operations on a path from wire ``i``'s input to wire ``j``'s output (``-inf``: no
    path; ``0`` on the diagonal of an idle wire). Qiskit's ``QuantumCircuit.depth`` is the
    max-plus recursion "every operation sets its wires to max(their levels) + weight", which is
    linear in the max-plus semiring; so the profile of ``a`` then ``b`` is the max-plus product
    of theirs, and the depth of a circuit is the largest entry of its matrix. This lets the
    planner know the exact depth of ``B·G^k`` for every ``k`` from the pieces' profiles alone.
    """

    ops: Mapping[str, int]
    cx: int
    touched: frozenset
    depth: np.ndarray
    two_qubit_depth: np.ndarray

    @property
    def wires(self) -> int:
        return int(self.depth.shape[0])

    @classmethod
    def of(cls, circuit: QuantumCircuit) -> Profile:
        """Profile of ``circuit`` as it is (no transpilation)."""
        return cls.of_gates(GateList.of(circuit))

    @classmethod
    def of_gates(cls, gates: GateList) -> Profile:
        """Profile of the circuit whose instructions are ``gates`` (see :class:`GateList`)."""
        ops = Counter(compress(gates.names, gates.counted))
        used = set(chain.from_iterable(compress(gates.wires, gates.counted)))
        touched = frozenset(q for q in used if q < gates.num_qubits)  # wires past the qubits are clbits
        cx = Counter(compress(gates.qubit_counts, gates.counted))[2]  # two-qubit operations
        d, d2 = _depth_matrices(gates)
        return cls(MappingProxyType(dict(sorted(ops.items()))), cx, touched, d, d2)

    def padded(self, wires: int) -> Profile:
        """The same circuit on ``wires`` wires (the extra ones idle), e.g. before measurement."""
        if wires < self.wires:
            raise ValueError(f"cannot pad a profile of {self.wires} wires to {wires}")
        if wires == self.wires:
            return self

        def pad(m):
            out = np.full((wires, wires), _NEG)
            np.fill_diagonal(out, 0.0)
            out[: self.wires, : self.wires] = m
            return out

        return Profile(self.ops, self.cx, self.touched, pad(self.depth), pad(self.two_qubit_depth))

    def then(self, other: Profile) -> Profile:
        """Profile of this circuit followed by ``other`` on the same wires."""
        if other.wires != self.wires:
            raise ValueError(f"profiles over {self.wires} and {other.wires} wires do not compose")
        ops = dict(self.ops)
        for k, v in other.ops.items():
            ops[k] = ops.get(k, 0) + v
        return Profile(MappingProxyType(dict(sorted(ops.items()))), self.cx + other.cx,
                       self.touched | other.touched, _maxplus(self.depth, other.depth),
                       _maxplus(self.two_qubit_depth, other.two_qubit_depth))

    def resources(self) -> Resources:
        """The :class:`Resources` of the circuit this profile describes."""
        return Resources(self.ops, sum(self.ops.values()), self.cx, _top(self.depth),
                         _top(self.two_qubit_depth), len(self.touched))


def _depth_matrices(gates: GateList) -> tuple[np.ndarray, np.ndarray]:
    """The max-plus matrices ``(depth, two_qubit_depth)`` of :class:`Profile` for ``gates``.

    ``level[j]`` holds, for every source wire ``i``, the largest count of operations on a path
    from ``i``'s input to wire ``j`` so far (depth in the first half, two-qubit depth in the
    second); an operation on several wires sets theirs to the largest of them plus its weight.
    Runs of 1-wire operations are only counted (``pend``) and folded in at the wire's next
    multi-wire operation, so the numpy work is per multi-wire operation.
    """
    w = gates.num_wires
    level = np.full((w, 2 * w), _NEG)
    diag = np.arange(w)
    level[diag, diag] = level[diag, w + diag] = 0.0
    weight = {(c, t): np.concatenate([np.full(w, float(c)), np.full(w, float(t))])
              for c in (False, True) for t in (False, True)}
    pend = [0] * w  # counted 1-wire operations not yet folded into level (runs of 1q gates)
    for wires, counted, nq in zip(gates.wires, gates.counted, gates.qubit_counts):
        if len(wires) == 1:
            pend[wires[0]] += counted
            continue
        for j in wires:
            if pend[j]:
                level[j, :w] += pend[j]
                pend[j] = 0
        step = weight[counted, counted and nq == 2]
        if len(wires) == 2:  # most multi-wire operations: a two-qubit gate or a measurement
            a, b = wires
            row = np.maximum(level[a], level[b])
            row += step
            level[a] = level[b] = row
        else:
            rows = list(wires)
            level[rows] = level[rows].max(axis=0) + step
    for j in range(w):
        if pend[j]:
            level[j, :w] += pend[j]
    return level[:, :w].T.copy(), level[:, w:].T.copy()


def _maxplus(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Max-plus matrix product ``C[i, j] = max_k a[i, k] + b[k, j]``."""
    return np.max(a[:, :, None] + b[None, :, :], axis=1)


def _top(m: np.ndarray) -> int:
    return max(0, int(np.max(m)))


class PowerSeries:
    """Costs of ``start · step^k · end`` for every ``k`` from the three profiles (over the same
    wires), exact: counts by :func:`power_resources`; depths by row vectors
    ``u_k = 0 ⊗ D_start ⊗ D_step^k`` advanced one max-plus vector-matrix product per ``k`` and
    kept, so asking for a larger ``k`` continues where the last one stopped (no circuit is built).
    """

    def __init__(self, start: Profile, step: Profile, end: Profile) -> None:
        self.start, self.step, self.end = start, step, end
        self._u, self._u2 = start.depth.max(axis=0), start.two_qubit_depth.max(axis=0)
        self._depths: list[tuple[int, int]] = []

    def depths(self, k: int) -> tuple[int, int]:
        """``(depth, two_qubit_depth)`` of ``start · step^k · end``."""
        while len(self._depths) <= k:
            if self._depths:
                self._u = np.max(self._u[:, None] + self.step.depth, axis=0)
                self._u2 = np.max(self._u2[:, None] + self.step.two_qubit_depth, axis=0)
            e = np.max(self._u[:, None] + self.end.depth, axis=0)
            e2 = np.max(self._u2[:, None] + self.end.two_qubit_depth, axis=0)
            self._depths.append((max(0, int(e.max())), max(0, int(e2.max()))))
        return self._depths[k]

    def resources(self, k: int) -> Resources:
        """:class:`Resources` of ``start · step^k · end``."""
        return power_resources(self.start, self.step, self.end, k, self.depths(k))


def powers_depths(start: Profile, step: Profile, end: Profile, k_max: int) -> list[tuple[int, int]]:
    """``(depth, two_qubit_depth)`` of ``start · step^k · end`` for ``k = 0 .. k_max`` (exact;
    O(k_max · wires²), see :class:`PowerSeries`)."""
    series = PowerSeries(start, step, end)
    return [series.depths(k) for k in range(k_max + 1)]


def power_resources(start: Profile, step: Profile, end: Profile, k: int, depths: tuple[int, int]) -> Resources:
    """:class:`Resources` of ``start · step^k · end`` (profiles over the same wires) whose
    ``(depth, two_qubit_depth)`` are ``depths`` (from :class:`PowerSeries`): the counts add, the
    step's ``k`` times; the step's qubits count only when it runs (``k > 0``)."""
    ops = dict(start.ops)
    for name, v in step.ops.items():
        ops[name] = ops.get(name, 0) + k * v
    for name, v in end.ops.items():
        ops[name] = ops.get(name, 0) + v
    touched = start.touched | end.touched | (step.touched if k else frozenset())
    depth, depth2 = depths
    return Resources(ops, sum(ops.values()), start.cx + k * step.cx + end.cx, depth, depth2, len(touched))


def count(circuit: QuantumCircuit) -> Resources:
    """Count ``circuit`` as it is (no transpilation); depth as ``QuantumCircuit.depth`` counts it."""
    return Profile.of(circuit).resources()


def resources(circuit: QuantumCircuit, *, target: Any = None, opt: int = 1) -> Resources:
    """Transpile ``circuit`` for ``target`` (default basis cx, rz, sx, x) at level ``opt`` and count it."""
    return count(transpile_to(circuit, target, opt))
