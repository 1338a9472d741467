"""The files of a sweep: its CSV (one row per step) and the ``FILE.runs.csv`` of per-run wall times.

Reading: :func:`read_rows`, the finished runs of a file (a run is finished when it has one row
per step; truncated and incomplete runs are dropped), :func:`count_finished_runs` and
:func:`sweep_rows`. Writing: whole-file rewrites are atomic (:mod:`qbrl.io`); :class:`_RunWriter`
appends one finished run in one write, flushed and fsynced; :func:`_canonicalise` puts a complete
sweep's files in canonical order. See :mod:`qbrl.experiments.sweeps`.
"""

from __future__ import annotations

import contextlib
import csv
import io
import os
from collections.abc import Iterable, Sequence
from pathlib import Path

from ..io import atomic_write
from .sweep_config import RUN_COLUMNS, SWEEP_COLUMNS, Sweep, SweepConfig

__all__ = ["read_rows", "count_finished_runs", "sweep_rows"]


def read_rows(path: str | os.PathLike) -> list[dict[str, str]]:
    """The rows of a sweep CSV as dicts of strings (no type conversion)."""
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _key(row: dict) -> tuple[str, str, int]:
    return row["config_hash"], str(row["seed"]), int(row["run"])


def _whole_lines(path: Path) -> list[str]:
    """The lines of ``path`` less a last one cut short by a kill mid-write."""
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            lines = fh.read().splitlines(keepends=True)
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not a sweep CSV (not UTF-8 text); use another --out or resume=False") from None
    if lines and not lines[-1].endswith("\n"):
        lines = lines[:-1]  # a kill mid-write: the last line is truncated
    return lines


def _runs_in(rows: Iterable[dict]) -> dict[tuple, list[dict]]:
    """``{(hash, seed, run): rows}`` of the well-formed rows (truncated ones and foreign run indices skipped)."""
    groups: dict[tuple, list[dict]] = {}
    for row in rows:
        if None in row or any(v is None for v in row.values()):
            continue  # malformed (truncated) row
        try:
            groups.setdefault(_key(row), []).append(row)
        except ValueError:
            continue  # a run index that is not a number: not a row we wrote
    return groups


def _is_finished(rows: list[dict]) -> bool:
    """One row per step 0..steps-1, all with the same ``steps``."""
    try:
        steps = int(rows[0]["steps"])
        ts = sorted(int(r["t"]) for r in rows)
    except ValueError:
        return False
    return ts == list(range(steps)) and all(r["steps"] == rows[0]["steps"] for r in rows)


def _finished(path: Path, columns: Sequence[str]) -> dict[tuple, list[dict]]:
    """Every finished run in ``path``: ``{(hash, seed, run): rows}``. A run is finished when it has
    one row per step 0..steps-1 (``steps`` is a column); truncated and incomplete runs are dropped."""
    reader = csv.DictReader(_whole_lines(path))
    if reader.fieldnames is not None and tuple(reader.fieldnames) != tuple(columns):
        raise ValueError(f"{path}: columns differ from a sweep CSV; use a new file or resume=False")
    return {k: rows for k, rows in _runs_in(reader).items() if _is_finished(rows)}


def count_finished_runs(path: str | os.PathLike) -> int:
    """Number of finished runs in a sweep CSV (0 for a file that is not one)."""
    try:
        return len(_finished(Path(path), SWEEP_COLUMNS))
    except (OSError, ValueError):
        return 0


def _wanted(sweep: Sweep) -> set[tuple[str, str, int]]:
    """The ``(hash, seed, run)`` keys of the runs ``sweep`` asks for."""
    return {(c.hash(), str(sweep.seed), r) for c, r in sweep.tasks()}


def sweep_rows(rows: Iterable[dict], sweep: Sweep) -> list[dict]:
    """The rows of ``sweep`` alone (its configurations, seed and run indices)."""
    wanted = _wanted(sweep)
    return [r for r in rows if _key(r) in wanted]


def _load_existing(path: Path, columns: Sequence[str], sweep: Sweep) -> tuple[dict[tuple, list[dict]], dict[tuple, list[dict]]]:
    """Finished runs already in ``path``, split into ``(this sweep's, others)``; incomplete runs dropped."""
    done = _finished(path, columns)
    wanted = _wanted(sweep)
    steps = {c.hash(): c.steps for c in sweep.configs}
    mine = {k: v for k, v in done.items() if k in wanted and int(v[0]["steps"]) == steps[k[0]]}
    others = {k: v for k, v in done.items() if k not in mine}
    return mine, others


def _write(path: Path, columns: Sequence[str], rows: Iterable[dict]) -> None:
    with atomic_write(path, newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(columns))
        w.writeheader()
        w.writerows(rows)


def _runs_path(path: Path) -> Path:
    return path.with_name(path.stem + ".runs.csv")


def _kept_walls(runs_path: Path, kept: dict[tuple, list[dict]]) -> dict[tuple, dict]:
    """The wall-time rows of the runs ``kept`` (none if the sidecar is missing or unreadable)."""
    if runs_path.exists():
        with contextlib.suppress(ValueError, KeyError, csv.Error):
            return {_key(r): r for r in read_rows(runs_path) if _key(r) in kept}
    return {}


def _start_files(path: Path, sweep: Sweep, resume: bool) -> tuple[dict[tuple, list[dict]], dict[tuple, list[dict]]]:
    """Rewrite the sweep CSV and its ``.runs.csv`` with the finished runs kept (``resume`` and the
    file exists; else empty): ``(this sweep's finished runs, other finished runs)``."""
    runs_path = _runs_path(path)
    existing: dict[tuple, list[dict]] = {}
    others: dict[tuple, list[dict]] = {}
    walls: dict[tuple, dict] = {}
    if resume and path.exists():
        existing, others = _load_existing(path, SWEEP_COLUMNS, sweep)
        walls = _kept_walls(runs_path, {**existing, **others})
    _write(path, SWEEP_COLUMNS, (r for rows in (*existing.values(), *others.values()) for r in rows))
    _write(runs_path, RUN_COLUMNS, walls.values())
    return existing, others


class _RunWriter:
    """Appends finished runs to the sweep CSV and its ``.runs.csv``, each in one write, flushed
    and fsynced: a kill leaves a run either whole on disk or absent, never a torn row."""

    def __init__(self, fh, fr, seed: int) -> None:
        self.fh, self.fr, self.seed = fh, fr, seed
        self.buf = io.StringIO()
        self.rows = csv.DictWriter(self.buf, fieldnames=list(SWEEP_COLUMNS))
        self.runs = csv.DictWriter(self.buf, fieldnames=list(RUN_COLUMNS))
        self.written: set[tuple[str, int]] = set()

    def _append(self, fh, writer: csv.DictWriter, rows: list[dict]) -> None:
        self.buf.seek(0)
        self.buf.truncate()
        writer.writerows(rows)
        fh.write(self.buf.getvalue())
        fh.flush()
        os.fsync(fh.fileno())

    def has(self, config: SweepConfig, run: int) -> bool:
        return (config.hash(), int(run)) in self.written

    def write(self, task: tuple[SweepConfig, int], rows: list[dict], wall: float) -> None:
        """The run's wall-time row first, then its rows: a kill between the two leaves a stray
        timing row (dropped on resume, as its run is not finished), never a finished run without
        its timing row."""
        self.written.add((task[0].hash(), int(task[1])))
        if rows:
            r0 = rows[0]
            self._append(self.fr, self.runs, [{"config_hash": r0["config_hash"], "label": r0["label"],
                                               "seed": self.seed, "run": r0["run"], "steps": len(rows),
                                               "wall_s": f"{wall:.4f}"}])
        self._append(self.fh, self.rows, rows)


def _canonicalise(path: Path, runs_path: Path, sweep: Sweep) -> None:
    """Rewrite both files in canonical order: this sweep's rows by configuration order, run, t;
    then kept rows of other seeds, runs or configurations by (hash, seed, run, t)."""
    order = {c.hash(): i for i, c in enumerate(sweep.configs)}
    wanted = _wanted(sweep)

    def key(r):
        if _key(r) in wanted:
            return (0, order[r["config_hash"]], "", int(r["run"]), int(r.get("t", 0)))
        return (1, 0, f"{r['config_hash']}/{int(r['seed']):012d}", int(r["run"]), int(r.get("t", 0)))

    rows = read_rows(path)
    rows.sort(key=key)
    _write(path, SWEEP_COLUMNS, rows)
    runs = read_rows(runs_path)
    runs.sort(key=key)
    _write(runs_path, RUN_COLUMNS, runs)
