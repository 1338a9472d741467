"""Fixed-point amplitude amplification (Yoder, Low & Chuang, PRL 113, 210501, 2014).

With the phase-generalised reflections (our circuits, :mod:`qbrl.compile.oracles`)

- ``S_e(b)``: multiply the evidence subspace by e^{ib} (b = π is the usual S_e = I − 2Π_e),
- ``S_0(a)``: multiply |0…0⟩ by e^{ia}             (a = π is the usual S_0 = I − 2|0⟩⟨0|),

and the iterate ``G(a, b) = −B S_0(a) B† S_e(b)`` (global phase π, as Qiskit's
``grover_operator``; G(π, π) is exactly our G), the paper's operators are
S_s(α) = 1 − (1 − e^{−iα})|s⟩⟨s| = B S_0(−α) B† and S_t(β) = 1 − (1 − e^{iβ})Π_e = S_e(β), so
its G(α, β) = −S_s(α) S_t(β) is our ``G(−α, β)``. The circuit of length L = 2l + 1 is

    B · G(α_1, β_1) · … · G(α_l, β_l)       (G(α_1, β_1) applied first, right after B)

with, for j = 1 … l (paper eq. (5)–(6); every formula here is checked numerically against the
2-D rotation algebra and a statevector in ``tests/test_fixed_point.py``)

    α_j = −β_{l−j+1} = 2 cot⁻¹( tan(2πj/L) · sqrt(1 − γ²) ),   γ⁻¹ = T_{1/L}(1/δ),

(T_n(x) = cosh(n cosh⁻¹ x) for x ≥ 1 the Chebyshev polynomial, any n; the branch of cot⁻¹ does
not matter: branches differ by π and phases by 2π). Its success probability at P(e) = p is

    P_L(p) = 1 − δ² T_L( T_{1/L}(1/δ) · sqrt(1 − p) )²,

≥ 1 − δ² for every p ≥ w = 1 − γ², and it never overshoots: no restarts, no knowledge of p.
Accepted shots are exact posterior samples (the evidence component of the state stays
proportional to Π_e B|0⟩, like B·G^k's).

Cost: the circuit applies B once and, per iterate, B† and B once: **L = 2l + 1 queries per shot**,
the package's count of a shot with l Grover iterations. The schedule records a fixed-point shot
in ``k_histogram`` at k = l (so ``queries``, ``grover_iterations`` and the histogram stay
consistent); :class:`FixedPoint` runs nothing else (except budget-clipped shots, below).

Choosing L and δ (:func:`fixed_point_length`): for a lower bound w and a wanted δ, L is the
smallest odd length with δ_L = 1/T_L(1/sqrt(1 − w)) ≤ δ (the exact form of the paper's
L ≥ log(2/δ)/sqrt(w)), and the phases use δ_L itself, so the guaranteed band is exactly [w, 1]
with success ≥ 1 − δ_L² ≥ 1 − δ². With ``delta=None`` L minimises the worst expected queries per
accepted sample over the band, max_{p ∈ [w,1]} L / P_L(p) = L / (1 − δ_L²)
(:func:`optimal_length`); for small w that is δ ≈ 0.62, L ≈ 1.1/sqrt(w), and about
1.71/sqrt(w) queries per accepted sample at p = w, 1.24 C*(w).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .schedules import Schedule

__all__ = [
    "chebyshev_t", "fixed_point_phases", "fixed_point_success", "length_delta", "fixed_point_length",
    "optimal_length", "FixedPointCircuit", "FixedPoint", "FixedPointState",
]


def chebyshev_t(n: float, x):
    """T_n(x) for real n: cos(n acos x) on [−1, 1], cosh(n acosh x) for x > 1 and, for odd or
    even integer n, (−1)^n T_n(−x) below −1 (vectorised over x)."""
    x = np.asarray(x, dtype=float)
    inside = np.abs(x) <= 1
    out = np.empty_like(x)
    out[inside] = np.cos(n * np.arccos(x[inside]))
    big = ~inside
    if np.any(big):
        if np.any(x[big] < -1) and float(n) != int(n):
            raise ValueError("T_n(x) for x < -1 needs an integer n")
        sign = np.where(x[big] < 0, (-1.0) ** int(n) if float(n) == int(n) else 1.0, 1.0)
        out[big] = sign * np.cosh(n * np.arccosh(np.abs(x[big])))
    return out if out.ndim else float(out)


def _check_length(L: int) -> int:
    if isinstance(L, bool) or int(L) != L or L < 1 or L % 2 == 0:
        raise ValueError(f"fixed-point length L must be an odd positive int, got {L!r}")
    return int(L)


def _check_delta(delta: float) -> float:
    if not 0 < delta < 1:
        raise ValueError(f"delta must be in (0, 1), got {delta!r}")
    return float(delta)


def _gamma(L: int, delta: float) -> float:
    """γ = 1 / T_{1/L}(1/δ)."""
    return 1.0 / math.cosh(math.acosh(1.0 / delta) / L)


def fixed_point_phases(L: int, delta: float) -> tuple[np.ndarray, np.ndarray]:
    """The paper's ``(α, β)``, each ``(l,)``, l = (L − 1)/2, in the paper's sign convention
    (module docstring): α_j = −β_{l−j+1} = 2 cot⁻¹(tan(2πj/L) sqrt(1 − γ²))."""
    L, delta = _check_length(L), _check_delta(delta)
    s = math.sqrt(max(0.0, 1.0 - _gamma(L, delta) ** 2))
    j = np.arange(1, (L - 1) // 2 + 1)
    alpha = 2.0 * np.arctan2(1.0, np.tan(2 * np.pi * j / L) * s)  # 2 cot⁻¹(x) = 2 atan2(1, x)
    return alpha, -alpha[::-1].copy()


def fixed_point_success(L: int, delta: float, p):
    """P_L(p) = 1 − δ² T_L(T_{1/L}(1/δ) sqrt(1 − p))² (vectorised over p in [0, 1])."""
    L, delta = _check_length(L), _check_delta(delta)
    p = np.clip(np.asarray(p, dtype=float), 0.0, 1.0)
    return 1.0 - delta ** 2 * chebyshev_t(L, np.sqrt(1.0 - p) / _gamma(L, delta)) ** 2


def length_delta(L: int, w: float) -> float:
    """δ_L = 1/T_L(1/sqrt(1 − w)): the least δ with which length L guarantees the band [w, 1]."""
    L = _check_length(L)
    if not 0 < w <= 1:
        raise ValueError(f"lower bound w must be in (0, 1], got {w!r}")
    if w >= 1:
        return 0.0
    return float(1.0 / math.cosh(L * math.acosh(1.0 / math.sqrt(1.0 - w))))


def fixed_point_length(w: float, delta: float) -> int:
    """The smallest odd L with δ_L ≤ δ: L ≥ cosh⁻¹(1/δ)/cosh⁻¹(1/sqrt(1 − w)) (≈ log(2/δ)/sqrt(w))."""
    delta = _check_delta(delta)
    if not 0 < w < 1:
        raise ValueError(f"lower bound w must be in (0, 1), got {w!r}")
    need = math.acosh(1.0 / delta) / math.acosh(1.0 / math.sqrt(1.0 - w))
    L = max(1, math.ceil(need - 1e-12))
    L += 1 - L % 2
    while length_delta(L, w) > delta:  # guard the rounding of the bound above
        L += 2
    return L


def optimal_length(w: float) -> int:
    """The odd L minimising the worst expected queries per accepted sample over P(e) ∈ [w, 1],
    L / (1 − δ_L²) (that worst case is attained at p = w, where T_L = 1)."""
    if not 0 < w < 1:
        raise ValueError(f"lower bound w must be in (0, 1), got {w!r}")
    top = fixed_point_length(w, 1e-3)  # well past the optimum (δ ≈ 0.62)
    Ls = np.arange(1, top + 1, 2)
    cost = [L / (1.0 - length_delta(int(L), w) ** 2) for L in Ls]
    return int(Ls[int(np.argmin(cost))])


@dataclass(frozen=True)
class FixedPointCircuit:
    """One fixed-point circuit: length ``L`` = 2l + 1 queries, parameter ``delta``.

    ``phases`` is what :meth:`qbrl.compile.BeliefUpdateTemplate.fixed_point` takes: per iterate
    (applied in order) the pair (phase of S_0, phase of S_e) = (−α_j, β_j) in our convention.
    """

    L: int
    delta: float
    phases: tuple[tuple[float, float], ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        _check_length(self.L)
        _check_delta(self.delta)
        alpha, beta = fixed_point_phases(self.L, self.delta)
        object.__setattr__(self, "phases", tuple((float(-a), float(b)) for a, b in zip(alpha, beta)))

    @property
    def iterations(self) -> int:
        """l = (L − 1)/2 generalised iterates; recorded as k = l."""
        return (self.L - 1) // 2

    @property
    def queries(self) -> int:
        """Applications of B or B† per shot: 1 + 2l = L."""
        return self.L

    @property
    def lower_bound(self) -> float:
        """w = 1 − γ²: the least P(e) with success ≥ 1 − δ²."""
        return 1.0 - _gamma(self.L, self.delta) ** 2

    def success(self, p):
        """P_L(p), the probability that a shot accepts at P(e) = p."""
        return fixed_point_success(self.L, self.delta, p)


@dataclass
class FixedPointState:
    """A fixed-point schedule keeps no per-slot state; ``p`` is the query's P(e) hint (or None)."""

    p: float | None = None


@dataclass(frozen=True)
class FixedPoint(Schedule):
    """Every attempt is one fixed-point circuit of L queries (success ≥ 1 − δ² for P(e) ≥ w).

    ``lower_bound`` = w, the least P(e) the guarantee covers (a smaller P(e) still gives exact
    samples, with less success per shot); ``delta``: the wanted δ, or None to minimise the worst
    expected queries per accepted sample over [w, 1] (module docstring). The query runs as a
    stream of i.i.d. attempts at k = l (that is how the engine charges 2l + 1 = L queries a shot
    and how ``k_histogram`` records it); executors run :attr:`circuit` for those shots
    (:meth:`circuit_for`). In budget mode a last attempt that does not fit is clipped to a
    smaller k by the engine and runs as the ordinary B·G^k (exact samples too).
    """

    lower_bound: float = 0.01
    delta: float | None = None
    name = "fixed-point"

    def __post_init__(self):
        if not 0 < self.lower_bound < 1:
            raise ValueError(f"lower_bound must be in (0, 1), got {self.lower_bound!r}")
        if self.delta is not None:
            _check_delta(self.delta)

    @cached_property
    def circuit(self) -> FixedPointCircuit:
        w = self.lower_bound
        L = optimal_length(w) if self.delta is None else fixed_point_length(w, self.delta)
        d = length_delta(L, w)
        if L == 1:  # no iterate: plain rejection, any δ in (0, 1) describes it
            d = min(max(d, 1e-12), 1 - 1e-12)
        return FixedPointCircuit(L, d)

    @property
    def k(self) -> int:
        return self.circuit.iterations

    def circuit_for(self, k: int) -> FixedPointCircuit | None:
        """The circuit that runs an attempt recorded at ``k``: the fixed-point one for k = l,
        None (the ordinary B·G^k) for a budget-clipped k."""
        c = self.circuit
        return c if int(k) == c.iterations else None

    def start(self, n_slots, p_hint):
        return FixedPointState(p_hint if p_hint and p_hint > 0 else None)

    def stream_k(self, state):
        return self.k

    def stream_acceptance(self, state) -> float | None:
        """P_L(p̂), the predicted acceptance of a shot (sizes the engine's streams), or None."""
        return None if state.p is None else float(self.circuit.success(min(state.p, 1.0)))

    def acceptance(self, k: int, p: float) -> float:
        """Acceptance probability of an attempt recorded at ``k`` when P(e) = p."""
        c = self.circuit_for(k)
        if c is None:
            return float(np.sin((2 * int(k) + 1) * math.asin(math.sqrt(min(max(p, 0.0), 1.0)))) ** 2)
        return float(c.success(p))

    def draw(self, state, idx, gen):
        return np.full(len(idx), self.k, dtype=np.int64)

    def update(self, state, idx, k, success):
        pass
