"""The one draw loop of the classical belief-update samplers.

Rejection sampling and the weighted samplers of :mod:`qbrl.sampling` (one query a call) and the
planner's batched dense kernels (:mod:`qbrl.planning.kernels`, many queries at once) all run
:func:`draw_loop`. It owns what they share: the two stop rules (``accepted`` samples, or an
effective sample size, per query; else exactly a ``budget`` of draws), the chunk sizes, the
``max_queries`` cap and :class:`qbrl.BudgetExhausted`. A sampler supplies a
:class:`ChunkDrawer`: how far each query is from its target and at what rate it gets there, how
to draw and count one chunk, and what it has so far. :class:`QueryDrawer` is the one-query form.

Chunk sizes: the rest of the budget; under the ``accepted`` rule ``ceil(factor · remaining /
rate) + 16`` draws, or, while the rate is unknown (0), ``first · 4^c`` after ``c`` chunks; at
most ``max_batch`` and what is left of ``max_queries``. A query whose next chunk would be empty
has hit the cap: the loop raises :class:`qbrl.BudgetExhausted` for the first such query.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import BudgetExhausted

__all__ = ["ChunkDrawer", "QueryDrawer", "draw_loop", "QUERY_BATCH"]

QUERY_BATCH = 1 << 18  # the most draws in one chunk of a single query (:class:`QueryDrawer`)
_INT64_MAX = int(np.iinfo(np.int64).max)


class ChunkDrawer:
    """One sampler's part of :func:`draw_loop`. Queries are positions ``0 .. q-1``; ``pending``
    (an index array) holds those still drawing, ``spent`` (``(q,)``) the draws of every query.

    ``what`` names the sampler in messages; ``factor`` is the margin of a chunk sized from a
    rate, ``first`` the first chunk drawn without one; ``ddn`` gives the messages' labels.
    """

    what = "sampling"
    factor = 1.1
    first = 1024
    ddn: Any = None

    def progress(self, pending: np.ndarray, spent: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Under the ``accepted`` rule: ``(remaining, rate)`` of the pending queries, the samples
        (or ESS) still missing and the expected samples per draw (0 where unknown)."""
        raise NotImplementedError

    def draw(self, pending: np.ndarray, size: np.ndarray) -> Any:
        """Draw and count a chunk of ``size[j]`` draws for every query ``pending[j]``; returns the
        draws each spent: ``size``, or fewer where the ``accepted`` rule was met mid-chunk."""
        raise NotImplementedError

    def unmet(self, pending: np.ndarray) -> np.ndarray:
        """Under the ``accepted`` rule: which pending queries are still short of their target."""
        raise NotImplementedError

    def where(self, i: int) -> tuple[int, int]:
        """``(observation, action)`` indices of query ``i``."""
        raise NotImplementedError

    def shortfall(self, i: int) -> str:
        """What query ``i`` has of its target, for the message of :class:`qbrl.BudgetExhausted`."""
        raise NotImplementedError

    def so_far(self, spent: np.ndarray) -> dict[str, Any]:
        """The ``stats`` (and ``samples``) :class:`qbrl.BudgetExhausted` carries."""
        raise NotImplementedError


def draw_loop(drawer: ChunkDrawer, target: Any, *, by_accepted: bool, max_queries: Any,
              max_batch: int) -> np.ndarray:
    """Draw chunks until every query meets its stop rule; returns the draws spent per query.

    ``target[i]`` is query i's samples (or ESS) to accept with ``by_accepted``, else its budget of
    draws; a target of 0 draws nothing. Raises :class:`qbrl.BudgetExhausted` when a query would
    pass ``max_queries`` draws.
    """
    target = np.asarray(target)
    spent = np.zeros(target.size, dtype=np.int64)
    limit = min(int(max_queries), _INT64_MAX)
    pending = np.flatnonzero(target > 0)
    chunks = 0
    while pending.size:
        wanted = _wanted(drawer, pending, spent, target, by_accepted, chunks, max_batch)
        size = np.minimum(wanted, limit - spent[pending])
        if np.any(size <= 0):
            raise _exhausted(drawer, int(pending[np.argmax(size <= 0)]), spent, max_queries)
        spent[pending] += drawer.draw(pending, size)
        chunks += 1
        still = drawer.unmet(pending) if by_accepted else spent[pending] < target[pending]
        pending = pending[still]
    return spent


def _wanted(drawer: ChunkDrawer, pending: np.ndarray, spent: np.ndarray, target: np.ndarray,
            by_accepted: bool, chunks: int, max_batch: int) -> np.ndarray:
    """The next chunk of every pending query before the ``max_queries`` cap (module docstring)."""
    if not by_accepted:
        return np.minimum(target[pending] - spent[pending], max_batch)
    remaining, rate = drawer.progress(pending, spent)
    known = rate > 0
    with np.errstate(over="ignore"):  # a vanishing rate asks for an infinite chunk: max_batch
        sized = np.ceil(drawer.factor * remaining / np.where(known, rate, 1.0)) + 16
    blind = min(drawer.first * 4**chunks, max_batch)
    # capped while still a float, so a huge estimate cannot overflow the integer sizes
    return np.where(known, np.minimum(sized, max_batch), blind).astype(np.int64)


def _exhausted(drawer: ChunkDrawer, i: int, spent: np.ndarray, max_queries: Any) -> BudgetExhausted:
    o, a = drawer.where(i)
    return BudgetExhausted(
        f"{drawer.what} hit max_queries={max_queries} with {drawer.shortfall(i)} "
        f"(observation {drawer.ddn.observation_labels[o]!r}, action {drawer.ddn.action_labels[a]!r})",
        **drawer.so_far(spent),
    )


class QueryDrawer(ChunkDrawer):
    """A :class:`ChunkDrawer` of a single query (observation ``o``, action ``a``; stop rule
    ``accepted``, or a budget where it is None), in scalar form: subclasses give
    :meth:`progress_one`, :meth:`draw_one`, :meth:`unmet_one`, :meth:`stats`, :meth:`samples` and
    :meth:`shortfall`; :meth:`run` draws until the stop rule is met."""

    def __init__(self, ddn: Any, a: int, o: int, accepted: Any) -> None:
        self.ddn, self.a, self.o, self.accepted = ddn, a, o, accepted

    def run(self, budget: Any, max_queries: Any) -> int:
        """Draw under ``accepted`` (or ``budget``) and ``max_queries``; returns the draws spent."""
        by_accepted = self.accepted is not None
        target = [self.accepted if by_accepted else budget]
        spent = draw_loop(self, target, by_accepted=by_accepted, max_queries=max_queries, max_batch=QUERY_BATCH)
        return int(spent[0])

    def progress_one(self, queries: int) -> tuple[Any, float]:
        """``(remaining, rate)`` after ``queries`` draws (:meth:`ChunkDrawer.progress`)."""
        raise NotImplementedError

    def draw_one(self, size: int) -> int:
        """Draw and count ``size`` draws; returns those spent (:meth:`ChunkDrawer.draw`)."""
        raise NotImplementedError

    def unmet_one(self) -> bool:
        """Whether the ``accepted`` target is still unmet."""
        raise NotImplementedError

    def stats(self, queries: int) -> Any:
        """The :class:`qbrl.stats.SamplingStats` after ``queries`` draws."""
        raise NotImplementedError

    def samples(self) -> np.ndarray:
        """The samples kept so far."""
        raise NotImplementedError

    def progress(self, pending, spent):
        remaining, rate = self.progress_one(int(spent[0]))
        return np.array([remaining]), np.array([rate])

    def draw(self, pending, size):
        return self.draw_one(int(size[0]))

    def unmet(self, pending):
        return np.array([self.unmet_one()])

    def where(self, i):
        return self.o, self.a

    def so_far(self, spent):
        return {"stats": self.stats(int(spent[0])), "samples": self.samples()}
