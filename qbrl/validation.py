"""The checks of a network's parts, one plain function each, so a constructor reads as a list of them.

Each function takes what it checks and returns it normalised (tuples, read-only arrays), or
raises :class:`qbrl.ModelError` naming the key or variable.
:class:`qbrl.model.DynamicDecisionNetwork` runs them in the order its parts depend on each other
(variables, roles, parents, graph, CPTs, discount, initial belief);
:class:`qbrl.bn.StaticNetwork` shares the name, graph and CPT-table checks.

>>> from qbrl.variables import Variable
>>> vs = variables_by_name([Variable("s", ["a", "b"], "state"), Variable("s'", ["a", "b"], "state", prev="s"),
...                         Variable("o", ["x", "y"], "observation")])
>>> check_roles(vs)
Roles(states=('s',), next_states=("s'",), actions=(), observations=('o',), rewards=())
>>> check_parents(vs, {"s'": ["s"]}, check_roles(vs))
Traceback (most recent call last):
...
qbrl.errors.ModelError: observation variable 'o' has no parent
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

import networkx as nx
import numpy as np

from .errors import ModelError
from .variables import Variable, as_float_array, check_distribution

__all__ = ["MAX_CPT_ENTRIES", "Roles", "check_network_name", "variables_by_name", "check_roles", "check_parents",
           "topological_order", "cpt_array", "check_cpts", "check_discount", "joint_of_marginals"]

MAX_CPT_ENTRIES = 1 << 26  # entries of one CPT (512 MiB of floats)


class Roles(NamedTuple):
    """The variable names of a DDN by role; ``next_states[i]`` is the t+1 copy of ``states[i]``."""

    states: tuple[str, ...]
    next_states: tuple[str, ...]
    actions: tuple[str, ...]
    observations: tuple[str, ...]
    rewards: tuple[str, ...]


def check_network_name(name: Any) -> str:
    """``name`` if it is a non-empty string."""
    if not isinstance(name, str) or not name:
        raise ModelError(f"network name must be a non-empty string, got {name!r}")
    return name


def variables_by_name(variables: Sequence[Variable]) -> dict[str, Variable]:
    """``{name: Variable}`` in declaration order; names must be unique."""
    out: dict[str, Variable] = {}
    for v in variables:
        if not isinstance(v, Variable):
            raise ModelError(f"expected Variable objects, got {type(v).__name__}")
        if v.name in out:
            raise ModelError(f"duplicate variable name {v.name!r}")
        out[v.name] = v
    return out


# ---------------------------------------------------------------------- roles
def _of_role(variables: Mapping[str, Variable], role: str) -> tuple[str, ...]:
    return tuple(v.name for v in variables.values() if v.role == role)


def _state_copies(variables: Mapping[str, Variable], states: tuple[str, ...]) -> dict[str, str]:
    """``{slice-t state: its t+1 copy}``; each copy must copy a slice-t state, with its values, once."""
    copies = [v for v in variables.values() if v.prev is not None]
    for v in copies:
        if v.prev not in states:
            raise ModelError(f"next-state variable {v.name!r} copies unknown slice-t state {v.prev!r}")
        if variables[v.prev].values != v.values:
            raise ModelError(f"next-state variable {v.name!r} must have the values of {v.prev!r}")
    nexts = {v.prev: v.name for v in copies}
    if len(copies) != len(nexts):
        dup = [p for p in nexts if sum(1 for v in copies if v.prev == p) > 1]
        raise ModelError(f"state variable {dup[0]!r} has more than one t+1 copy")
    return nexts


def check_roles(variables: Mapping[str, Variable]) -> Roles:
    """The names by role: every slice-t state has exactly one t+1 copy, and there is a state."""
    states = tuple(v.name for v in variables.values() if v.role == "state" and v.prev is None)
    nexts = _state_copies(variables, states)
    for s in states:
        if s not in nexts:
            raise ModelError(f"slice-t state variable {s!r} has no t+1 copy")
    if not states:
        raise ModelError("a DDN needs at least one state variable")
    return Roles(states, tuple(nexts[s] for s in states), _of_role(variables, "action"),
                 _of_role(variables, "observation"), _of_role(variables, "reward"))


# ---------------------------------------------------------------------- parents
def _parent_names(variables: Mapping[str, Variable], child: Any, ps: Any) -> tuple[str, ...]:
    """The parents listed for ``child``, as a tuple of strings (not yet checked against the network)."""
    if not isinstance(child, str) or child not in variables:
        raise ModelError(f"parents given for unknown variable {child!r}")
    if isinstance(ps, str) or not isinstance(ps, (Sequence, tuple, list)):
        raise ModelError(f"parents of {child!r} must be a list of variable names, got {ps!r}")
    ps = tuple(ps)
    for p in ps:
        if not isinstance(p, str):
            raise ModelError(f"variable {child!r}: parent {p!r} is not a variable name")
    return ps


def _check_parents_of(variables: Mapping[str, Variable], states: tuple[str, ...], child: str,
                      ps: tuple[str, ...]) -> None:
    """Actions and slice-t states take no parents; parents are known, not rewards, and listed once."""
    if ps and variables[child].role == "action":
        raise ModelError(f"action variable {child!r} cannot have parents (got {list(ps)})")
    if ps and child in states:
        raise ModelError(f"slice-t state variable {child!r} cannot have parents; its distribution is the belief")
    for p in ps:
        if p not in variables:
            raise ModelError(f"variable {child!r} has unknown parent {p!r}")
        if variables[p].role == "reward":
            raise ModelError(f"variable {child!r}: reward variable {p!r} cannot be a parent")
    if len(set(ps)) != len(ps):
        raise ModelError(f"variable {child!r} lists a parent twice: {list(ps)}")


def check_parents(variables: Mapping[str, Variable], parents: Mapping[str, Sequence[str]],
                  roles: Roles) -> dict[str, tuple[str, ...]]:
    """``{name: parent tuple}`` for every variable (``()`` where none are listed); observations and
    rewards need a parent."""
    out: dict[str, tuple[str, ...]] = {n: () for n in variables}
    if not isinstance(parents, Mapping):
        raise ModelError(f"parents must be a mapping {{variable: [parent names]}}, got {type(parents).__name__}")
    for child, ps in parents.items():
        ps = _parent_names(variables, child, ps)
        _check_parents_of(variables, roles.states, child, ps)
        out[child] = ps
    for n in roles.observations + roles.rewards:
        if not out[n]:
            raise ModelError(f"{variables[n].role} variable {n!r} has no parent")
    return out


def topological_order(graph: nx.DiGraph, names: Sequence[str]) -> tuple[str, ...]:
    """The nodes of ``graph``, parents first, ties kept in ``names`` order; a cycle is refused."""
    try:
        cycle = nx.find_cycle(graph)
    except nx.NetworkXNoCycle:
        cycle = None
    if cycle:
        path = " -> ".join([e[0] for e in cycle] + [cycle[0][0]])
        raise ModelError(f"variable {cycle[0][0]!r} lies on a cycle: {path}")
    order = {n: i for i, n in enumerate(names)}
    return tuple(nx.lexicographical_topological_sort(graph, key=order.__getitem__))


# ---------------------------------------------------------------------- CPTs
def cpt_array(name: str, table: Any, shape: tuple[int, ...], parents: Sequence[str]) -> np.ndarray:
    """``table`` as a float array of ``shape``: the CPT of ``name`` over ``parents``, then ``name``."""
    arr = as_float_array(table, f"CPT of {name!r}")
    if arr.shape != shape:
        raise ModelError(f"CPT of {name!r} has shape {arr.shape}; expected {shape} "
                         f"(parents {list(parents)}, then {name!r})")
    return arr


def _needs_cpt(variables: Mapping[str, Variable], states: tuple[str, ...], cpts: Any) -> list[str]:
    """The variables that take a CPT (all but actions and slice-t states); none else may have one."""
    need = [n for n, v in variables.items() if v.role != "action" and n not in states]
    if not isinstance(cpts, Mapping):
        raise ModelError(f"cpts must be a mapping {{variable: table}}, got {type(cpts).__name__}")
    for n in cpts:
        if n not in variables:
            raise ModelError(f"CPT given for unknown variable {n!r}")
        if n not in need:
            kind = "action" if variables[n].role == "action" else "slice-t state"
            raise ModelError(f"extra CPT: {kind} variable {n!r} takes no CPT")
    return need


def check_cpts(variables: Mapping[str, Variable], parents: Mapping[str, tuple[str, ...]], states: tuple[str, ...],
               cpts: Mapping[str, Any]) -> dict[str, np.ndarray]:
    """``{name: read-only CPT}`` for every variable that takes one, each a distribution of shape
    ``(*parent_cards, card)`` of at most :data:`MAX_CPT_ENTRIES` entries."""
    out = {}
    for n in _needs_cpt(variables, states, cpts):
        if n not in cpts:
            raise ModelError(f"missing CPT for variable {n!r}")
        shape = tuple(variables[p].card for p in parents[n]) + (variables[n].card,)
        if math.prod(shape) > MAX_CPT_ENTRIES:
            raise ModelError(f"CPT of {n!r} would have shape {shape} = {math.prod(shape):.3g} entries; at most "
                             f"{MAX_CPT_ENTRIES} are allowed (fewer parents or values)")
        arr = check_distribution(cpt_array(n, cpts[n], shape, parents[n]), f"CPT of {n!r}")
        arr.flags.writeable = False
        out[n] = arr
    return out


# ---------------------------------------------------------------------- discount, initial belief
def check_discount(value: Any) -> float:
    """γ as a float in (0, 1]."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ModelError(f"discount must be a number in (0, 1], got {value!r}")
    if not (0.0 < float(value) <= 1.0):
        raise ModelError(f"discount must be in (0, 1], got {value}")
    return float(value)


def joint_of_marginals(variables: Mapping[str, Variable], states: tuple[str, ...],
                       marginals: Mapping[str, Any]) -> np.ndarray:
    """The product of one marginal per slice-t state, shape = the states' cards (not yet checked as
    a belief)."""
    unknown = set(marginals) - set(states)
    if unknown or len(marginals) != len(states):
        raise ModelError(f"initial belief marginals must name exactly the states {list(states)}, "
                         f"got {list(marginals)}")
    joint = np.ones(())
    for s in states:
        what = f"initial marginal of {s!r}"
        m = check_distribution(as_float_array(marginals[s], what), what)
        if m.shape != (variables[s].card,):
            raise ModelError(f"initial marginal of {s!r} has shape {m.shape}; expected ({variables[s].card},)")
        joint = np.multiply.outer(joint, m)
    return joint
