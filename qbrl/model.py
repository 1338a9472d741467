"""The dynamic decision network (DDN): a two-slice template of a POMDP.

Slices and roles
----------------
- ``state`` variables exist twice: a slice-t copy (a root; its distribution is the belief) and a
  slice-(t+1) copy whose ``prev`` names the slice-t copy. :attr:`DynamicDecisionNetwork.states`
  lists the slice-t copies, :attr:`~DynamicDecisionNetwork.next_states` the t+1 copies in the same
  order, so ``next_states[i]`` advances ``states[i]``.
- ``action`` variables are at t: roots without CPTs; they are always given (decision nodes).
- ``observation`` and ``reward`` variables are at t+1 and need at least one parent. Reward values
  are numbers; the reward of a step is the sum of its reward variables.

CPT convention (one everywhere): ``cpt(name)`` is a numpy array of shape
``(*parent_cards, child_card)`` with parents in ``parents(name)`` order; the last axis sums to 1.
Joint indices (of beliefs, actions, observations) are row-major over the variables in their
listed order, i.e. ``numpy.ravel_multi_index`` with the variables' cards.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable, Mapping, Sequence
from types import MappingProxyType
from typing import Any

import networkx as nx
import numpy as np

from . import validation
from .errors import ModelError
from .variables import (
    LABEL_RULE,
    RENORM_TOL,
    ROLES,
    SUM_TOL,
    Variable,
    as_float_array,
    check_distribution,
    next_name,
)

__all__ = ["Variable", "DynamicDecisionNetwork", "ROLES", "next_name", "check_distribution", "SUM_TOL", "RENORM_TOL"]

MAX_CPT_ENTRIES = validation.MAX_CPT_ENTRIES  # entries of one CPT (512 MiB of floats)


def _resolve_label(x: str, labels: tuple[str, ...], what: str) -> int:
    """Joint index of the label ``x`` (one that two joint values share is refused), or of a digit
    string that is no label."""
    n = len(labels)
    if x in labels:
        first = labels.index(x)
        if x in labels[first + 1:]:
            raise ValueError(f"{what} label {x!r} is ambiguous: joint {what}s {first} and "
                             f"{labels.index(x, first + 1)} both read {x!r} (a value holds ','); give a "
                             f"tuple of per-variable values or the joint index")
        return first
    if x.isdigit() and int(x) < n:
        return int(x)
    raise ValueError(f"unknown {what} {x!r}; known: {list(labels)}")


class DynamicDecisionNetwork:
    """A two-slice DDN: a networkx DAG (held, not subclassed) plus one CPT per non-action node.

    Parameters
    ----------
    variables: every variable, both copies of each state variable included.
    parents: ``{name: [parent names]}``; variables not listed have no parents.
    cpts: ``{name: array}`` for every variable except slice-t states and actions.
    initial_belief: joint array over the slice-t states (shape = their cards), or a mapping
        ``{state: marginal}`` whose product is the joint; default uniform.
    discount: γ in (0, 1].

    See :meth:`from_dict` for the plain-Python-data way to build one.
    """

    def __init__(
        self,
        variables: Sequence[Variable],
        parents: Mapping[str, Sequence[str]],
        cpts: Mapping[str, Any],
        *,
        initial_belief: Any = None,
        discount: float = 0.95,
        name: str = "ddn",
    ) -> None:
        self.name = validation.check_network_name(name)
        self._own: dict[Hashable, Any] = {}
        self._vars = validation.variables_by_name(variables)
        roles = validation.check_roles(self._vars)
        self._states, self._next_states, self._actions, self._observations, self._rewards = roles
        self._parents = validation.check_parents(self._vars, parents, roles)
        self._graph = self._build_graph()
        self._cpts = validation.check_cpts(self._vars, self._parents, self._states, cpts)
        self.discount = validation.check_discount(discount)
        self._initial = self._make_initial(initial_belief)

    # ------------------------------------------------------------------ construction (checks: qbrl.validation)
    def _build_graph(self) -> nx.DiGraph:
        g = nx.DiGraph()
        for n, v in self._vars.items():
            g.add_node(n, role=v.role, card=v.card)
        for child, ps in self._parents.items():
            g.add_edges_from((p, child) for p in ps)
        self._topo = validation.topological_order(g, list(self._vars))
        return nx.freeze(g)

    def _make_initial(self, b: Any) -> np.ndarray:
        if b is None:
            b = np.full(self.state_shape, 1.0 / self.n_states)
        elif isinstance(b, Mapping):
            b = validation.joint_of_marginals(self._vars, self._states, b)
        out = self.validate_belief(b, what="initial belief")
        out.flags.writeable = False
        return out

    # ------------------------------------------------------------------ accessors
    @classmethod
    def from_dict(cls, spec: Mapping[str, Any]) -> DynamicDecisionNetwork:
        """Build a network from plain Python data.

        Keys: ``states``, ``actions``, ``observations``, ``rewards`` (each ``{name: [values]}``;
        every state ``s`` also gets its t+1 copy ``s'``), ``parents`` and ``cpts`` (keyed by
        variable name, t+1 states as ``"s'"``; CPTs as nested lists or arrays of shape
        ``(*parent_cards, card)``), optional ``initial_belief``, ``discount``, ``name``.
        Every malformed entry raises :class:`qbrl.ModelError` naming the key or variable.
        Labels vs indices: an int is always an index; integer (or digit-string) labels must be
        ``0..d-1`` in order, so ``1`` and ``"1"`` never mean different values.

        >>> ddn = DynamicDecisionNetwork.from_dict({
        ...     "states": {"s": ["a", "b"]}, "actions": {"act": ["stay", "go"]},
        ...     "observations": {"o": ["x", "y"]}, "rewards": {"r": [0.0]},
        ...     "parents": {"s'": ["s"], "o": ["s'"], "r": ["s"]},
        ...     "cpts": {"s'": [[0.9, 0.1], [0.2, 0.8]], "o": [[1, 0], [0, 1]], "r": [[1], [1]]},
        ... })
        >>> ddn.states, ddn.next_states, ddn.cpt("s'").shape
        (('s',), ("s'",), (2, 2))
        """
        if not isinstance(spec, Mapping):
            raise ModelError(f"a network spec must be a dict, got {type(spec).__name__}")
        known = {"states", "actions", "observations", "rewards", "parents", "cpts",
                 "initial_belief", "discount", "name"}
        extra = set(map(str, spec)) - known
        if extra:
            raise ModelError(f"unknown keys in network spec: {sorted(extra)}; known: {sorted(known)}")

        def section(key: str) -> dict:
            value = spec.get(key, {})
            if not isinstance(value, Mapping):
                raise ModelError(f"network spec {key!r} must be a dict {{name: ...}}, got {type(value).__name__}")
            for k in value:
                if not isinstance(k, str):
                    raise ModelError(f"network spec {key!r}: variable name {k!r} is not a string")
            return dict(value)

        variables: list[Variable] = []
        states = section("states")
        for s, vals in states.items():
            variables.append(Variable(s, vals, "state"))
        for s, vals in states.items():
            variables.append(Variable(next_name(s), vals, "state", prev=s))
        for key, role in (("actions", "action"), ("observations", "observation"), ("rewards", "reward")):
            for n, vals in section(key).items():
                variables.append(Variable(n, vals, role))
        return cls(
            variables,
            section("parents"),
            section("cpts"),
            initial_belief=spec.get("initial_belief"),
            discount=spec.get("discount", 0.95),
            name=spec.get("name", "ddn"),
        )

    label_rule = LABEL_RULE

    @property
    def graph(self) -> nx.DiGraph:
        """The (frozen) DAG; nodes carry ``role`` and ``card`` attributes."""
        return self._graph

    @property
    def variables(self) -> Mapping[str, Variable]:
        """Read-only ``{name: Variable}`` in declaration order."""
        return MappingProxyType(self._vars)

    def parents(self, name: str) -> tuple[str, ...]:
        """Parents of ``name`` in CPT axis order."""
        return self._parents[self._known(name)]

    def children(self, name: str) -> tuple[str, ...]:
        """Children of ``name`` in topological order."""
        kids = set(self._graph.successors(self._known(name)))
        return tuple(n for n in self._topo if n in kids)

    def cpt(self, name: str) -> np.ndarray:
        """Read-only CPT of ``name``, shape ``(*parent_cards, card)``."""
        if self._known(name) not in self._cpts:
            raise KeyError(f"variable {name!r} ({self._vars[name].role}) has no CPT")
        return self._cpts[name]

    def card(self, name: str) -> int:
        """Number of values of ``name``."""
        return self._vars[self._known(name)].card

    def _known(self, name: str) -> str:
        if name not in self._vars:
            raise KeyError(f"unknown variable {name!r}; known: {list(self._vars)}")
        return name

    states = property(lambda self: self._states, doc="Slice-t state variable names.")
    next_states = property(lambda self: self._next_states, doc="Slice-(t+1) copies, in `states` order.")
    actions = property(lambda self: self._actions, doc="Action variable names.")
    observations = property(lambda self: self._observations, doc="Observation variable names.")
    rewards = property(lambda self: self._rewards, doc="Reward variable names.")
    topological_order = property(lambda self: self._topo, doc="All names, parents first (stable).")

    @property
    def state_shape(self) -> tuple[int, ...]:
        """Shape of a belief: the cards of :attr:`states`."""
        return self._derive("state_shape", lambda: tuple(self.card(s) for s in self._states))

    @property
    def observation_shape(self) -> tuple[int, ...]:
        return tuple(self.card(o) for o in self._observations)

    @property
    def action_shape(self) -> tuple[int, ...]:
        return tuple(self.card(a) for a in self._actions)

    n_states = property(lambda self: math.prod(self.state_shape), doc="Joint state count.")
    n_actions = property(lambda self: math.prod(self.action_shape), doc="Joint action count.")
    n_observations = property(lambda self: math.prod(self.observation_shape), doc="Joint observation count.")

    def initial_belief(self) -> np.ndarray:
        """A fresh copy of the initial belief, shape :attr:`state_shape`."""
        return self._initial.copy()

    @property
    def action_labels(self) -> tuple[str, ...]:
        """Labels of joint actions, by joint index (values joined by ',' when factored)."""
        return self._derive("action_labels", lambda: self._labels(self._actions))

    @property
    def observation_labels(self) -> tuple[str, ...]:
        """Labels of joint observations, by joint index."""
        return self._derive("observation_labels", lambda: self._labels(self._observations))

    def _labels(self, names: tuple[str, ...]) -> tuple[str, ...]:
        shape = tuple(self.card(n) for n in names)
        out = []
        for idx in np.ndindex(*shape):
            out.append(",".join(str(self._vars[n].values[i]) for n, i in zip(names, idx)))
        return tuple(out)

    def action_index(self, action: Any) -> int:
        """Joint index of ``action``: an int index, a label, or a tuple of per-variable values."""
        return self._resolve(action, self._actions, self.action_labels, "action")

    def observation_index(self, observation: Any) -> int:
        """Joint index of ``observation``: an int index, a label, or a per-variable tuple."""
        return self._resolve(observation, self._observations, self.observation_labels, "observation")

    def action_values(self, action: Any) -> dict[str, int]:
        """``{action variable: value index}`` of a joint action."""
        idx = np.unravel_index(self.action_index(action), self.action_shape)
        return {n: int(i) for n, i in zip(self._actions, idx)}

    def observation_values(self, observation: Any) -> dict[str, int]:
        """``{observation variable: value index}`` of a joint observation."""
        idx = np.unravel_index(self.observation_index(observation), self.observation_shape)
        return {n: int(i) for n, i in zip(self._observations, idx)}

    def _resolve(self, x: Any, names: tuple[str, ...], labels: tuple[str, ...], what: str) -> int:
        n = len(labels)
        if isinstance(x, (int, np.integer)) and not isinstance(x, bool):
            if 0 <= int(x) < n:
                return int(x)
            raise ValueError(f"{what} index {int(x)} out of range 0..{n - 1} (labels {list(labels)})")
        if isinstance(x, str):
            return _resolve_label(x, labels, what)
        if isinstance(x, tuple) and len(x) == len(names):
            return self._resolve_values(x, names, what)
        raise ValueError(f"cannot read {x!r} as a {what}; give an index 0..{n - 1} or one of {list(labels)}")

    def _resolve_values(self, x: tuple, names: tuple[str, ...], what: str) -> int:
        """Joint index of a tuple of per-variable values (labels or value indices) of ``names``."""
        idx = []
        for name, val in zip(names, x):
            vals = self._vars[name].values
            if val in vals:
                idx.append(vals.index(val))
            elif isinstance(val, (int, np.integer)) and 0 <= val < len(vals):
                idx.append(int(val))
            else:
                raise ValueError(f"unknown value {val!r} of {what} variable {name!r}")
        return int(np.ravel_multi_index(idx, tuple(self.card(m) for m in names)))

    def validate_belief(self, belief: Any, *, what: str = "belief") -> np.ndarray:
        """Check ``belief`` is a distribution over the slice-t states; return it shaped.

        Accepts shape :attr:`state_shape` or the flat ``(n_states,)``. Sums within 1e-9 pass, within
        1e-6 are renormalised with a warning, beyond raise :class:`ModelError`.
        """
        arr = as_float_array(belief, what)
        if arr.shape != self.state_shape and arr.shape != (self.n_states,):
            raise ModelError(
                f"{what} has shape {arr.shape}; expected {self.state_shape} over states "
                f"{list(self._states)} (or flat ({self.n_states},))"
            )
        return check_distribution(arr.reshape(-1), what).reshape(self.state_shape)

    # ------------------------------------------------------------------ derived, cached data
    def cpt_given_action(self, name: str, action: int) -> tuple[tuple[str, ...], np.ndarray]:
        """CPT of ``name`` with the action variables sliced at joint action ``action``.

        Returns ``(remaining parents, table)`` with the table of shape
        ``(*remaining_parent_cards, card)``.
        """
        a = self.action_index(action)

        def build():
            vals = self.action_values(a)
            ps = self.parents(name)
            index = tuple(vals[p] if p in vals else slice(None) for p in ps)
            table = self.cpt(name)[index]
            table.flags.writeable = False
            return tuple(p for p in ps if p not in vals), table

        return self._derive(("cpt_given_action", self._known(name), a), build)

    def _derive(self, key: Hashable, factory: Callable[[], Any]) -> Any:
        """The network's own derived values (shapes, labels, sliced CPTs), computed once.

        Only this class uses it: upper layers keep their caches in their own
        :class:`qbrl.derived.DerivedCache`, so a network is a pure value.
        """
        try:
            return self._own[key]
        except KeyError:
            value = self._own[key] = factory()
            return value

    def __repr__(self) -> str:
        return (
            f"DynamicDecisionNetwork({self.name!r}, states={list(self._states)}, "
            f"actions={list(self._actions)}, observations={list(self._observations)}, "
            f"rewards={list(self._rewards)}, discount={self.discount})"
        )
