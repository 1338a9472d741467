"""The journal of a ``qbrl run`` / ``qbrl compare`` with ``--out``: finished episodes survive a kill.

While the command runs, every finished episode is written, atomically (:func:`qbrl.io.write_bytes`:
temporary file, fsync, rename), as one file of ``OUT.partial/`` beside the output; a kill (Ctrl-C,
SIGKILL, a lost machine) therefore leaves only whole episodes on disk, never a torn row. The
folder's ``manifest.json`` records the command's configuration. When every episode is done the
CSV is written atomically and the folder removed.

Rules (those of the sweeps, :mod:`qbrl.experiments.sweeps`):

- ``--resume`` keeps the finished episodes of ``OUT.partial/`` and runs only the others; the
  result equals an uninterrupted run's (timing columns aside), because episode r of every agent
  is a function of (configuration, seed, r) alone. A journal of another configuration is refused
  with the keys that differ. ``--runs`` may grow on resume.
- Without ``--resume``, an existing journal is refused (it names how many episodes it holds)
  unless ``--force`` starts afresh. ``--resume`` of an output that is complete (a kill after the
  CSV was written) runs nothing, says so and succeeds, so a retry loop ends.
- The output is locked for the command's lifetime (:func:`qbrl.io.output_lock`): a second
  process on the same ``--out`` is refused with the holder's pid.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import pickle
import shutil
import types
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..errors import OutputError
from ..io import output_lock, write_bytes, write_text
from ..model import DynamicDecisionNetwork

__all__ = ["EpisodeJournal", "command_config", "journal_path", "network_digest"]

FORMAT = 1


def _proxy(d: dict) -> types.MappingProxyType:
    return types.MappingProxyType(d)


class _Pickler(pickle.Pickler):
    """Pickles the read-only mappings (``MappingProxyType``) of plan records as plain dicts."""

    def reducer_override(self, obj: Any) -> Any:
        if type(obj) is types.MappingProxyType:
            return _proxy, (dict(obj),)
        return NotImplemented


def _dumps(obj: Any) -> bytes:
    buf = io.BytesIO()
    _Pickler(buf, protocol=pickle.HIGHEST_PROTOCOL).dump(obj)
    return buf.getvalue()


def journal_path(out: str | os.PathLike) -> Path:
    """The journal folder of output ``out``: ``OUT.partial`` beside it."""
    p = Path(out)
    return p.with_name(p.name + ".partial")


def network_digest(ddn: DynamicDecisionNetwork) -> str:
    """A digest of the network's variables, parents, CPTs, belief and discount."""
    h = hashlib.sha256()
    for name, v in ddn.variables.items():
        h.update(repr((name, v.role, v.prev, tuple(map(str, v.values)), ddn.parents(name))).encode())
        if v.role != "action" and name not in ddn.states:
            h.update(ddn.cpt(name).tobytes())
    h.update(ddn.initial_belief().tobytes())
    h.update(repr(ddn.discount).encode())
    return h.hexdigest()[:16]


def _plain(value: Any) -> Any:
    return json.loads(json.dumps(value, default=str, sort_keys=True))


def _differences(old: Mapping, new: Mapping) -> list[str]:
    keys = sorted(set(old) | set(new))
    return [f"{k}: {json.dumps(old.get(k), default=str)[:60]} then, {json.dumps(new.get(k), default=str)[:60]} now"
            for k in keys if old.get(k) != new.get(k)]


class EpisodeJournal:
    """The journal of one command writing ``out``; use as a context manager (it holds the lock).

    ``config`` is the configuration as plain data (JSON-able); ``runs`` is not part of it.
    """

    def __init__(self, out: str | os.PathLike, config: Mapping[str, Any], *, resume: bool = False,
                 force: bool = False) -> None:
        self.out = Path(out)
        self.folder = journal_path(self.out)
        self.config = _plain({**config, "format": FORMAT})
        self.resume, self.force = bool(resume), bool(force)
        self._lock = output_lock(self.out)
        self.finished: dict[tuple[str, int], Any] = {}
        self.complete = False  # --resume of an output that was already written: run nothing

    # ------------------------------------------------------------------ lifetime
    def __enter__(self) -> EpisodeJournal:
        self._lock.__enter__()
        try:
            self._open()
        except BaseException:
            self._lock.__exit__(None, None, None)
            raise
        return self

    def __exit__(self, *exc) -> None:
        try:
            if self.folder.is_dir() and not any(self.folder.glob("*.episode")):
                shutil.rmtree(self.folder, ignore_errors=True)  # nothing finished: nothing to resume
        finally:
            self._lock.__exit__(*exc)

    def _open(self) -> None:
        manifest = self.folder / "manifest.json"
        if self.folder.is_dir() and not any(self.folder.glob("*.episode")):
            shutil.rmtree(self.folder)  # a journal without a finished episode holds nothing to keep
        if self.folder.exists() and not self.force:
            if not self.resume:
                n = sum(1 for p in self.folder.glob("*.episode"))
                raise OutputError(f"--out {str(self.out)!r}: {str(self.folder)!r} holds {n} finished episode(s) of an "
                                  "interrupted run; pass --resume to continue it or --force to start afresh")
            self._check_manifest(manifest)
            self.finished = self._read_episodes()
            return
        if self.force and self.folder.exists():
            shutil.rmtree(self.folder)
        if self.resume and self.out.exists() and not self.force:
            self.complete = True  # killed after the CSV was written: nothing is left to do
            return
        self.folder.mkdir()
        write_text(manifest, json.dumps(self.config, indent=1, sort_keys=True) + "\n")

    def _check_manifest(self, manifest: Path) -> None:
        try:
            old = json.loads(manifest.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            raise OutputError(f"{str(self.folder)!r} has no readable manifest.json: not a qbrl journal, or "
                              "damaged; remove it or pass --force") from None
        if old != self.config:
            diff = "; ".join(_differences(old, self.config))
            raise OutputError(f"--resume: {str(self.folder)!r} holds a run of another configuration ({diff}); "
                              "rerun with the same flags, or pass --force to start afresh")

    def _read_episodes(self) -> dict[tuple[str, int], Any]:
        out = {}
        for p in sorted(self.folder.glob("*.episode")):
            try:
                ep = pickle.loads(p.read_bytes())
            except Exception:  # noqa: BLE001 - a damaged file is redone, never trusted
                with contextlib.suppress(OSError):
                    p.unlink()
                continue
            out[(ep.agent, int(ep.run))] = ep
        return out

    # ------------------------------------------------------------------ episodes
    def add(self, episode: Any) -> None:
        """Keep one finished episode (written atomically)."""
        name = hashlib.sha256(episode.agent.encode()).hexdigest()[:12]
        write_bytes(self.folder / f"{name}-{int(episode.run):06d}.episode", _dumps(episode))
        self.finished[(episode.agent, int(episode.run))] = episode

    def done(self) -> None:
        """The output is written: remove the journal."""
        shutil.rmtree(self.folder, ignore_errors=True)


def command_config(command: str, ddn: DynamicDecisionNetwork, agents: Sequence[Any], *, seed: int, steps: int,
                   protocol: str | None = None) -> dict:
    """The configuration a journal checks on resume: command, network (name and digest), every
    agent's name, kind and planner description, protocol, seed and steps."""
    from .. import __version__

    return {
        "command": command, "problem": ddn.name, "network": network_digest(ddn), "protocol": protocol,
        "seed": int(seed), "steps": int(steps), "qbrl": __version__,
        "agents": [{"name": a.name, "kind": a.kind, "planner": a.planner.describe()} for a in agents],
    }
