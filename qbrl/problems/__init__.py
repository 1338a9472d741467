"""Problems: the paper's bundled networks and :func:`load` for names, files and generators.

``load(spec)`` accepts
- a bundled name: the paper's ``"tiger"``, ``"robot"``, ``"gridworld"``, or a shipped problem file
  by its name without suffix (``"4x3.95"``, ``"hallway"``, ``"tiger-appl"``, ``"rocksample-7-8"``;
  ``qbrl problems`` lists them with their sources, :mod:`qbrl.problems.bundled`). A bundled name
  wins over a file of that name in the current folder; write ``./tiger`` for the file;
- a path to a problem file, read by its content whatever its name: POMDPX (an XML document whose
  root is ``<pomdpx>``, :mod:`qbrl.problems.pomdpx`), else a Cassandra POMDP file
  (:mod:`qbrl.problems.pomdp`; a :class:`qbrl.ParseError` if it is not one); a BIF/XMLBIF
  Bayesian network is refused with a pointer to :mod:`qbrl.bn`. A missing path ending in
  ``.pomdp``, ``.pomdpx`` or ``.bif`` is a ``FileNotFoundError``;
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
from .bundled import bundled_file, bundled_files, file_kind, sniff
from .paper import gridworld, robot, tiger
from .search import search_problem, search_spec

__all__ = ["load", "BUNDLED", "FAMILIES", "bundled_files", "tiger", "robot", "gridworld", "search_problem", "search_spec",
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
    text = _spec_text(spec)
    if text in BUNDLED:
        return BUNDLED[text]()
    family, colon, _ = text.partition(":")
    if colon and family in FAMILIES:
        return FAMILIES[family](text)
    return _load_named_file(text)


def _spec_text(spec: object) -> str:
    """``spec`` as a non-empty str (a path-like as its path); a TypeError or ValueError otherwise."""
    if isinstance(spec, bytes) or not isinstance(spec, (str, os.PathLike)):
        raise TypeError(f"load(spec): spec must be a problem name, a file path or a family spec string ({_SPEC_FORMATS}), "
                        f"got {type(spec).__name__} {spec!r}")
    text = os.fspath(spec)
    if not isinstance(text, str):
        raise TypeError(f"load(spec): spec must be a str path, got {text!r}")
    if not text.strip():
        raise ValueError("load(spec): spec is empty; give a bundled name "
                         f"({', '.join(sorted(BUNDLED))}), a .pomdp path or a spec: {_SPEC_FORMATS}")
    return text


def _load_named_file(text: str) -> DynamicDecisionNetwork:
    """A shipped problem file by its name, else the file at the path ``text``."""
    shipped = bundled_file(text)
    if shipped is not None and os.sep not in text:
        return _load_file(shipped.path, shipped.kind, label=repr(text))
    if os.path.isdir(text):
        raise IsADirectoryError(21, "is a folder, not a problem file", text)
    if os.path.exists(text):
        return _load_file(text, sniff(text))
    if file_kind(text) is not None:
        raise FileNotFoundError(2, "no such file (and no bundled problem of that name; see `qbrl problems`)", text)
    raise ValueError(
        f"unknown problem {text!r}: give a bundled name (one of {sorted(BUNDLED)} or a shipped file: "
        f"{', '.join(n for n, f in bundled_files().items() if f.kind != 'bif')}), a path to a .pomdp or "
        f".pomdpx file, or a spec of a family in {sorted(FAMILIES)}: {_SPEC_FORMATS}"
    )


def _load_file(path: str | os.PathLike, kind: str, *, label: str | None = None) -> DynamicDecisionNetwork:
    """Read the problem file ``path`` of format ``kind`` (see :func:`qbrl.problems.bundled.sniff`)."""
    if kind == "pomdpx":
        from .pomdpx import load_pomdpx

        return load_pomdpx(path)
    if kind == "bif":
        raise ValueError(f"{label or os.fspath(path)} is a Bayesian network (BIF), not a POMDP: read it with "
                         "qbrl.bn.read(...) or query it with `qbrl query`")
    from .pomdp import load_pomdp

    return load_pomdp(path)


def write_pomdp(ddn: DynamicDecisionNetwork, path: str | os.PathLike) -> None:
    """Write ``ddn`` as a Cassandra ``.pomdp`` file (see :mod:`qbrl.problems.pomdp`)."""
    from .pomdp import write_pomdp as _write

    _write(ddn, path)
