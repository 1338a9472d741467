"""Exact inference on the two-slice network: the ground truth for tests and the quality ceiling.

- belief update (paper eq. for τ): b'(s') ∝ Σ_s b(s) P(s', o | s, a), where
  P(s', o | s, a) = Π_{X ∈ S_{t+1} ∪ O_{t+1}} P(X | pa(X)) over the joint of factored states;
- observation probabilities P(o | b, a) = Σ_{s, s'} b(s) P(s', o | s, a);
- expected reward E[r | b, a] = Σ_s b(s) E[r | s, a], summed over reward variables.

Small networks use a dense per-action kernel K_a[s, s', o] built once by einsum and cached on the
network; larger ones contract the factors with the belief directly (same maths, no joint table).
Actions and observations are joint indices or labels (see
:meth:`qbrl.model.DynamicDecisionNetwork.action_index`).
"""

from __future__ import annotations

from typing import Any

import networkx as nx
import numpy as np

from .derived import DerivedCache
from .errors import ImpossibleEvidence
from .model import DynamicDecisionNetwork

__all__ = [
    "belief_update",
    "batch_updates",
    "dense_evidence_probability",
    "impossible_evidence",
    "observation_probabilities",
    "expected_reward",
    "evidence_probability",
    "reward_probabilities",
    "transition_kernel",
    "next_given_states",
    "slice_variables",
    "DENSE_LIMIT",
]

_CACHE = DerivedCache("exact")
DENSE_LIMIT = 1 << 20  # max entries of a cached dense kernel |S|·|S'|·|O| per action


def _factors(ddn: DynamicDecisionNetwork, a: int, names, fixed: dict[str, int] | None = None):
    """einsum operands for the action-sliced CPTs of ``names``; axes are variable positions."""
    pos = {n: i for i, n in enumerate(ddn.topological_order)}
    ops: list[Any] = []
    for n in names:
        parents, table = ddn.cpt_given_action(n, a)
        names_ = [*parents, n]
        if fixed and any(v in fixed for v in names_):  # fixed parents (observed intermediates) too
            table = table[tuple(fixed[v] if v in fixed else slice(None) for v in names_)]
            names_ = [v for v in names_ if v not in fixed]
        ops += [table, [pos[v] for v in names_]]
    return ops, pos


def _contract(ddn, a, belief, names, out_names, fixed=None, extra=()):
    ops, pos = _factors(ddn, a, names, fixed)
    if belief is not None:
        ops = [belief, [pos[s] for s in ddn.states]] + ops
    else:  # keep every slice-t axis in the output, even of states nothing depends on
        for s in ddn.states:
            ops += [np.ones(ddn.card(s)), [pos[s]]]
    ops += list(extra)
    # evidence variables are fixed (sliced away); every other axis not in out is summed
    out = [pos[n] for n in out_names]
    return np.einsum(*ops, out, optimize="greedy")


def transition_kernel(ddn: DynamicDecisionNetwork, action: Any) -> np.ndarray | None:
    """Dense ``K[s, s', o] = P(s', o | s, a)`` over joint indices, or ``None`` if too large."""
    a = ddn.action_index(action)

    def build():
        size = ddn.n_states ** 2 * ddn.n_observations
        if size > DENSE_LIMIT:
            return None
        names = ddn.next_states + ddn.observations
        k = _contract(ddn, a, None, names, ddn.states + ddn.next_states + ddn.observations)
        k = k.reshape(ddn.n_states, ddn.n_states, ddn.n_observations)
        k.flags.writeable = False
        return k

    return _CACHE.get(ddn, ("exact.kernel", a), build)


def slice_variables(ddn: DynamicDecisionNetwork) -> tuple[str, ...]:
    """Next-slice variables a belief update needs: next states, observations and their ancestors
    (slice-t states and actions excluded), in topological order."""
    keep = set(ddn.next_states) | set(ddn.observations)
    for v in list(keep):
        keep |= nx.ancestors(ddn.graph, v)
    return tuple(x for x in ddn.topological_order if x in keep and x not in ddn.states and x not in ddn.actions)


def next_given_states(ddn: DynamicDecisionNetwork, action: Any, observation: Any, states: Any) -> np.ndarray:
    """``(m, S')`` rows P(s', o | s_i, a) for the joint state indices ``states`` (m,): the dense
    kernel's rows where it exists, else one contraction of the slice's CPTs with the observation
    fixed and the m states as a batch axis (no joint table). Row sums are P(o | s_i, a)."""
    a = ddn.action_index(action)
    o = ddn.observation_index(observation)
    idx = np.asarray(states, dtype=np.int64).reshape(-1)
    k = transition_kernel(ddn, a)
    if k is not None:
        return np.ascontiguousarray(k[idx, :, o])
    return _next_given_states_factored(ddn, a, o, idx)


def _next_given_states_factored(ddn: DynamicDecisionNetwork, a: int, o: int, idx: np.ndarray) -> np.ndarray:
    """:func:`next_given_states` without a joint table: the slice's CPTs multiplied one by one in
    topological order with the m states as a batch axis, each variable summed out after its last
    use (intermediates stay (m, S', ...), never S × S')."""
    m = idx.size
    values = dict(zip(ddn.states, np.unravel_index(idx, ddn.state_shape))) if ddn.states else {}
    fixed = ddn.observation_values(o)
    names = slice_variables(ddn)
    last_use = {}  # variable -> the last slice factor that reads it
    for j, n in enumerate(names):
        for p in ddn.cpt_given_action(n, a)[0]:
            last_use[p] = j
    keep = set(ddn.next_states)
    cur, cur_axes = np.ones(m), []
    for j, n in enumerate(names):  # multiply the CPTs in topological order, summing out what is done
        table, axes = _observed_fixed(ddn, a, n, fixed)
        table, axes = _batched(table, axes, values, m)
        needed = keep | {v for v, last in last_use.items() if last > j}
        cur, cur_axes = _multiply(ddn, cur, cur_axes, table, axes, needed)
    return _rows(ddn, cur, cur_axes)


def _observed_fixed(ddn: DynamicDecisionNetwork, a: int, n: str, fixed: dict[str, int]):
    """``(table, axes)``: the CPT of ``n`` at action ``a`` with the observed variables' axes (its
    own, and an observation that is a parent) fixed at their values."""
    parents, table = ddn.cpt_given_action(n, a)
    if any(p in fixed for p in parents):
        table = table[tuple(fixed[p] if p in fixed else slice(None) for p in parents)]
        parents = tuple(p for p in parents if p not in fixed)
    if n in fixed:
        return table[..., fixed[n]], list(parents)
    return table, [*parents, n]


def _batched(table: np.ndarray, axes: list[str], values: dict[str, np.ndarray], m: int):
    """``(table, axes)`` with a batch axis of the m states in front: slice-t axes gathered at the
    states' ``values`` (and dropped from ``axes``), or the table repeated m times."""
    st = [i for i, v in enumerate(axes) if v in values]
    if not st:
        return np.broadcast_to(table, (m, *table.shape)), axes
    table = np.moveaxis(table, st, list(range(len(st))))[tuple(values[axes[i]] for i in st)]
    return table, [v for i, v in enumerate(axes) if i not in st]


def _multiply(ddn: DynamicDecisionNetwork, cur: np.ndarray, cur_axes: list[str], table: np.ndarray,
              axes: list[str], needed: set[str]) -> tuple[np.ndarray, list[str]]:
    """``cur`` (m, *cur_axes) times ``table`` (m, *axes) over the union of their axes, the axes not
    ``needed`` any more summed out (plain broadcasting: einsum is slow at 12+ axes)."""
    union = cur_axes + [v for v in axes if v not in cur_axes]
    a_view = cur.reshape(cur.shape + (1,) * (len(union) - len(cur_axes)))
    perm = [axes.index(v) + 1 for v in union if v in axes]
    t_view = np.transpose(table, [0] + perm)
    shape = [cur.shape[0]] + [ddn.card(v) if v in axes else 1 for v in union]
    prod = a_view * t_view.reshape(shape)
    drop = tuple(i + 1 for i, v in enumerate(union) if v not in needed)
    out = prod.sum(axis=drop) if drop else prod
    return out, [v for i, v in enumerate(union) if i + 1 not in drop]


def _rows(ddn: DynamicDecisionNetwork, cur: np.ndarray, cur_axes: list[str]) -> np.ndarray:
    """``(m, S')`` rows of ``cur`` (m, *cur_axes), next states in order; one that nothing
    constrains (not among ``cur_axes``) is a factor of ones."""
    m = cur.shape[0]
    cur_axes = list(cur_axes)
    for v in ddn.next_states:
        if v not in cur_axes:
            cur = cur[..., None] * np.ones(ddn.card(v))
            cur_axes.append(v)
    order = [cur_axes.index(v) + 1 for v in ddn.next_states]
    return np.ascontiguousarray(np.transpose(cur, [0] + order).reshape(m, -1))


def _obs_matrix(ddn, a):
    """Dense ``P(o | s, a)`` of shape (|S|, |O|), or None."""
    def build():
        k = transition_kernel(ddn, a)
        return None if k is None else k.sum(axis=1)

    return _CACHE.get(ddn, ("exact.obs", a), build)


def _reward_vector(ddn, a):
    """``E[r | s, a]`` over joint slice-t states, shape (|S|,)."""
    def build():
        names = [n for n in ddn.topological_order if n not in ddn.states and n not in ddn.actions
                 and n not in ddn.rewards]
        total = np.zeros(ddn.state_shape)
        pos = {n: i for i, n in enumerate(ddn.topological_order)}
        for r in ddn.rewards:
            parents, table = ddn.cpt_given_action(r, a)
            values = np.asarray(ddn.variables[r].values, dtype=float)
            er = table @ values  # (*parent_cards,)
            anc = [n for n in names if n in _ancestors(ddn, r)]
            extra = (er, [pos[p] for p in parents])
            total = total + _contract(ddn, a, None, anc, ddn.states, extra=extra)
        return total.reshape(-1)

    return _CACHE.get(ddn, ("exact.reward", a), build)


def _ancestors(ddn, name):
    return nx.ancestors(ddn.graph, name)


def belief_update(ddn: DynamicDecisionNetwork, belief: Any, action: Any, observation: Any) -> np.ndarray:
    """Posterior over S_{t+1} after ``action`` and ``observation``; shape ``ddn.state_shape``.

    Raises :class:`qbrl.ImpossibleEvidence` if P(o | b, a) = 0.
    """
    b = ddn.validate_belief(belief).reshape(-1)
    a = ddn.action_index(action)
    o = ddn.observation_index(observation)
    k = transition_kernel(ddn, a)
    if k is not None:
        post = b @ k[:, :, o]
    else:
        fixed = ddn.observation_values(o)
        post = _contract(
            ddn, a, b.reshape(ddn.state_shape), ddn.next_states + ddn.observations,
            ddn.next_states, fixed=fixed,
        ).reshape(-1)
    z = post.sum()
    if not z > 0:
        raise impossible_evidence(ddn, a, o)
    return (post / z).reshape(ddn.state_shape)


def dense_evidence_probability(ddn: DynamicDecisionNetwork, belief: np.ndarray, action: int,
                               observation: int) -> float | None:
    """P(o | b, a) as one dot product with the cached dense P(o | s, a) where the network is small
    enough to have it (``None`` otherwise: no inference is run). ``belief`` must be valid."""
    m = _obs_matrix(ddn, action)
    if m is None:
        return None
    return float(np.asarray(belief, dtype=float).reshape(-1) @ m[:, observation])


def impossible_evidence(ddn: DynamicDecisionNetwork, action: int, observation: int, detail: str = "") -> ImpossibleEvidence:
    """The one :class:`qbrl.ImpossibleEvidence` of every layer, naming the action and observation."""
    return ImpossibleEvidence(
        f"observation {ddn.observation_labels[observation]!r} has probability 0 after action "
        f"{ddn.action_labels[action]!r} from this belief; rejection sampling would never accept{detail}"
    )


def batch_updates(ddn: DynamicDecisionNetwork, beliefs: np.ndarray, actions: np.ndarray,
                  observations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact ``(P(o_i | b_i, a_i) (n,), b'_i (n, S))`` of many queries, vectorised per action.

    ``beliefs`` ``(n, S)`` are valid beliefs over joint states; a row whose P is 0 gets a zero
    posterior (the caller decides whether that is an error). Dense kernels are used where they
    exist, :func:`belief_update` per query otherwise.
    """
    beliefs = np.asarray(beliefs, dtype=float).reshape(len(actions), -1)
    actions, observations = np.asarray(actions, dtype=np.int64), np.asarray(observations, dtype=np.int64)
    n, S = beliefs.shape
    p, post = np.zeros(n), np.zeros((n, S))
    for a in np.unique(actions).tolist():
        rows = np.flatnonzero(actions == a)
        k = transition_kernel(ddn, a)
        if k is not None:
            joint = np.einsum("ns,nst->nt", beliefs[rows], np.moveaxis(k[:, :, observations[rows]], 2, 0))
            z = joint.sum(axis=1)
            p[rows] = z
            ok = z > 0
            post[rows[ok]] = joint[ok] / z[ok, None]
            continue
        for r in rows.tolist():
            b = beliefs[r].reshape(ddn.state_shape)
            p[r] = evidence_probability(ddn, b, a, int(observations[r]))
            if p[r] > 0:
                post[r] = belief_update(ddn, b, a, int(observations[r])).reshape(-1)
    return p, post


def observation_probabilities(ddn: DynamicDecisionNetwork, belief: Any, action: Any) -> np.ndarray:
    """P(o | b, a) over joint observations, shape ``ddn.observation_shape``."""
    b = ddn.validate_belief(belief).reshape(-1)
    a = ddn.action_index(action)
    m = _obs_matrix(ddn, a)
    if m is not None:
        return (b @ m).reshape(ddn.observation_shape)
    names = [n for n in ddn.topological_order if n in ddn.next_states or n in ddn.observations]
    return _contract(ddn, a, b.reshape(ddn.state_shape), names, ddn.observations)


def evidence_probability(ddn: DynamicDecisionNetwork, belief: Any, action: Any, observation: Any) -> float:
    """P(o | b, a) of one joint observation (the acceptance probability P(e) of a belief update)."""
    o = ddn.observation_index(observation)
    return float(observation_probabilities(ddn, belief, action).reshape(-1)[o])


def expected_reward(ddn: DynamicDecisionNetwork, belief: Any, action: Any) -> float:
    """E[r | b, a], summed over the reward variables (0 if there are none)."""
    b = ddn.validate_belief(belief).reshape(-1)
    return float(b @ _reward_vector(ddn, ddn.action_index(action)))


def reward_probabilities(ddn: DynamicDecisionNetwork, belief: Any, action: Any, name: str | None = None) -> np.ndarray:
    """P(r | b, a) over the values of reward variable ``name`` (default: the only one)."""
    if name is None:
        if len(ddn.rewards) != 1:
            raise ValueError(f"give the reward variable's name; this network has {list(ddn.rewards)}")
        name = ddn.rewards[0]
    if name not in ddn.rewards:
        raise ValueError(f"{name!r} is not a reward variable; rewards: {list(ddn.rewards)}")
    b = ddn.validate_belief(belief)
    a = ddn.action_index(action)
    anc = _ancestors(ddn, name)
    names = [n for n in ddn.topological_order
             if (n in anc or n == name) and n not in ddn.states and n not in ddn.actions]
    return _contract(ddn, a, b, names, (name,))
