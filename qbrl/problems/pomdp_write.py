"""Writing a DDN as a Cassandra ``.pomdp`` file, flattening factored networks.

A ``.pomdp`` file has one state, action and observation variable: several state (observation,
action) variables are flattened into their joint, with joint indices row-major over
``ddn.states`` (``ddn.observations``, ``ddn.actions``), exactly as :mod:`qbrl.model` numbers
beliefs. Names are the network's labels when they are valid ``.pomdp`` names, otherwise
sanitised, otherwise the file uses counts and indices.

What a file can say and a DDN can: T(s' | s, a) and O(o | s', a). A network whose observations
depend on the slice-t state (beyond s' and a) is refused with a ValueError. Rewards: the step
reward (the sum of the reward variables) must be written as R(a, s, s', o), whose reload gives
P(r | s, a) = Σ T·O over the (s', o) pairs with R = r (:mod:`qbrl.problems.pomdp_tables`).

- ``reward="exact"`` (default): the written R reproduces P(r | s, a) to 1e-12, so reloading gives
  the same CPTs. Deterministic rewards given (s, a) become ``R: a : s : * : * v``; rewards that
  are deterministic given (s, a, s', o) are written per pair; a reward that is stochastic given
  (s, a) is spread over the reachable (s', o) pairs when some assignment of pairs to reward
  values has exactly the required masses (found by a bounded search), otherwise a ValueError
  names the action and state.
- ``reward="expected"``: writes E[r | s, a] per (s, a). Expected rewards (hence planning values)
  are exact, but the reloaded reward variable is deterministic with the expected values as
  its values, so its CPT differs from the original's.

:func:`flatten` returns the network that loading the written file gives (same code path).
"""

from __future__ import annotations

import os
import re

import numpy as np

from ..io import write_text
from ..model import SUM_TOL, DynamicDecisionNetwork
from .pomdp_tables import MAX_ENTRIES, PomdpTables, RewardRule, valid_name

__all__ = ["cassandra_tables", "flatten", "format_pomdp", "write_pomdp", "SEARCH_BUDGET"]

SEARCH_BUDGET = 200_000  # steps of the exact reward-assignment search per (action, state)
_EXACT = 1e-12


def _joint(ddn: DynamicDecisionNetwork, a: int, factors, out) -> np.ndarray:
    """Product of the action-sliced CPTs of ``factors``, as an array over the variables ``out``."""
    label: dict[str, int] = {}
    ops: list = []
    for n in factors:
        parents, table = ddn.cpt_given_action(n, a)
        ops += [table, [label.setdefault(p, len(label)) for p in (*parents, n)]]
    for n in out:
        if n not in label:
            ops += [np.ones(ddn.card(n)), [label.setdefault(n, len(label))]]
    return np.einsum(*ops, [label[n] for n in out], optimize="greedy")


def _renormalise(table: np.ndarray) -> np.ndarray:
    """Rows (last axis) off from 1 by more than SUM_TOL divided by their sum, as the loader does."""
    sums = table.sum(axis=-1, keepdims=True)
    return np.where(np.abs(sums - 1.0) > SUM_TOL, table / sums, table)


def _labels(ddn: DynamicDecisionNetwork, names) -> list[str]:
    shape = [ddn.card(n) for n in names]
    return [",".join(str(ddn.variables[n].values[i]) for n, i in zip(names, idx)) for idx in np.ndindex(*shape)]


def _file_names(labels: list[str], prefix: str) -> tuple[str, ...]:
    """Labels as valid, distinct ``.pomdp`` names: as they are, sanitised, or ``prefix`` + index."""
    if all(valid_name(x) for x in labels) and len(set(labels)) == len(labels):
        return tuple(labels)
    clean = [re.sub(r"[^A-Za-z0-9_\-]", "_", x) for x in labels]
    clean = [x if valid_name(x) else f"{prefix}_{x}" for x in clean]
    if all(valid_name(x) for x in clean) and len(set(clean)) == len(clean):
        return tuple(clean)
    return tuple(f"{prefix}{i}" for i in range(len(labels)))


def _total_reward(ddn: DynamicDecisionNetwork, a: int, grid) -> tuple[np.ndarray, np.ndarray]:
    """Values and P(total reward | grid) of shape (|grid|, n_values); equal sums merged."""
    size = int(np.prod([ddn.card(n) for n in grid]))
    vals, p = np.zeros(1), np.ones((size, 1))
    for r in ddn.rewards:
        table = _joint(ddn, a, [r], [*grid, r]).reshape(size, ddn.card(r))
        w = np.asarray(ddn.variables[r].values, dtype=float)
        p = (p[:, :, None] * table[:, None, :]).reshape(size, -1)
        vals = (vals[:, None] + w[None, :]).reshape(-1)
        order = np.argsort(vals, kind="stable")
        vals, p = vals[order], p[:, order]
        new = np.concatenate([[True], np.diff(vals) > _EXACT * np.maximum(1.0, np.abs(vals[1:]))])
        group = np.cumsum(new) - 1
        merged = np.zeros((size, int(group[-1]) + 1))
        np.add.at(merged.T, group, p.T)
        vals, p = vals[new], merged
    return vals + 0.0, p


def _assign(masses: np.ndarray, targets: np.ndarray, budget: int) -> np.ndarray | None:
    """Value index per cell so that each value's cells carry its target mass (within 1e-13), or None."""
    tol = 1e-13 * max(float(masses.sum()), 1e-300)
    order = np.argsort(-masses, kind="stable")
    ms = masses[order]
    n, k = ms.size, targets.size
    rem = targets.astype(float).copy()
    choice = np.full(n, -1)
    seen: set = set()
    i, steps = 0, 0
    while 0 <= i:
        steps += 1
        if steps > budget:
            return None
        if i == n:
            if np.all(np.abs(rem) <= tol):
                out = np.empty(n, dtype=np.int64)
                out[order] = choice
                return out
            i -= 1
            continue
        if choice[i] >= 0:
            rem[choice[i]] += ms[i]
        v = choice[i] + 1
        while v < k and rem[v] < ms[i] - tol:
            v += 1
        if v == k:
            choice[i] = -1
            i -= 1
            continue
        choice[i] = v
        rem[v] -= ms[i]
        key = (i, tuple(np.round(rem / tol).astype(np.int64)))
        if key in seen:
            continue  # an equivalent partial assignment was already explored
        seen.add(key)
        i += 1
        if i < n:
            choice[i] = -1
    return None


def cassandra_tables(ddn: DynamicDecisionNetwork, *, reward: str = "exact") -> PomdpTables:
    """The flat tables a ``.pomdp`` file of ``ddn`` holds (see the module docstring)."""
    _check_writable(ddn, reward)
    nS, nA, nO = ddn.n_states, ddn.n_actions, ddn.n_observations
    S, S1 = list(ddn.states), list(ddn.next_states)
    obs_on_s, on_states = _observations_see_states(ddn), _rewards_on_states(ddn)
    grid = S if on_states else S + S1 + list(ddn.observations)
    T, Z = np.empty((nA, nS, nS)), np.empty((nA, nS, nO))
    per_pair: dict[tuple[int, int], tuple[float, list]] = {}
    for a in range(nA):
        T[a] = _renormalise(_joint(ddn, a, S1, S + S1).reshape(nS, nS))
        Z[a] = _renormalise(_observations(ddn, a, T[a], obs_on_s))
        if not on_states and nS * nS * nO * 4 > MAX_ENTRIES:
            raise ValueError(f"network {ddn.name!r}: rewards depend on next states or observations and the "
                             "network is too large to expand them")
        vals, P = _total_reward(ddn, a, grid)
        for s in range(nS):
            per_pair[a, s] = _pair_rules(ddn, a, s, T[a, s][:, None] * Z[a], vals,
                                         P[s] if on_states else P.reshape(nS, nS, nO, -1)[s], on_states, reward)
    return PomdpTables(
        name=ddn.name, discount=ddn.discount, states=_file_names(_labels(ddn, S), "s"),
        actions=_file_names(list(ddn.action_labels), "a"),
        observations=_file_names(list(ddn.observation_labels), "o"),
        start=_renormalise(ddn.initial_belief().reshape(-1)),
        T=T, Z=Z, rules=_compact(per_pair, nA, nS),
    )


def _check_writable(ddn: DynamicDecisionNetwork, reward: str) -> None:
    """Refuse an unknown ``reward`` mode and networks a dense ``.pomdp`` file cannot hold."""
    if reward not in ("exact", "expected"):
        raise ValueError(f"reward must be 'exact' or 'expected', got {reward!r}")
    if not ddn.actions or not ddn.observations:
        raise ValueError(f"network {ddn.name!r}: a .pomdp file needs at least one action and one observation variable")
    nS, nA, nO = ddn.n_states, ddn.n_actions, ddn.n_observations
    if nA * nS * nS > MAX_ENTRIES or nA * nS * nO > MAX_ENTRIES:
        raise ValueError(f"network {ddn.name!r} is too large for a dense .pomdp file: {nS} joint states, "
                         f"{nA} actions, {nO} observations (at most {MAX_ENTRIES} entries of T and of O)")


def _observations_see_states(ddn: DynamicDecisionNetwork) -> bool:
    """True if some observation has a slice-t state among its parents."""
    return any(p in ddn.states for o in ddn.observations for p in ddn.parents(o))


def _rewards_on_states(ddn: DynamicDecisionNetwork) -> bool:
    """True if every reward variable's parents are slice-t states and actions."""
    return all(p in ddn.states or p in ddn.actions for r in ddn.rewards for p in ddn.parents(r))


def _observations(ddn: DynamicDecisionNetwork, a: int, T_a: np.ndarray, obs_on_s: bool) -> np.ndarray:
    """O(o | s', a) of shape (|S|, |O|); with ``obs_on_s``, checked not to vary with s."""
    nS, nO = ddn.n_states, ddn.n_observations
    S, S1, Ob = list(ddn.states), list(ddn.next_states), list(ddn.observations)
    if not obs_on_s:
        return _joint(ddn, a, Ob, S1 + Ob).reshape(nS, nO)
    if nS * nS * nO > MAX_ENTRIES:
        raise ValueError(f"network {ddn.name!r}: observations depend on slice-t states and the network is too large to check")
    Zs = _joint(ddn, a, Ob, S + S1 + Ob).reshape(nS, nS, nO)  # P(o | s, s', a)
    ref = np.argmax(T_a > 0, axis=0)  # some s reaching each s'
    Z_a = Zs[ref, np.arange(nS)]
    dev = np.where(T_a[:, :, None] > 0, np.abs(Zs - Z_a[None]), 0.0).max()
    if dev > _EXACT:
        raise ValueError(
            f"network {ddn.name!r}: under action {ddn.action_labels[a]!r} the observations depend on "
            f"the slice-t state (P(o | s, s', a) varies with s by {dev:.3g}); a .pomdp file's "
            "O(o | s', a) cannot express that")
    return Z_a


def _pair_rules(ddn, a, s, mass, vals, P, on_states, reward) -> tuple[float, list]:
    """(default value, [(s', o, value)]) for one (action, state) pair."""
    cells = np.argwhere(mass > 0)  # (n, 2): (s', o)
    m = mass[cells[:, 0], cells[:, 1]]
    q = P if on_states else m @ P[cells[:, 0], cells[:, 1]] / m.sum()  # P(v | s, a)
    if reward == "expected":
        return float(q @ vals) + 0.0, []
    if q.max() >= 1.0 - _EXACT:
        return float(vals[int(np.argmax(q))]), []
    pick = _pick(ddn, a, s, cells, m, q, vals, P, on_states)
    # the default is the value of most pairs (ties: of most mass); the others are written per pair
    score = np.bincount(pick, minlength=vals.size) + 0.5 * np.bincount(pick, weights=m / m.sum(), minlength=vals.size)
    default = int(np.argmax(score))
    return float(vals[default]), _overrides(cells, pick, vals, default)


def _pick(ddn, a, s, cells, m, q, vals, P, on_states) -> np.ndarray:
    """The reward value index of each reachable (s', o) cell, reproducing P(r | s, a) = ``q``."""
    pick = None
    if not on_states:
        Qc = P[cells[:, 0], cells[:, 1]]  # (n, V): reward distribution per (s', o)
        if np.all(Qc.max(axis=1) >= 1.0 - _EXACT):
            pick = np.argmax(Qc, axis=1)
    if pick is None:
        pick = _assign(m, q * m.sum(), SEARCH_BUDGET)
    if pick is None:
        dist = {float(v): round(float(p), 6) for v, p in zip(vals, q) if p > 0}
        raise ValueError(
            f"network {ddn.name!r}: the reward after action {ddn.action_labels[a]!r} in state "
            f"{_labels(ddn, ddn.states)[s]!r} is stochastic, P(r | s, a) = {dist}, and no assignment of "
            f"rewards R(a, s, s', o) to the {len(m)} reachable (s', o) pairs reproduces it exactly; "
            "write_pomdp(..., reward='expected') writes E[r | s, a] instead")
    return pick


def _overrides(cells: np.ndarray, pick: np.ndarray, vals: np.ndarray, default: int) -> list:
    """``[(s', o, value)]`` for the cells whose value is not the default (o None: every o of s')."""
    over: list = []
    for sp in np.unique(cells[:, 0]):  # one line per end state when its observations agree
        here = cells[:, 0] == sp
        vs = np.unique(pick[here])
        if vs.size == 1 and vs[0] != default:
            over.append((int(sp), None, float(vals[vs[0]])))
        elif vs.size > 1:
            over += [(int(sp), int(o), float(vals[v])) for o, v in zip(cells[here, 1], pick[here]) if v != default]
    return over


def _compact(per_pair: dict, nA: int, nS: int) -> tuple[RewardRule, ...]:
    rules: list[RewardRule] = []
    for s in range(nS):
        first = per_pair[0, s]
        if all(per_pair[a, s] == first and not first[1] for a in range(nA)):
            rules.append(RewardRule(None, s, None, None, first[0]))
            continue
        for a in range(nA):
            default, over = per_pair[a, s]
            rules.append(RewardRule(a, s, None, None, default))
            rules += [RewardRule(a, s, sp, o, v) for sp, o, v in over]
    return tuple(rules)


def flatten(ddn: DynamicDecisionNetwork, *, reward: str = "exact") -> DynamicDecisionNetwork:
    """The one-variable-per-role network that writing ``ddn`` and loading the file back gives."""
    return cassandra_tables(ddn, reward=reward).network()


def _num(x: float) -> str:
    """Shortest round-tripping text of ``x``, always with a decimal point."""
    text = repr(float(x) + 0.0)
    if "e" in text and "." not in text:
        mant, exp = text.split("e")
        text = f"{mant}.0e{exp}"
    return text


def format_pomdp(ddn: DynamicDecisionNetwork, *, reward: str = "exact") -> str:
    """The ``.pomdp`` text of ``ddn`` (see :func:`write_pomdp`)."""
    tb = cassandra_tables(ddn, reward=reward)
    names = {k: getattr(tb, k) for k in ("states", "actions", "observations")}
    ref = {k: (lambda i, k=k: "*" if i is None else names[k][i]) for k in names}
    title = " ".join(str(ddn.name).split())
    out = [f"# {title}: written by qbrl.problems.write_pomdp (reward={reward})"]
    for k, vars_ in (("states", ddn.states), ("actions", ddn.actions), ("observations", ddn.observations)):
        if len(vars_) > 1:
            out.append(f"# {k}: joint of {list(vars_)}, row-major (the last varies fastest)")
    out += [f"discount: {_num(tb.discount)}", "values: reward"]
    for k in names:
        out.append(f"{k}: " + " ".join(names[k]))
    out += ["", "start:", " ".join(_num(x) for x in tb.start), ""]
    out += _prob_lines("T", tb.T, ref["actions"], ref["states"], ref["states"])
    out += _prob_lines("O", tb.Z, ref["actions"], ref["states"], ref["observations"])
    rs, ra, ro = ref["states"], ref["actions"], ref["observations"]
    out += [f"R: {ra(r.action)} : {rs(r.start)} : {rs(r.end)} : {ro(r.obs)} {_num(r.value)}" for r in tb.rules]
    return "\n".join(out) + "\n"


def _prob_lines(key: str, table: np.ndarray, ra, rrow, rcol) -> list[str]:
    same = all(np.array_equal(table[0], t) for t in table[1:])
    groups = [(None, table[0])] if same else list(enumerate(table))
    out: list[str] = []
    for a, m in groups:
        head = f"{key}: {ra(a)}"
        ncol = m.shape[1]
        if key == "T" and np.array_equal(m, np.eye(ncol)):
            out += [head, "identity", ""]
            continue
        if np.all(m == 1.0 / ncol):
            out += [head, "uniform", ""]
            continue
        for r, row in enumerate(m):
            nz = np.flatnonzero(row)
            if 3 * nz.size <= ncol:
                out += [f"{head} : {rrow(r)} : {rcol(int(c))} {_num(row[c])}" for c in nz]
            else:
                out += [f"{head} : {rrow(r)}", " ".join(_num(x) for x in row)]
        out.append("")
    return out


def write_pomdp(ddn: DynamicDecisionNetwork, path: str | os.PathLike, *, reward: str = "exact") -> None:
    """Write ``ddn`` as a Cassandra ``.pomdp`` file; loading it gives :func:`flatten` (``ddn``)."""
    text = format_pomdp(ddn, reward=reward)
    write_text(path, text)
