"""The compile cache: a plain store of compiled pieces, each built once and only when used.

A :class:`CompileCache` maps (network, key) to a value: ``get(ddn, key, factory)`` returns the
entry, calling ``factory()`` the first time. It knows nothing of what it holds; the lookups that
build on a miss live beside their builders and choose their keys:

- :func:`qbrl.compile.parts.cached_layout`: per network and pruned target set, the
  :class:`~qbrl.compile.layout.Layout` (and whether it takes the clean ancilla);
- :func:`qbrl.compile.parts.cached_network_part`: per (network, action, layout), the
  :class:`~qbrl.compile.parts.NetworkPart`, i.e. ``B`` (the network's CPTs with the belief as
  Parameters), transpiled once per (target, level), and its inverse ``B†`` derived from the
  transpiled ``B`` gate by gate (:func:`qbrl.compile.targets.inverse_in_basis`);
- :func:`qbrl.compile.parts.cached_zero_reflection` and
  :func:`~qbrl.compile.parts.cached_evidence_oracle`: the zero reflection ``S_0`` per layout and
  the evidence oracle ``S_e`` per observation (neither depends on the action);
- :func:`qbrl.compile.template.belief_update_template` (per (network, action, observation)),
  :func:`~qbrl.compile.template.observation_template` and
  :func:`~qbrl.compile.template.reward_template` (per (network, action)): the templates, which
  only add ``S_e`` and the decoding and compose ``G`` and ``B·G^k`` from the pieces.

A :class:`CompileCache` is owned by whoever executes circuits (the executors of
:mod:`qbrl.quantum` take one; :data:`DEFAULT_CACHE` serves the module-level functions). Entries
are keyed by the network object weakly: they go when the network goes, and the network itself
stays a pure value (it holds no compiled circuit).

>>> import qbrl
>>> cache, tiger = CompileCache(), qbrl.load("tiger")
>>> cache.get(tiger, ("answer",), lambda: 42), cache.get(tiger, ("answer",), lambda: 0)
(42, 42)
>>> list(cache.entries(tiger))
[('answer',)]
"""

from __future__ import annotations

from collections.abc import Callable, Hashable
from typing import Any

from ..derived import DerivedCache

__all__ = ["CompileCache", "DEFAULT_CACHE"]


class CompileCache:
    """Compiled templates and pieces by (network, key); see the module docstring."""

    def __init__(self) -> None:
        self._store = DerivedCache("compile")

    def get(self, ddn: Any, key: Hashable, factory: Callable[[], Any]) -> Any:
        """The entry ``key`` of ``ddn``, built by ``factory()`` the first time."""
        return self._store.get(ddn, key, factory)

    def entries(self, ddn: Any) -> dict:
        """What is cached for ``ddn`` (a copy), for inspection and tests."""
        return self._store.entries(ddn)

    def clear(self) -> None:
        self._store.clear()

    def __repr__(self) -> str:
        return f"CompileCache(networks={len(self._store)})"


DEFAULT_CACHE = CompileCache()
