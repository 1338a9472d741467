"""Problems: the paper's bundled networks and :func:`load` for names, files and generators.

``load(spec)`` accepts
- a bundled name: ``"tiger"``, ``"robot"``, ``"gridworld"`` (a bundled name wins over a file of
  that name in the current folder; write ``./tiger`` for the file);
- a path to a Cassandra POMDP file, read by :mod:`qbrl.problems.pomdp`: any existing file is
  parsed by its content whatever its name (a :class:`qbrl.ParseError` if it is not one), and a
  missing path ending in ``.pomdp`` is a ``FileNotFoundError``;
- ``"random:states=N,obs=K,max_parents=M,seed=S"`` for a random sparse factored network,
  made by :mod:`qbrl.problems.random_ddn`.
"""

from __future__ import annotations

import os
from collections.abc import Callable

from ..model import DynamicDecisionNetwork
from .paper import gridworld, robot, tiger

__all__ = ["load", "BUNDLED", "tiger", "robot", "gridworld", "write_pomdp"]

BUNDLED: dict[str, Callable[[], DynamicDecisionNetwork]] = {
    "tiger": tiger,
    "robot": robot,
    "gridworld": gridworld,
}


def load(spec: str | os.PathLike) -> DynamicDecisionNetwork:
    """A fresh network for ``spec`` (a bundled name, a ``.pomdp`` path or a ``random:`` spec)."""
    if isinstance(spec, DynamicDecisionNetwork):
        return spec
    if isinstance(spec, bytes) or not isinstance(spec, (str, os.PathLike)):
        raise TypeError(f"load(spec): spec must be a problem name, a file path or a 'random:' spec string, "
                        f"got {type(spec).__name__} {spec!r}")
    text = os.fspath(spec)
    if not isinstance(text, str):
        raise TypeError(f"load(spec): spec must be a str path, got {text!r}")
    if not text.strip():
        raise ValueError("load(spec): spec is empty; give a bundled name "
                         f"({', '.join(sorted(BUNDLED))}), a .pomdp path or a 'random:' spec")
    if text in BUNDLED:
        return BUNDLED[text]()
    if text.startswith("random:"):
        from .random_ddn import from_spec

        return from_spec(text)
    if os.path.isdir(text):
        raise IsADirectoryError(21, "is a folder, not a problem file", text)
    if os.path.exists(text) or text.lower().endswith(".pomdp"):
        from .pomdp import load_pomdp

        return load_pomdp(text)
    raise ValueError(
        f"unknown problem {text!r}: give one of {sorted(BUNDLED)}, a path to a .pomdp file, "
        "or 'random:states=N,obs=K,max_parents=M,seed=S'"
    )


def write_pomdp(ddn: DynamicDecisionNetwork, path: str | os.PathLike) -> None:
    """Write ``ddn`` as a Cassandra ``.pomdp`` file (see :mod:`qbrl.problems.pomdp`)."""
    from .pomdp import write_pomdp as _write

    _write(ddn, path)
