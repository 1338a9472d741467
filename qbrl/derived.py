"""Caches of data derived from a network, each owned by the layer that derives it.

A :class:`~qbrl.model.DynamicDecisionNetwork` is an immutable value: it keeps no caches of the
layers above it. A layer that derives something costly from a network (the exact kernels, the
sampling plans, the planner's dense tables) owns one :class:`DerivedCache`; entries are keyed by
the network object (weakly: they go when the network goes) and a layer-chosen key.

>>> from qbrl.derived import DerivedCache
>>> import qbrl
>>> cache, tiger = DerivedCache("doc"), qbrl.load("tiger")
>>> cache.get(tiger, "n", lambda: 41) + cache.get(tiger, "n", lambda: 0)
82
>>> len(cache)
1
"""

from __future__ import annotations

import weakref
from collections.abc import Callable, Hashable
from typing import Any

__all__ = ["DerivedCache"]


class DerivedCache:
    """``get(network, key, factory)``: ``factory()`` once per (network, key), kept while the network lives."""

    def __init__(self, owner: str) -> None:
        self.owner = str(owner)
        self._data: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

    def get(self, network: Any, key: Hashable, factory: Callable[[], Any]) -> Any:
        entries = self._data.get(network)
        if entries is None:
            entries = self._data[network] = {}
        try:
            return entries[key]
        except KeyError:
            value = entries[key] = factory()
            return value

    def entries(self, network: Any) -> dict:
        """The cached entries of ``network`` (a copy)."""
        return dict(self._data.get(network, {}))

    def clear(self) -> None:
        self._data.clear()

    def __len__(self) -> int:
        return len(self._data)

    def __repr__(self) -> str:
        return f"DerivedCache({self.owner!r}, networks={len(self)})"
