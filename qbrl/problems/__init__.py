"""Problems: the paper's bundled networks and :func:`load` for names, files and generators.

``load(spec)`` accepts
- a bundled name: ``"tiger"``, ``"robot"``, ``"gridworld"`` (a bundled name wins over a file of
  that name in the current folder; write ``./tiger`` for the file);
- a path to a Cassandra POMDP file, read by :mod:`qbrl.problems.pomdp`: any existing file is
  parsed by its content whatever its name (a :class:`qbrl.ParseError` if it is not one), and a
  missing path ending in ``.pomdp`` is a ``FileNotFoundError``;
- a spec ``"<family>:key=value,..."`` of a generated family, one of :data:`FAMILIES`:
  ``"random:states=N,obs=K,max_parents=M,seed=S"`` for a random sparse factored network
  (:mod:`qbrl.problems.random_ddn`), ``"search:bits=K,noise=E,mix=M"`` for a search problem
  (:mod:`qbrl.problems.search`), ``"sparse:states=N,observations=O"`` for a flat sparse
  Cassandra POMDP (:func:`qbrl.problems.synthetic.sparse_from_spec`), and the families built to
  be hard for classical belief updates (:mod:`qbrl.problems.hard`): ``"static:bits=N,read=K,noise=E"``
  (static bits read by an informative sensor), ``"parity:bits=N,obs=K,order=M,noise=E"``
  (observations that are joint functions of M bits), ``"needle:bits=N,actions=A,detect=D,false_alarm=F"``
  (a static target, region probes, a rare hit). A generated network's name is its canonical spec.
"""

from __future__ import annotations

import os
from collections.abc import Callable

from ..model import DynamicDecisionNetwork
from . import hard, random_ddn, search, synthetic
from .paper import gridworld, robot, tiger
from .search import search_problem, search_spec

__all__ = ["load", "BUNDLED", "FAMILIES", "tiger", "robot", "gridworld", "search_problem", "search_spec",
           "write_pomdp"]

BUNDLED: dict[str, Callable[[], DynamicDecisionNetwork]] = {
    "tiger": tiger,
    "robot": robot,
    "gridworld": gridworld,
}

# spec prefix -> the family's from_spec(spec); a new family is one line here
FAMILIES: dict[str, Callable[[str], DynamicDecisionNetwork]] = {
    "random": random_ddn.from_spec,
    "search": search.from_spec,
    "sparse": synthetic.sparse_from_spec,
    "static": hard.static_from_spec,
    "parity": hard.parity_from_spec,
    "needle": hard.needle_from_spec,
}
_SPEC_FORMATS = ("'random:states=N,obs=K,max_parents=M,seed=S', 'search:bits=K,noise=E,mix=M', "
                 "'sparse:states=N,observations=O', 'static:bits=N,read=K,noise=E', "
                 "'parity:bits=N,obs=K,order=M,noise=E' or 'needle:bits=N,actions=A,detect=D,false_alarm=F'")


def load(spec: str | os.PathLike) -> DynamicDecisionNetwork:
    """A fresh network for ``spec`` (a bundled name, a ``.pomdp`` path or a family spec such as
    ``random:`` or ``search:``)."""
    if isinstance(spec, DynamicDecisionNetwork):
        return spec
    if isinstance(spec, bytes) or not isinstance(spec, (str, os.PathLike)):
        raise TypeError(f"load(spec): spec must be a problem name, a file path or a family spec string ({_SPEC_FORMATS}), "
                        f"got {type(spec).__name__} {spec!r}")
    text = os.fspath(spec)
    if not isinstance(text, str):
        raise TypeError(f"load(spec): spec must be a str path, got {text!r}")
    if not text.strip():
        raise ValueError("load(spec): spec is empty; give a bundled name "
                         f"({', '.join(sorted(BUNDLED))}), a .pomdp path or a spec: {_SPEC_FORMATS}")
    if text in BUNDLED:
        return BUNDLED[text]()
    family, colon, _ = text.partition(":")
    if colon and family in FAMILIES:
        return FAMILIES[family](text)
    if os.path.isdir(text):
        raise IsADirectoryError(21, "is a folder, not a problem file", text)
    if os.path.exists(text) or text.lower().endswith(".pomdp"):
        from .pomdp import load_pomdp

        return load_pomdp(text)
    raise ValueError(
        f"unknown problem {text!r}: give one of {sorted(BUNDLED)}, a path to a .pomdp file, "
        f"or a spec of a family in {sorted(FAMILIES)}: {_SPEC_FORMATS}"
    )


def write_pomdp(ddn: DynamicDecisionNetwork, path: str | os.PathLike) -> None:
    """Write ``ddn`` as a Cassandra ``.pomdp`` file (see :mod:`qbrl.problems.pomdp`)."""
    from .pomdp import write_pomdp as _write

    _write(ddn, path)
