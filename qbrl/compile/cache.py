"""The compile cache: every compiled piece built once, shared, and built only when used.

Keys (network, action, observation, target, optimisation level), held in a hierarchy:

- per network and pruned target set: the :class:`~qbrl.compile.layout.Layout` (and whether it
  takes the clean ancilla), the zero reflection ``S_0`` and, per observation, the evidence
  oracle ``S_e`` (neither depends on the action);
- per (network, action, layout): the :class:`NetworkPart`, i.e. ``B`` (the network's CPTs with the
  belief as Parameters), transpiled once per (target, level), and its inverse ``B†`` derived from
  the transpiled ``B`` gate by gate (:func:`qbrl.compile.targets.inverse_in_basis`);
- per (network, action, observation): the :class:`~qbrl.compile.template.BeliefUpdateTemplate`,
  which only adds ``S_e`` and the decoding, and composes ``G`` and ``B·G^k`` from the pieces.

A :class:`CompileCache` is owned by whoever executes circuits (the executors of
:mod:`qbrl.quantum` take one; :data:`DEFAULT_CACHE` serves the module-level functions). Entries
are keyed by the network object weakly: they go when the network goes, and the network itself
stays a pure value (it holds no compiled circuit).
"""

from __future__ import annotations

from typing import Any

from ..derived import DerivedCache
from ..model import DynamicDecisionNetwork

__all__ = ["CompileCache", "DEFAULT_CACHE"]


class CompileCache:
    """Compiled templates and pieces; see the module docstring."""

    def __init__(self) -> None:
        self._store = DerivedCache("compile")

    def get(self, ddn: DynamicDecisionNetwork, key: tuple, factory) -> Any:
        """The entry ``key`` of ``ddn``, built by ``factory()`` the first time."""
        return self._store.get(ddn, key, factory)

    def belief_update(self, ddn: DynamicDecisionNetwork, action: Any, observation: Any, *,
                      ancilla: bool | None = None):
        """The belief-update template for (action, observation); see :func:`belief_update_template`."""
        from .template import _build_belief_update

        a, o = ddn.action_index(action), ddn.observation_index(observation)
        if ancilla is not None and not isinstance(ancilla, bool):
            raise ValueError(f"ancilla must be True, False or None, got {ancilla!r}")
        return self.get(ddn, ("belief_update", a, o, ancilla),
                        lambda: _build_belief_update(self, ddn, a, o, ancilla))

    def observation(self, ddn: DynamicDecisionNetwork, action: Any):
        from .template import ObservationTemplate

        a = ddn.action_index(action)
        return self.get(ddn, ("observation", a), lambda: ObservationTemplate(ddn, a, ddn.observations, cache=self))

    def reward(self, ddn: DynamicDecisionNetwork, action: Any):
        from .template import RewardTemplate

        a = ddn.action_index(action)
        if not ddn.rewards:
            raise ValueError(f"network {ddn.name!r} has no reward variable")
        return self.get(ddn, ("reward", a), lambda: RewardTemplate(ddn, a, ddn.rewards, cache=self))

    def entries(self, ddn: DynamicDecisionNetwork) -> dict:
        """What is cached for ``ddn`` (a copy), for inspection and tests."""
        return self._store.entries(ddn)

    def clear(self) -> None:
        self._store.clear()

    def __repr__(self) -> str:
        return f"CompileCache(networks={len(self._store)})"


DEFAULT_CACHE = CompileCache()
