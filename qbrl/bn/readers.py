"""Reading Bayesian networks (BIF, XMLBIF, bundled names) and converting pgmpy / pyAgrum models.

Files are parsed by pgmpy's readers (``BIFReader``, ``XMLBIFReader``): they keep the tables'
numbers exactly as written. pyAgrum's BIF parser reads numbers as single-precision floats
(``0.9`` becomes ``0.89999998``) and refuses some bnlearn labels (``Asy/Patch`` in child), so it
is used only to give a line-numbered diagnostic when pgmpy cannot read a file.

Axis orders: pgmpy's ``TabularCPD.values`` has shape ``(card, *evidence_cards)`` (the child
first, evidence in ``cpd.variables[1:]`` order); pyAgrum's ``Tensor.toarray()`` has its axes in
the reverse of ``variablesSequence()`` (the child last). Both are moved to qbrl's
``(*parent_cards, card)`` here and back, so a round trip is exact.
"""

from __future__ import annotations

import os
import re
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ModelError, ParseError
from .network import StaticNetwork

__all__ = ["read", "from_pgmpy", "to_pgmpy", "from_pyagrum", "to_pyagrum", "bundled_networks", "DATA"]

DATA = Path(__file__).resolve().parents[1] / "problems" / "data"
INSTALL_HINT = "pip install 'qbrl[bn]'"
_READ_CACHE: dict[tuple, tuple[StaticNetwork, list]] = {}  # (path, mtime_ns, size) -> (network, its warnings)


def _need(module: str) -> Any:
    """Import an optional dependency of qbrl.bn, or say how to install it."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise ImportError(f"qbrl.bn needs {module.split('.')[0]} for this ({exc}); install it with "
                          f"{INSTALL_HINT}") from exc


def bundled_networks() -> dict[str, Path]:
    """The shipped BIF files (bnlearn's asia, sachs, child, insurance, alarm, ...) by name."""
    return {p.stem: p for p in sorted(DATA.glob("*.bif"))}


# ---------------------------------------------------------------------- pgmpy
def _is_pgmpy(obj: Any) -> bool:
    return type(obj).__module__.startswith("pgmpy") and hasattr(obj, "get_cpds")


def _is_pyagrum(obj: Any) -> bool:
    return type(obj).__module__.split(".")[0].lower() == "pyagrum" and hasattr(obj, "cpt")


def _state_names(cpd: Any, variable: Any) -> list | None:
    """The value labels of ``variable`` as the pgmpy CPD ``cpd`` names them, if it does."""
    return cpd.state_names.get(variable) if cpd.state_names else None


def _from_cpd(cpd: Any, n: Any) -> tuple[list[str], list[str], np.ndarray]:
    """``(labels, parents, table)`` of variable ``n`` from its pgmpy CPD, the table in qbrl's axis
    order ``(*parent_cards, card)``."""
    states = _state_names(cpd, n)
    labels = states if states is not None else list(range(int(cpd.variable_card)))
    table = np.asarray(cpd.values, dtype=float).reshape((int(cpd.variable_card), *map(int, cpd.cardinality[1:])))
    return [str(s) for s in labels], [str(v) for v in cpd.variables[1:]], np.moveaxis(table, 0, -1)


def _check_parent_labels(model: Any, n: Any, cpd: Any) -> None:
    """A parent's labels as the CPD of ``n`` knows them must match the parent's own CPD's."""
    for p in cpd.variables[1:]:
        theirs = _state_names(cpd, p)
        if theirs is None or p not in model.nodes() or model.get_cpds(p) is None:
            continue
        own = model.get_cpds(p).state_names.get(p)
        if own is not None and [str(s) for s in theirs] != [str(s) for s in own]:
            raise ModelError(f"CPD of {str(n)!r} orders the values of parent {str(p)!r} as {list(theirs)}, "
                             f"but {str(p)!r}'s own CPD has {list(own)}")


def from_pgmpy(model: Any, *, name: str | None = None) -> StaticNetwork:
    """A :class:`StaticNetwork` from a pgmpy ``DiscreteBayesianNetwork`` (labels and axes kept)."""
    if not _is_pgmpy(model):
        raise TypeError(f"from_pgmpy takes a pgmpy DiscreteBayesianNetwork, got {type(model).__name__}")
    names = [str(n) for n in model.nodes()]
    values, parents, cpts = {}, {}, {}
    for n in model.nodes():
        cpd = model.get_cpds(n)
        if cpd is None:
            raise ModelError(f"variable {str(n)!r} has no CPD in the pgmpy model")
        values[str(n)], parents[str(n)], cpts[str(n)] = _from_cpd(cpd, n)
        _check_parent_labels(model, n, cpd)
    label = name or (getattr(model, "name", None) or "bn")
    return StaticNetwork(str(label), names, values, parents, cpts)


def to_pgmpy(net: StaticNetwork) -> Any:
    """A pgmpy ``DiscreteBayesianNetwork`` equal to ``net`` (labels, parent order, tables)."""
    models = _need("pgmpy.models")
    factors = _need("pgmpy.factors.discrete")
    model = models.DiscreteBayesianNetwork()
    model.add_nodes_from(net.variables)  # nodes first: pgmpy keeps insertion order
    model.add_edges_from([(p, n) for n in net.variables for p in net.parents[n]])
    model.name = net.name
    cpds = []
    for n in net.variables:
        ps = list(net.parents[n])
        table = np.moveaxis(np.asarray(net.cpts[n]), -1, 0).reshape(net.card(n), -1)
        states = {v: list(net.values[v]) for v in [n, *ps]}
        cpds.append(factors.TabularCPD(n, net.card(n), table, evidence=ps or None,
                                       evidence_card=[net.card(p) for p in ps] or None, state_names=states))
    model.add_cpds(*cpds)
    return model


# ---------------------------------------------------------------------- pyAgrum
def from_pyagrum(bn: Any, *, name: str | None = None) -> StaticNetwork:
    """A :class:`StaticNetwork` from a pyAgrum ``BayesNet`` (labels and axes kept)."""
    if not _is_pyagrum(bn):
        raise TypeError(f"from_pyagrum takes a pyAgrum BayesNet, got {type(bn).__name__}")
    ids = sorted(bn.nodes())  # insertion order; StaticNetwork sorts topologically, stably
    names = [bn.variable(i).name() for i in ids]
    values, parents, cpts = {}, {}, {}
    for n in names:
        tensor = bn.cpt(n)
        seq = [v.name() for v in tensor.variablesSequence()]
        if seq[0] != n:
            raise ModelError(f"pyAgrum CPT of {n!r} does not list {n!r} first: {seq}")
        values[n] = list(bn.variable(n).labels())
        parents[n] = seq[1:]
        arr = np.asarray(tensor.toarray(), dtype=float)  # axes: reversed(seq)
        cpts[n] = np.transpose(arr, list(range(arr.ndim - 2, -1, -1)) + [arr.ndim - 1])
    label = name or (bn.property("name") if bn.existsProperty("name") else "bn")
    return StaticNetwork(str(label), names, values, parents, cpts)


def to_pyagrum(net: StaticNetwork) -> Any:
    """A pyAgrum ``BayesNet`` equal to ``net`` (labels, parent order, tables)."""
    gum = _need("pyagrum")
    bn = gum.BayesNet(net.name)
    for n in net.variables:
        var = gum.LabelizedVariable(n, n, 0)
        for label in net.values[n]:
            var.addLabel(label)
        bn.add(var)
    for n in net.variables:
        for p in net.parents[n]:
            bn.addArc(p, n)
    for n in net.variables:
        k = len(net.parents[n])
        arr = np.transpose(np.asarray(net.cpts[n]), list(range(k - 1, -1, -1)) + [k])
        bn.cpt(n)[:] = np.ascontiguousarray(arr)
    return bn


# ---------------------------------------------------------------------- files
def _is_xmlbif(path: Path) -> bool:
    with open(path, "rb") as f:
        head = f.read(4096).removeprefix(b"\xef\xbb\xbf").lstrip()
    return head.startswith(b"<") and b"<BIF" in head.upper()


def _first_error(message: str) -> tuple[str, int | None]:
    """``(message, line)`` of the first ``FILE:LINE: COL : error : TEXT`` of a pyAgrum report."""
    m = re.search(r":(\d+): *\d+ *: *error *: *([^\n]+)", message)
    if m:
        return m.group(2).strip(), int(m.group(1))
    return " ".join(message.split()), None


def _diagnose_bif(path: Path, fallback: str) -> ParseError:
    """A line-numbered ParseError from pyAgrum's parser where it finds one, else ``fallback``."""
    try:
        import pyagrum as gum
    except ImportError:
        return ParseError(fallback, path=str(path))
    if path.suffix.lower() == ".bif":
        try:
            gum.loadBN(str(path))
        except Exception as exc:  # noqa: BLE001 - any parser failure is the diagnosis
            text, line = _first_error(str(exc))
            return ParseError(f"not a readable BIF file: {text}", path=str(path), line=line)
    return ParseError(fallback, path=str(path))


def _line_of(path: Path, variable: str) -> int | None:
    """Line of ``variable``'s probability block (BIF) or definition (XMLBIF), if found."""
    try:
        text = path.read_text(errors="replace")
    except OSError:
        return None
    pattern = rf"probability\s*\(\s*{re.escape(variable)}\b|<FOR>\s*{re.escape(variable)}\s*</FOR>"
    m = re.search(pattern, text)
    return text.count("\n", 0, m.start()) + 1 if m else None


def _read_model(path: Path) -> Any:
    readwrite = _need("pgmpy.readwrite")
    xml = _is_xmlbif(path)
    try:
        if xml:
            model = readwrite.XMLBIFReader(path=str(path)).get_model()
        else:
            model = readwrite.BIFReader(path=str(path)).get_model()
    except Exception as exc:  # noqa: BLE001 - pgmpy raises anything from KeyError to pyparsing errors
        where = getattr(exc, "position", None)  # xml.etree's ParseError: (line, column)
        if xml:
            return ParseError(f"not a readable XMLBIF file: {exc}", path=str(path),
                              line=where[0] if where else None)
        return _diagnose_bif(path, f"not a readable BIF file: {type(exc).__name__}: {exc}")
    if len(model.nodes()) == 0:
        kind = "XMLBIF" if xml else "BIF"
        return (ParseError(f"no variables found in this {kind} file", path=str(path)) if xml
                else _diagnose_bif(path, "no variables found in this BIF file"))
    return model


def _read_file(path: Path) -> StaticNetwork:
    st = path.stat()
    key = (str(path.resolve()), st.st_mtime_ns, st.st_size)
    if key in _READ_CACHE:  # the same object, and the same notes as the first read
        net, caught = _READ_CACHE[key]
        _summarise(path, caught)
        return net
    model = _read_model(path)
    if isinstance(model, ParseError):
        raise model
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            net = from_pgmpy(model, name=path.name.split(".")[0] or path.name)
    except ModelError as exc:
        m = re.search(r"(?:CPT of|variable|CPD of) '([^']+)'", str(exc))
        line = _line_of(path, m.group(1)) if m else None
        raise ParseError(str(exc), path=str(path), line=line) from None
    _summarise(path, caught)
    _READ_CACHE[key] = (net, list(caught))
    return net


def _summarise(path: Path, caught: list) -> None:
    """One warning for the CPTs of a file that were renormalised (bnlearn's tables are rounded)."""
    renorm = [re.match(r"CPT of '([^']+)'", str(w.message)) for w in caught]
    names = [m.group(1) for m in renorm if m]
    worst = [float(x) for w in caught for x in re.findall(r"up to ([0-9.eE+-]+);", str(w.message))]
    if names:
        warnings.warn(f"{path.name}: the CPTs of {len(names)} variables ({', '.join(names[:4])}"
                      f"{', ...' if len(names) > 4 else ''}) had rows off from 1 by up to {max(worst):.2g}; "
                      "renormalised", UserWarning, stacklevel=3)
    for w in caught:
        if not re.match(r"CPT of '", str(w.message)):
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)


def read(source: Any) -> StaticNetwork:
    """A :class:`StaticNetwork` from ``source``: a bundled name (see :func:`bundled_networks`), a
    BIF or XMLBIF file (told apart by content), a pgmpy model, a pyAgrum ``BayesNet``, or a
    ``StaticNetwork`` (returned as is).

    A file that cannot be read raises :class:`qbrl.ParseError` naming the file (and its line when
    the parser reports one). Reading the same unchanged file again returns the same object, so
    the compiled circuits of its queries are reused.
    """
    if isinstance(source, StaticNetwork):
        return source
    if _is_pgmpy(source):
        return from_pgmpy(source)
    if _is_pyagrum(source):
        return from_pyagrum(source)
    if isinstance(source, bytes) or not isinstance(source, (str, os.PathLike)):
        raise TypeError(f"read(source): give a bundled name, a .bif/XMLBIF path, a pgmpy model or a pyAgrum "
                        f"BayesNet, got {type(source).__name__}")
    text = os.fspath(source)
    bundled = bundled_networks()
    if not text.strip():
        raise ValueError(f"read(source): empty name; bundled networks: {', '.join(bundled)}")
    if text in bundled and os.sep not in text and not os.path.exists(text):
        return _read_file(bundled[text])
    path = Path(text)
    if path.is_dir():
        raise IsADirectoryError(21, "is a folder, not a Bayesian network file", text)
    if not path.exists():
        raise FileNotFoundError(2, f"no such file, and no bundled network of that name (bundled: "
                                   f"{', '.join(bundled)})", text)
    return _read_file(path)
