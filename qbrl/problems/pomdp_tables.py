"""The flat tables of a Cassandra POMDP and the network built from them.

Both the ``.pomdp`` loader (:mod:`qbrl.problems.pomdp`) and the writer
(:mod:`qbrl.problems.pomdp_write`) go through :class:`PomdpTables`, so what the writer writes and
what the loader reads back are built by the same code.

The network has one variable per role: ``state`` (t+1 copy ``state'``), ``action``,
``observation`` and ``reward``, with parents ``state' <- [state, action]``,
``observation <- [action, state']`` and ``reward <- [state, action]``. The file's rewards
R(a, s, s', o) become the reward variable's CPT

    P(r | s, a) = Σ_{s', o : R(a, s, s', o) = r} T(s' | s, a) · O(o | s', a),

whose values are the distinct rewards of the (s', o) pairs reachable with positive probability,
sorted; so E[r | s, a] is exact even when the file's rewards depend on s' or o.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from ..model import DynamicDecisionNetwork, Variable, next_name

__all__ = ["PomdpTables", "RewardRule", "KEYWORDS", "NAME_RE", "MAX_ENTRIES", "reward_cpt", "valid_name"]

KEYWORDS = frozenset({
    "discount", "values", "states", "actions", "observations", "start", "include", "exclude",
    "T", "O", "R", "uniform", "identity", "reset", "reward", "cost",
})
NAME_RE = re.compile(r"[A-Za-z][A-Za-z0-9_\-]*\Z")  # Cassandra's mnemonics: a letter first
MAX_ENTRIES = 1 << 24  # largest |A|·|S|² or |A|·|S|·|O| the dense tables may take

STATE, ACTION, OBSERVATION, REWARD = "state", "action", "observation", "reward"


def valid_name(text: str) -> bool:
    """True if ``text`` can name a state, action or observation in a ``.pomdp`` file."""
    return bool(NAME_RE.match(text)) and text not in KEYWORDS


@dataclass(frozen=True)
class RewardRule:
    """One ``R:`` statement: indices (``None`` = ``*``) and a value.

    ``value`` is a float, or an array over observations (shape ``(|O|,)``, with ``o`` = ``None``)
    or over (s', o) (shape ``(|S|, |O|)``, with ``end`` and ``o`` = ``None``).
    """

    action: int | None
    start: int | None
    end: int | None
    obs: int | None
    value: float | np.ndarray
    line: int | None = None


@dataclass(frozen=True)
class PomdpTables:
    """A flat POMDP: names, T[a, s, s'], Z[a, s', o] (the file's ``O:``), start[s], reward rules, discount."""

    name: str
    discount: float
    states: tuple[str, ...]
    actions: tuple[str, ...]
    observations: tuple[str, ...]
    start: np.ndarray  # (S,)
    T: np.ndarray  # (A, S, S')
    Z: np.ndarray  # (A, S', O): the file's O:, the paper's Z(o | s', a)
    rules: tuple[RewardRule, ...]
    sign: float = 1.0  # -1 for "values: cost"

    def network(self) -> DynamicDecisionNetwork:
        """The DDN with one variable per role (see the module docstring)."""
        values, cpt = reward_cpt(self.T, self.Z, self.rules, sign=self.sign)
        variables = [
            Variable(STATE, self.states, "state"),
            Variable(next_name(STATE), self.states, "state", prev=STATE),
            Variable(ACTION, self.actions, "action"),
            Variable(OBSERVATION, self.observations, "observation"),
            Variable(REWARD, values, "reward"),
        ]
        parents = {
            next_name(STATE): [STATE, ACTION],
            OBSERVATION: [ACTION, next_name(STATE)],
            REWARD: [STATE, ACTION],
        }
        cpts = {
            next_name(STATE): np.transpose(self.T, (1, 0, 2)),  # (s, a, s')
            OBSERVATION: self.Z,  # (a, s', o)
            REWARD: cpt,  # (s, a, r)
        }
        return DynamicDecisionNetwork(
            variables, parents, cpts, initial_belief=self.start, discount=self.discount, name=self.name
        )


def _cells(T: np.ndarray, Z: np.ndarray):
    """Every (a, s, s', o) with T(s'|s,a) · Z(o|s',a) > 0, sorted, and its mass."""
    a, s, sp = np.nonzero(T)  # C order: sorted by (a, s, s')
    j, o = np.nonzero(Z[a, sp] > 0)  # rows j ascending, o ascending within a row
    a, s, sp = a[j], s[j], sp[j]
    mass = T[a, s, sp] * Z[a, sp, o]
    return a, s, sp, o, mass


def _spans(rule: RewardRule, n_states: int, n_actions: int, n_cells: int,
           offsets: np.ndarray) -> list[tuple[int, int]]:
    """The ranges of cells (sorted by (a, s)) of ``rule``'s action and start state."""
    if rule.action is None and rule.start is None:
        return [(0, n_cells)]
    if rule.start is None:
        return [(offsets[rule.action * n_states], offsets[(rule.action + 1) * n_states])]
    if rule.action is None:
        return [(offsets[a * n_states + rule.start], offsets[a * n_states + rule.start + 1])
                for a in range(n_actions)]
    k = rule.action * n_states + rule.start
    return [(offsets[k], offsets[k + 1])]


def _rule_values(value, idx: np.ndarray, sp: np.ndarray, o: np.ndarray):
    """``value`` at the cells ``idx``: a number, a row over o, or a matrix over (s', o)."""
    if isinstance(value, np.ndarray) and value.ndim == 1:
        return value[o[idx]]
    if isinstance(value, np.ndarray) and value.ndim == 2:
        return value[sp[idx], o[idx]]
    return float(value)


def _apply(rule: RewardRule, n_states: int, n_actions: int, key: np.ndarray, offsets: np.ndarray,
           sp: np.ndarray, o: np.ndarray, out: np.ndarray) -> None:
    """Write ``rule``'s value into ``out`` at the cells it matches (cells sorted by (a, s))."""
    for lo, hi in _spans(rule, n_states, n_actions, key.size, offsets):
        if hi <= lo:
            continue
        idx = np.arange(lo, hi)
        if rule.end is not None:
            idx = idx[sp[idx] == rule.end]
        if rule.obs is not None:
            idx = idx[o[idx] == rule.obs]
        out[idx] = _rule_values(rule.value, idx, sp, o)


def reward_cpt(T: np.ndarray, Z: np.ndarray, rules, *, sign: float = 1.0) -> tuple[tuple[float, ...], np.ndarray]:
    """``(values, P(r | s, a))`` from reward rules applied in order (later ones win; default 0).

    Only reachable (s', o) pairs count: values are the distinct rewards of cells with
    T·O > 0, sorted; the CPT has shape (S, A, len(values)) and each row is normalised by its mass.
    """
    n_actions, n_states, _ = T.shape
    a, s, sp, o, mass = _cells(T, Z)
    key = a * n_states + s
    offsets = np.searchsorted(key, np.arange(n_actions * n_states + 1))
    r = np.zeros(key.size)
    for rule in rules:
        _apply(rule, n_states, n_actions, key, offsets, sp, o, r)
    r = sign * r + 0.0  # + 0.0 turns -0.0 into 0.0
    values, vidx = np.unique(r, return_inverse=True)
    cpt = np.zeros((n_states, n_actions, values.size))
    np.add.at(cpt, (s, a, vidx), mass)
    cpt /= cpt.sum(axis=2, keepdims=True)
    return tuple(float(v) for v in values), cpt
