"""Qubit layout: the one place that knows how variable values sit on qubits and bits.

Convention (Qiskit's order everywhere):

- variable ``X`` with ``d`` values takes ``w = ceil(log2 d)`` qubits (at least 1), consecutive;
- the value index ``v`` is written in binary on them with the variable's **first qubit the least
  significant bit**: qubit ``qubits(X)[i]`` holds bit ``(v >> i) & 1``;
- a basis-state index over the whole register is ``sum_q bit_q << q`` (Qiskit's ``Statevector``
  and ``BitArray.to_int`` order); a bitstring is written with qubit 0 **rightmost**;
- codes ``v >= d`` are invalid: compiled circuits give them amplitude 0.

Variables are placed in the order given; an optional clean ancilla takes the last qubit.
A classical register that measures some variables' qubits in order is described by
:meth:`Layout.packed` (the same variables, bits from 0 up), so decoding measured integers is the
same code path as decoding basis indices.

>>> lay = Layout(("s", "o"), (3, 2))
>>> lay.qubits("s"), lay.qubits("o"), lay.num_qubits
((0, 1), (2,), 3)
>>> lay.encode({"s": 2, "o": 1}), lay.bitstring({"s": 2, "o": 1})
(6, '110')
>>> lay.decode(6)
{'s': 2, 'o': 1}
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from ..guards import qubit_width as width  # ceil(log2 card), at least 1: the one definition

__all__ = ["Layout", "width"]


class Layout:
    """Variables ↔ qubits ↔ bitstrings. Immutable.

    Parameters
    ----------
    variables: names, in qubit order.
    cards: number of values of each variable (same order).
    ancilla: reserve one clean ancilla qubit after the variables' qubits.
    """

    def __init__(self, variables: Sequence[str], cards: Sequence[int], *, ancilla: bool = False) -> None:
        names = tuple(str(v) for v in variables)
        cards = tuple(int(c) for c in cards)
        if len(names) != len(cards):
            raise ValueError(f"{len(names)} variables but {len(cards)} cards")
        if len(set(names)) != len(names):
            raise ValueError(f"variables listed twice in layout: {list(names)}")
        self._names = names
        self._cards = dict(zip(names, cards))
        self._qubits: dict[str, tuple[int, ...]] = {}
        q = 0
        for n, c in zip(names, cards):
            w = width(c)
            self._qubits[n] = tuple(range(q, q + w))
            q += w
        self._n_var_qubits = q
        self._ancilla = q if ancilla else None
        self._num_qubits = q + (1 if ancilla else 0)

    # ------------------------------------------------------------------ structure
    @property
    def variables(self) -> tuple[str, ...]:
        """Variable names in qubit order."""
        return self._names

    @property
    def num_qubits(self) -> int:
        """All qubits, the ancilla included."""
        return self._num_qubits

    @property
    def num_variable_qubits(self) -> int:
        """Qubits holding variables (the ancilla excluded)."""
        return self._n_var_qubits

    @property
    def ancilla(self) -> int | None:
        """Index of the clean ancilla qubit, or ``None``."""
        return self._ancilla

    def card(self, var: str) -> int:
        return self._cards[self._known(var)]

    def qubits(self, var: str) -> tuple[int, ...]:
        """Qubits of ``var``, least significant bit first."""
        return self._qubits[self._known(var)]

    def qubits_of(self, variables: Sequence[str]) -> tuple[int, ...]:
        """The qubits of several variables, concatenated in the order given."""
        return tuple(q for v in variables for q in self.qubits(v))

    def packed(self, variables: Sequence[str] | None = None) -> Layout:
        """Layout of a register holding ``variables``' bits consecutively from bit 0 (no ancilla)."""
        names = self._names if variables is None else tuple(variables)
        return Layout(names, [self.card(v) for v in names])

    def _known(self, var: str) -> str:
        if var not in self._cards:
            raise KeyError(f"variable {var!r} is not in this layout; it holds {list(self._names)}")
        return var

    # ------------------------------------------------------------------ values <-> bits
    def bits(self, var: str, value: int) -> tuple[int, ...]:
        """Bits of ``value`` on ``var``'s qubits, least significant (first qubit) first."""
        value = self._check_value(var, value)
        return tuple((value >> i) & 1 for i in range(len(self.qubits(var))))

    def encode(self, values: Mapping[str, int]) -> int:
        """Basis index (``sum bit_q << q``) of an assignment; unlisted variables are 0."""
        index = 0
        for var, value in values.items():
            value = self._check_value(var, value)
            index |= value << self.qubits(var)[0]
        return index

    def decode(self, index: int) -> dict[str, int]:
        """Value index of every variable in basis state ``index`` (may be an invalid code)."""
        index = int(index)
        if not 0 <= index < 1 << self._num_qubits:
            raise ValueError(f"basis index {index} out of range for {self._num_qubits} qubits")
        return {v: (index >> q[0]) & ((1 << len(q)) - 1) for v, q in self._qubits.items()}

    def bitstring(self, values: Mapping[str, int]) -> str:
        """Qiskit bitstring (qubit 0 rightmost) of an assignment; unlisted variables are 0."""
        return format(self.encode(values), f"0{self._num_qubits}b")

    def from_bitstring(self, bits: str) -> dict[str, int]:
        """Inverse of :meth:`bitstring`."""
        if len(bits) != self._num_qubits or set(bits) - {"0", "1"}:
            raise ValueError(f"expected a {self._num_qubits}-character bitstring of 0/1, got {bits!r}")
        return self.decode(int(bits, 2))

    def codes(self, indices: np.ndarray, variables: Sequence[str] | None = None) -> np.ndarray:
        """Codes of ``variables`` in integer basis indices: ``(n,)`` ints -> ``(n, len(variables))``.

        Codes are returned as read (they may be ``>= card``; see :meth:`check_codes`).
        """
        names = self._names if variables is None else tuple(variables)
        idx = np.asarray(indices)
        if idx.ndim != 1:
            idx = idx.reshape(-1)
        if idx.size and not np.issubdtype(idx.dtype, np.integer):
            raise ValueError(f"basis indices must be integers, got dtype {idx.dtype}")
        idx = idx.astype(np.int64, copy=False)
        if idx.size and (idx.min() < 0 or idx.max() >= 1 << self._num_qubits):
            raise ValueError(
                f"measured values must lie in 0..{(1 << self._num_qubits) - 1} for {self._num_qubits} bits, "
                f"got {int(idx.min())}..{int(idx.max())}"
            )
        out = np.empty((idx.size, len(names)), dtype=np.int64)
        for j, v in enumerate(names):
            q = self.qubits(v)
            out[:, j] = (idx >> q[0]) & ((1 << len(q)) - 1)
        return out

    def check_codes(self, codes: np.ndarray, variables: Sequence[str] | None = None) -> None:
        """Raise ``ValueError`` naming the variable if any code is ``>= card``."""
        names = self._names if variables is None else tuple(variables)
        for j, v in enumerate(names):
            bad = codes[:, j] >= self.card(v)
            if np.any(bad):
                raise ValueError(
                    f"invalid code {int(codes[bad, j][0])} for variable {v!r} with {self.card(v)} values "
                    f"({int(bad.sum())} of {len(codes)} shots); the circuit does not match this layout"
                )

    def _check_value(self, var: str, value: int) -> int:
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise ValueError(f"value of {var!r} must be an integer index, got {value!r}")
        if not 0 <= int(value) < self.card(var):
            raise ValueError(f"value {int(value)} of {var!r} out of range 0..{self.card(var) - 1}")
        return int(value)

    # ------------------------------------------------------------------ distributions
    def distribution(self, probabilities: np.ndarray, variables: Sequence[str] | None = None
                     ) -> tuple[np.ndarray, float]:
        """Joint of ``variables`` from basis-state probabilities ``(2**num_qubits,)``.

        Returns ``(joint, invalid)``: ``joint`` has shape ``(card, ...)`` in ``variables`` order
        (other variables summed out); ``invalid`` is the probability mass on invalid codes of
        ``variables`` (0 for a correct circuit).
        """
        names = self._names if variables is None else tuple(variables)
        p = np.asarray(probabilities, dtype=float).reshape(-1)
        if p.size != 1 << self._num_qubits:
            raise ValueError(f"expected {1 << self._num_qubits} probabilities, got {p.size}")
        codes = self.codes(np.arange(p.size), names)
        cards = np.array([self.card(v) for v in names], dtype=np.int64)
        valid = np.all(codes < cards, axis=1)
        joint = np.zeros(tuple(int(c) for c in cards))
        np.add.at(joint, tuple(codes[valid].T), p[valid])
        return joint, float(p[~valid].sum())

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, Layout) and self._names == other._names
                and self._cards == other._cards and self._ancilla == other._ancilla)

    def __hash__(self) -> int:
        return hash((self._names, tuple(self._cards.values()), self._ancilla))

    def __repr__(self) -> str:
        parts = ", ".join(f"{v}: {list(self._qubits[v])}" for v in self._names)
        anc = f", ancilla: {self._ancilla}" if self._ancilla is not None else ""
        return f"Layout({parts}{anc})"
