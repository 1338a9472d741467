"""Outputs that are never half-written: atomic file writes and output paths checked before work.

Rule (one for every qbrl output): a file is written to a temporary file in the same folder, flushed
and fsynced, then moved over the target with :func:`os.replace` — a reader (or a Ctrl-C) sees the
old file or the complete new one, never a truncated one. An existing output file is refused
unless ``force=True`` (``--force`` on the command line); :func:`check_output_file` and
:func:`check_output_dir` run these checks before any work starts.
"""

from __future__ import annotations

import contextlib
import errno
import math
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO

from .errors import OutputError

__all__ = ["atomic_write", "write_text", "write_bytes", "save_figure", "check_output_file", "check_output_dir",
           "output_lock", "clean_stale_temps", "json_default"]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


def clean_stale_temps(target: str | os.PathLike) -> list[Path]:
    """Remove the temporary files that :func:`atomic_write` left for ``target`` when its process was
    killed (``.NAME.PID.XXXX.tmp`` whose PID is no longer running); returns what was removed. Files
    of a live process, and files of other names, are never touched."""
    t = Path(target)
    folder = t.parent if str(t.parent) else Path(".")
    removed = []
    prefix = f".{t.name}."
    with contextlib.suppress(OSError):
        for p in folder.iterdir():
            n = p.name
            if not (n.startswith(prefix) and n.endswith(".tmp")):
                continue
            pid = n[len(prefix):].split(".", 1)[0]
            if pid.isdigit() and not _alive(int(pid)):
                with contextlib.suppress(OSError):
                    p.unlink()
                    removed.append(p)
    return removed


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "w", *, newline: str | None = None,
                 encoding: str | None = "utf-8") -> Iterator[IO]:
    """``with atomic_write(path) as fh: ...`` writes ``path`` all at once on success; on any
    exception (KeyboardInterrupt included) the temporary file is removed and ``path`` is untouched."""
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_write mode must be 'w' or 'wb', got {mode!r}")
    target = Path(path)
    clean_stale_temps(target)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.{os.getpid()}.", suffix=".tmp", dir=target.parent or ".")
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
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError) and exc.errno in _DISK_FULL:
            kept = "the previous file is unchanged" if target.exists() else "nothing was written"
            raise OutputError(f"cannot write {str(target)!r}: {exc.strerror}; {kept}") from exc
        raise


_DISK_FULL = {errno.ENOSPC, errno.EFBIG, getattr(errno, "EDQUOT", errno.ENOSPC)}


def write_text(path: str | os.PathLike, text: str) -> None:
    """Atomically replace ``path`` with ``text`` (UTF-8)."""
    with atomic_write(path) as fh:
        fh.write(text)


def write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Atomically replace ``path`` with ``data``."""
    with atomic_write(path, "wb") as fh:
        fh.write(data)


def save_figure(fig, path: str | os.PathLike, **savefig_options) -> Path:
    """Save a Matplotlib figure atomically (the format from the suffix, PNG by default)."""
    target = Path(path)
    fmt = savefig_options.pop("format", None) or (target.suffix[1:].lower() or "png")
    with atomic_write(target, "wb") as fh:
        fig.savefig(fh, format=fmt, **savefig_options)
    return target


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
    folder = p.parent if str(p.parent) else Path(".")
    _writable_dir(folder, str(p), flag)
    if p.exists():
        if not force:
            raise OutputError(f"{flag} {str(p)!r} exists; pass --force to replace it")
        if not os.access(p, os.W_OK):
            raise OutputError(f"{flag} {str(p)!r}: no permission to replace it")
    _probe(folder, p.name, f"{flag} {str(p)!r}")
    return p


def check_output_dir(path: str | os.PathLike, *, flag: str = "--out", create: bool = True) -> Path:
    """Check that ``path`` is (or, with ``create``, can become) a writable folder; create it.
    Raises :class:`qbrl.errors.OutputError` for a file in the way, a missing parent or no permission."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise OutputError(f"{flag} {str(p)!r} is a file; give a folder")
    if not p.exists():
        anc = _creatable_in(p, flag)
        if not create:
            _probe(anc, p.name, f"{flag} {str(p)!r}")
            return p
        _make_dir(p, anc, flag)
    if not os.access(p, os.W_OK | os.X_OK):
        raise OutputError(f"{flag} {str(p)!r}: no permission to write in it")
    _probe(p, "qbrl-probe", f"{flag} {str(p)!r}")
    return p


def _creatable_in(p: Path, flag: str) -> Path:
    """The nearest existing ancestor of the missing folder ``p``, checked to be a folder we may
    write in (where ``p`` would be created)."""
    anc = p.parent if str(p.parent) else Path(".")
    while not anc.exists() and anc != anc.parent:
        anc = anc.parent
    if not anc.is_dir():
        raise OutputError(f"{flag} {str(p)!r}: {str(anc)!r} is a file, not a folder")
    if not os.access(anc, os.W_OK | os.X_OK):
        raise OutputError(f"{flag} {str(p)!r}: no permission to create it in {str(anc)!r}")
    return anc


def _make_dir(p: Path, anc: Path, flag: str) -> None:
    """Create folder ``p`` (and its missing parents, below ``anc``)."""
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        why = "it accepts no new folders" if isinstance(exc, FileNotFoundError) else exc.strerror
        raise OutputError(f"{flag} {str(p)!r}: cannot create the folder in {str(anc)!r} ({why})") from None


def _probe(folder: Path, name: str, what: str) -> None:
    """Create and remove a temporary file in ``folder``, named as :func:`atomic_write` names its
    own: permission bits and :func:`os.access` say yes where the real write fails (``/proc``, a
    read-only mount, root on a network share, a name too long for the temporary file)."""
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{name}.{os.getpid()}.", suffix=".tmp", dir=folder)
    except OSError as exc:
        why = "it accepts no new files" if isinstance(exc, FileNotFoundError) else exc.strerror
        raise OutputError(f"{what}: cannot write a file in {str(folder)!r} ({why})") from None
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(tmp)


@contextlib.contextmanager
def output_lock(path: str | os.PathLike) -> Iterator[Path]:
    """Hold an exclusive lock on output ``path`` (a file or a folder) for a command's lifetime:
    ``.NAME.lock`` beside it, locked with ``flock`` and holding our pid. A second process on the
    same output gets :class:`qbrl.errors.OutputError` naming the holder's pid; the lock dies with
    its process (a SIGKILL leaves no stale lock). Without ``fcntl`` (Windows) it does nothing."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not on Linux/macOS
        yield Path(path)
        return
    p = Path(path)
    lock = p.with_name(f".{p.name}.lock")
    while True:
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError as exc:
            raise OutputError(f"cannot lock {str(p)!r}: {exc.strerror} ({str(lock)!r})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            raise OutputError(f"{str(p)!r} is being written by another qbrl process (pid {holder}); wait for it "
                              "to finish or choose another output") from None
        try:
            same = os.fstat(fd).st_ino == os.stat(lock).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)  # the holder removed the file between our open and flock: take the new one
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield lock
    finally:
        with contextlib.suppress(OSError):
            os.unlink(lock)
        os.close(fd)


def json_default(x):
    """``json.dumps(..., default=json_default)`` for the numbers of qbrl's JSON outputs: a non-finite
    float is ``null``, a numpy scalar its Python value; anything else is not serialisable."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    import numpy as np  # only when a value needs it: the CLI's parser imports no numpy

    if isinstance(x, np.generic):
        return x.item()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")
