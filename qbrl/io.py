"""Outputs that are never half-written: atomic file writes and output paths checked before work.

Rule (one for every qbrl output): a file is written to a temporary file in the same folder, flushed
and fsynced, then moved over the target with :func:`os.replace` — a reader (or a Ctrl-C) sees the
old file or the complete new one, never a truncated one. An existing output file is refused
unless ``force=True`` (``--force`` on the command line); :func:`check_output_file` and
:func:`check_output_dir` run these checks before any work starts.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO

from .errors import OutputError

__all__ = ["atomic_write", "write_text", "write_bytes", "check_output_file", "check_output_dir"]


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "w", *, newline: str | None = None,
                 encoding: str | None = "utf-8") -> Iterator[IO]:
    """``with atomic_write(path) as fh: ...`` writes ``path`` all at once on success; on any
    exception (KeyboardInterrupt included) the temporary file is removed and ``path`` is untouched."""
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_write mode must be 'w' or 'wb', got {mode!r}")
    target = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent or ".")
    try:
        kw = {} if "b" in mode else {"newline": newline, "encoding": encoding}
        with os.fdopen(fd, mode, **kw) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        if target.exists():  # keep the old file's permissions
            with contextlib.suppress(OSError):
                os.chmod(tmp, target.stat().st_mode & 0o7777)
        else:
            mask = os.umask(0)
            os.umask(mask)
            os.chmod(tmp, 0o666 & ~mask)
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def write_text(path: str | os.PathLike, text: str) -> None:
    """Atomically replace ``path`` with ``text`` (UTF-8)."""
    with atomic_write(path) as fh:
        fh.write(text)


def write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Atomically replace ``path`` with ``data``."""
    with atomic_write(path, "wb") as fh:
        fh.write(data)


def _writable_dir(d: Path, what: str, flag: str) -> None:
    if not d.exists():
        raise OutputError(f"{flag} {what}: folder {str(d)!r} does not exist")
    if not d.is_dir():
        raise OutputError(f"{flag} {what}: {str(d)!r} is not a folder")
    if not os.access(d, os.W_OK | os.X_OK):
        raise OutputError(f"{flag} {what}: no permission to write in {str(d)!r}")


def check_output_file(path: str | os.PathLike, *, force: bool = False, flag: str = "--out") -> Path:
    """Check that ``path`` can be written as a file: its folder exists and is writable, it is not
    a folder, and it does not exist yet unless ``force``. Raises :class:`qbrl.errors.OutputError`."""
    p = Path(path)
    if str(path) == "" or p.name in ("", ".", ".."):
        raise OutputError(f"{flag}: {str(path)!r} is not a file name")
    if p.is_dir():
        raise OutputError(f"{flag} {str(p)!r} is a folder; give a file name")
    _writable_dir(p.parent if str(p.parent) else Path("."), str(p), flag)
    if p.exists():
        if not force:
            raise OutputError(f"{flag} {str(p)!r} exists; pass --force to replace it")
        if not os.access(p, os.W_OK):
            raise OutputError(f"{flag} {str(p)!r}: no permission to replace it")
    return p


def check_output_dir(path: str | os.PathLike, *, flag: str = "--out", create: bool = True) -> Path:
    """Check that ``path`` is (or, with ``create``, can become) a writable folder; create it.
    Raises :class:`qbrl.errors.OutputError` for a file in the way, a missing parent or no permission."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise OutputError(f"{flag} {str(p)!r} is a file; give a folder")
    if not p.exists():
        parent = p.parent if str(p.parent) else Path(".")
        anc = parent
        while not anc.exists() and anc != anc.parent:
            anc = anc.parent
        if not anc.is_dir():
            raise OutputError(f"{flag} {str(p)!r}: {str(anc)!r} is a file, not a folder")
        if not os.access(anc, os.W_OK | os.X_OK):
            raise OutputError(f"{flag} {str(p)!r}: no permission to create it in {str(anc)!r}")
        if not create:
            return p
        try:
            p.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"{flag} {str(p)!r}: cannot create the folder ({exc.strerror})") from None
    if not os.access(p, os.W_OK | os.X_OK):
        raise OutputError(f"{flag} {str(p)!r}: no permission to write in it")
    return p
