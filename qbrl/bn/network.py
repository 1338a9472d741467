"""A static Bayesian network as a frozen value: variables, value labels, parents and CPTs.

CPT convention (the same as the DDN's, :mod:`qbrl.model`): ``cpts[X]`` has shape
``(*parent_cards, card(X))`` with the parents in ``parents[X]`` order; the last axis sums to 1
(within :data:`qbrl.variables.SUM_TOL`; rows within :data:`~qbrl.variables.RENORM_TOL` are
renormalised with a warning, beyond are refused, as everywhere in qbrl).

Value addressing (one rule, :meth:`StaticNetwork.index`): an ``int`` is an index; a string is a
label; a digit string that is no label is read as an index, so a label holding ``","`` or ``"="``
can still be given on the command line by its position.

>>> net = StaticNetwork("rain", ["rain", "wet"], {"rain": ["yes", "no"], "wet": ["yes", "no"]},
...                     {"wet": ["rain"]}, {"rain": [0.2, 0.8], "wet": [[0.9, 0.1], [0.1, 0.9]]})
>>> net.variables, net.card("wet"), net.index("wet", "no"), net.index("wet", "0")
(('rain', 'wet'), 2, 1, 0)
>>> net.ancestral(["wet"])
('rain', 'wet')
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import networkx as nx
import numpy as np

from ..errors import ModelError
from ..validation import MAX_CPT_ENTRIES, check_network_name, cpt_array, topological_order
from ..variables import MAX_VALUES, check_distribution

__all__ = ["StaticNetwork", "MAX_CPT_ENTRIES"]


def _names(network: str, variables: Any) -> tuple[str, ...]:
    """The variable names: a non-empty list of distinct non-empty strings."""
    if isinstance(variables, str) or not isinstance(variables, Iterable):
        raise ModelError(f"variables must be a list of names, got {variables!r}")
    names = tuple(variables)
    for n in names:
        if not isinstance(n, str) or not n:
            raise ModelError(f"variable name must be a non-empty string, got {n!r}")
    if len(set(names)) != len(names):
        raise ModelError(f"variable {next(n for n in names if names.count(n) > 1)!r} is listed twice")
    if not names:
        raise ModelError(f"network {network!r} has no variables")
    return names


def _values(names: tuple[str, ...], values: Any) -> dict[str, tuple[str, ...]]:
    """``{name: labels}`` for exactly the variables ``names``."""
    if not isinstance(values, Mapping):
        raise ModelError(f"values must be a mapping {{variable: [labels]}}, got {type(values).__name__}")
    for n in values:
        if n not in names:
            raise ModelError(f"values given for unknown variable {n!r}")
    missing = [n for n in names if n not in values]
    if missing:
        raise ModelError(f"variable {missing[0]!r} has no values")
    return {n: _labels(n, values[n]) for n in names}


def _labels(name: str, values: Any) -> tuple[str, ...]:
    if isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
        raise ModelError(f"variable {name!r}: values must be a list of labels, got {values!r}")
    labels = tuple(str(v) for v in values)
    if len(labels) < 2:
        raise ModelError(f"variable {name!r} needs at least 2 values, got {len(labels)}")
    if len(labels) > MAX_VALUES:
        raise ModelError(f"variable {name!r} has {len(labels)} values; at most {MAX_VALUES} are allowed")
    if len(set(labels)) != len(labels):
        dup = next(v for v in labels if labels.count(v) > 1)
        raise ModelError(f"variable {name!r} lists the value {dup!r} twice")
    return labels


def _parents(names: Sequence[str], parents: Mapping[str, Sequence[str]]) -> dict[str, tuple[str, ...]]:
    if not isinstance(parents, Mapping):
        raise ModelError(f"parents must be a mapping {{variable: [parent names]}}, got {type(parents).__name__}")
    known = set(names)
    out = {n: () for n in names}
    for child, ps in parents.items():
        if child not in known:
            raise ModelError(f"parents given for unknown variable {child!r}")
        if isinstance(ps, str) or not isinstance(ps, Iterable):
            raise ModelError(f"parents of {child!r} must be a list of names, got {ps!r}")
        ps = tuple(ps)
        for p in ps:
            if p not in known:
                raise ModelError(f"variable {child!r} has unknown parent {p!r}")
            if p == child:
                raise ModelError(f"variable {child!r} lists itself as a parent")
        if len(set(ps)) != len(ps):
            raise ModelError(f"variable {child!r} lists a parent twice: {list(ps)}")
        out[child] = ps
    return out


def _topological(names: Sequence[str], parents: Mapping[str, tuple[str, ...]]) -> tuple[str, ...]:
    g = nx.DiGraph()
    g.add_nodes_from(names)
    g.add_edges_from((p, c) for c, ps in parents.items() for p in ps)
    return topological_order(g, names)


@dataclass(frozen=True, eq=False)
class StaticNetwork:
    """A discrete Bayesian network (one slice, no actions, no time).

    Parameters
    ----------
    name: the network's name.
    variables: variable names (any order: they are stored in a stable topological order).
    values: ``{name: [value labels]}`` (labels are kept as strings).
    parents: ``{name: [parent names]}``; variables not listed are roots.
    cpts: ``{name: table}`` of shape ``(*parent_cards, card)`` for every variable.

    The value is immutable (read-only arrays, read-only mappings) and compared by identity, so
    derived data (the one-slice networks of :mod:`qbrl.bn.slicing`) can be cached on it weakly.
    Every malformed input raises :class:`qbrl.ModelError` naming the variable.
    """

    name: str
    variables: tuple[str, ...]
    values: Mapping[str, tuple[str, ...]]
    parents: Mapping[str, tuple[str, ...]]
    cpts: Mapping[str, np.ndarray]

    def __post_init__(self) -> None:
        check_network_name(self.name)
        names = _names(self.name, self.variables)
        values = _values(names, self.values)
        parents = _parents(names, self.parents)
        order = _topological(names, parents)
        cpts = self._check_cpts(order, values, parents)
        object.__setattr__(self, "variables", order)
        object.__setattr__(self, "values", MappingProxyType({n: values[n] for n in order}))
        object.__setattr__(self, "parents", MappingProxyType({n: parents[n] for n in order}))
        object.__setattr__(self, "cpts", MappingProxyType(cpts))

    def _check_cpts(self, order, values, parents) -> dict[str, np.ndarray]:
        if not isinstance(self.cpts, Mapping):
            raise ModelError(f"cpts must be a mapping {{variable: table}}, got {type(self.cpts).__name__}")
        for n in self.cpts:
            if n not in values:
                raise ModelError(f"CPT given for unknown variable {n!r}")
        out = {}
        for n in order:
            if n not in self.cpts:
                raise ModelError(f"missing CPT for variable {n!r}")
            shape = tuple(len(values[p]) for p in parents[n]) + (len(values[n]),)
            if math.prod(shape) > MAX_CPT_ENTRIES:
                raise ModelError(f"CPT of {n!r} would have shape {shape}: more than {MAX_CPT_ENTRIES} entries")
            arr = check_distribution(cpt_array(n, self.cpts[n], shape, parents[n]), f"CPT of {n!r}")
            arr.flags.writeable = False
            out[n] = arr
        return out

    # ------------------------------------------------------------------ accessors
    def card(self, name: str) -> int:
        """Number of values of ``name``."""
        return len(self.values[self.known(name)])

    def cpt(self, name: str) -> np.ndarray:
        """Read-only CPT of ``name``, shape ``(*parent_cards, card)``."""
        return self.cpts[self.known(name)]

    def children(self, name: str) -> tuple[str, ...]:
        """Children of ``name`` in topological order."""
        self.known(name)
        return tuple(n for n in self.variables if name in self.parents[n])

    def known(self, name: Any, what: str = "variable") -> str:
        """``name`` if it is a variable, else a ``ValueError`` listing the known ones."""
        if not isinstance(name, str) or name not in self.values:
            raise ValueError(f"unknown {what} {name!r} in network {self.name!r}; known: {list(self.variables)}")
        return name

    def index(self, name: str, value: Any) -> int:
        """Index of ``value`` of ``name``: an int index, a label, or a digit string that is no label."""
        labels = self.values[self.known(name)]
        if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
            if 0 <= int(value) < len(labels):
                return int(value)
            raise ValueError(f"value index {int(value)} of {name!r} out of range 0..{len(labels) - 1} "
                             f"(values {list(labels)})")
        if isinstance(value, str):
            if value in labels:
                return labels.index(value)
            if value.isdigit() and int(value) < len(labels):
                return int(value)
        raise ValueError(f"unknown value {value!r} of {name!r}; values: {list(labels)} "
                         f"(or an index 0..{len(labels) - 1})")

    def ancestral(self, names: Iterable[str]) -> tuple[str, ...]:
        """``names`` and all their ancestors, in topological order (the pruned network's variables)."""
        keep: set[str] = set()
        todo = [self.known(n) for n in names]
        while todo:
            n = todo.pop()
            if n not in keep:
                keep.add(n)
                todo.extend(self.parents[n])
        return tuple(n for n in self.variables if n in keep)

    def subnetwork(self, names: Iterable[str]) -> StaticNetwork:
        """The network over ``names`` and their ancestors (an ancestral set: its joint is the
        marginal of the full network, so barren variables can be dropped exactly)."""
        keep = self.ancestral(names)
        return StaticNetwork(self.name, keep, {n: self.values[n] for n in keep},
                             {n: self.parents[n] for n in keep}, {n: self.cpts[n] for n in keep})

    @property
    def num_parameters(self) -> int:
        """Free parameters: Σ over variables of (card − 1) · Π parent cards."""
        return sum((self.card(n) - 1) * math.prod(self.card(p) for p in self.parents[n]) for n in self.variables)

    def __repr__(self) -> str:
        edges = sum(len(p) for p in self.parents.values())
        return f"StaticNetwork({self.name!r}, variables={len(self.variables)}, edges={edges})"
