"""Problem files shipped with the package (``qbrl/problems/data``) and where each comes from.

Every file in the data folder is addressable by its *name*: the file name without its format
suffix (``4x3.95.POMDP`` → ``"4x3.95"``, ``tiger-appl.pomdpx`` → ``"tiger-appl"``,
``asia.bif`` → ``"asia"``). The folder's ``SOURCES`` file gives, for every file, its origin and
its terms (a test checks that it describes every shipped file and nothing else).

>>> from qbrl.problems.bundled import bundled_files
>>> f = bundled_files()["4x3.95"]
>>> f.kind, f.path.name
('pomdp', '4x3.95.POMDP')
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from pathlib import Path

__all__ = ["DATA", "KINDS", "BundledFile", "bundled_files", "bundled_file", "file_kind", "sniff", "sources"]

DATA = Path(__file__).resolve().parent / "data"

# suffix (lower case) -> kind; "bif" files are Bayesian networks (qbrl.bn), the rest POMDPs
KINDS = {".pomdp": "pomdp", ".pomdpx": "pomdpx", ".bif": "bif", ".xmlbif": "bif"}


@dataclass(frozen=True)
class BundledFile:
    """One shipped file: its name, format kind, path and the ``SOURCES`` entry's fields."""

    name: str
    kind: str
    path: Path
    origin: str
    terms: str


def file_kind(path: str | Path) -> str | None:
    """The kind of a file by its suffix (``"pomdp"``, ``"pomdpx"``, ``"bif"``), or None."""
    return KINDS.get(Path(path).suffix.lower())


def sources() -> dict[str, dict[str, str]]:
    """``SOURCES`` parsed: blocks of ``key: value`` lines separated by blank lines, each with a
    ``file`` key; a line starting with whitespace continues the previous value."""
    entries: dict[str, dict[str, str]] = {}
    block: dict[str, str] = {}
    key = None
    lines = (DATA / "SOURCES").read_text(encoding="utf-8").splitlines() + [""]
    for n, line in enumerate(lines, 1):
        if line.startswith("#"):
            continue
        if not line.strip():
            if block:
                if "file" not in block:
                    raise RuntimeError(f"{DATA / 'SOURCES'}: block ending at line {n} has no 'file:'")
                entries[block["file"]] = block
            block, key = {}, None
        elif line[0].isspace() and key is not None:
            block[key] += " " + line.strip()
        else:
            key, sep, value = line.partition(":")
            if not sep:
                raise RuntimeError(f"{DATA / 'SOURCES'}: line {n} is not 'key: value': {line!r}")
            key = key.strip()
            block[key] = value.strip()
    return entries


@cache
def bundled_files() -> dict[str, BundledFile]:
    """Every shipped problem file by name, sorted by name."""
    described = sources()
    out = {}
    for path in sorted(DATA.iterdir(), key=lambda p: p.name.lower()):
        kind = file_kind(path)
        if kind is None:
            continue
        entry = described.get(path.name, {})
        name = path.name[: -len(path.suffix)]
        if name.lower() in {n.lower() for n in out}:
            raise RuntimeError(f"two shipped files are both called {name!r} (names ignore the suffix and case): "
                               f"rename one in {DATA}")
        out[name] = BundledFile(name, kind, path, entry.get("origin", ""), entry.get("terms", ""))
    return out


def bundled_file(name: str) -> BundledFile | None:
    """The shipped file called ``name`` (exact, else the one match ignoring case), or None."""
    files = bundled_files()
    if name in files:
        return files[name]
    folded = [f for n, f in files.items() if n.lower() == name.lower()]
    return folded[0] if len(folded) == 1 else None


_XML_PREFIXES = (b"<?", b"<!--", b"<!")


def _skip_xml_preamble(head: bytes) -> bytes:
    """``head`` after a BOM, whitespace, the XML declaration, comments and a DOCTYPE."""
    head = head.removeprefix(b"\xef\xbb\xbf").lstrip()
    while head.startswith(_XML_PREFIXES):
        end = head.find(b"-->") + 3 if head.startswith(b"<!--") else head.find(b">") + 1
        if end <= 0:
            return b""
        head = head[end:].lstrip()
    return head


def sniff(path: str | Path) -> str:
    """The format of an existing file by its content: ``"pomdpx"`` (an XML document whose root is
    ``<pomdpx>``), ``"bif"`` (a BIF text starting with ``network`` or an XMLBIF document), else
    ``"pomdp"`` (anything else is read as a Cassandra file and fails there if it is not one)."""
    with open(path, "rb") as fh:
        head = fh.read(1 << 14)
    body = _skip_xml_preamble(head)
    low = body[:64].lower()
    if low.startswith(b"<pomdpx"):
        return "pomdpx"
    if low.startswith(b"<bif"):
        return "bif"
    text = head.removeprefix(b"\xef\xbb\xbf")
    for line in text.splitlines():
        stripped = line.strip()
        if not stripped or stripped.startswith((b"//", b"#")):
            continue
        return "bif" if stripped.split(b"{")[0].split()[:1] == [b"network"] else "pomdp"
    return "pomdp"
