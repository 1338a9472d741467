"""Static Bayesian networks answered by the DDN compiler and quantum sampler (one-slice networks).

- :class:`StaticNetwork` (:mod:`.network`): a frozen network value with value labels and CPTs of
  shape ``(*parent_cards, card)``.
- :func:`read`, :func:`from_pgmpy`, :func:`to_pgmpy`, :func:`from_pyagrum`, :func:`to_pyagrum`
  (:mod:`.readers`): BIF and XMLBIF files (bnlearn's networks are bundled), pgmpy and pyAgrum
  models both ways; needs the ``bn`` extra (``pip install 'qbrl[bn]'``) for files and conversions.
- :func:`exact_posterior` (:mod:`.inference`): P(X | e) by variable elimination.
- :func:`query` and :class:`BNAnswer` (:mod:`.answer`): P(X | e) by quantum rejection sampling on
  the one-slice DDN of :mod:`.slicing`, with the exact answer and the costs beside it.

See ``docs/bn.md``.
"""

from __future__ import annotations

from .answer import BNAnswer, query, total_variation
from .inference import exact_posterior, posterior_table
from .network import StaticNetwork
from .readers import bundled_networks, from_pgmpy, from_pyagrum, read, to_pgmpy, to_pyagrum
from .slicing import MAX_JOINT_STATES, OneSlice, one_slice

__all__ = [
    "BNAnswer", "MAX_JOINT_STATES", "OneSlice", "StaticNetwork", "bundled_networks", "exact_posterior",
    "from_pgmpy", "from_pyagrum", "one_slice", "posterior_table", "query", "read", "to_pgmpy", "to_pyagrum",
    "total_variation",
]
