#!/usr/bin/env python
"""The long fault run (issue 20): real qbrl commands in subprocesses, faults injected, outcomes measured.

1. SIGKILL at seeded-random moments of ``qbrl run``, ``qbrl compare``, ``qbrl reproduce`` and
   ``qbrl advantage``. Each command first runs once uninterrupted (the reference, wall time T);
   then each kill starts it afresh (its own session) and SIGKILLs the whole process group (workers
   too) at a moment uniform in (0.05·T, 0.95·T). Before resuming, every file under the output is
   scanned: CSVs for torn lines (a last byte that is not a newline, a row whose field count
   differs from the header), JSON Lines for torn lines, JSON files that do not parse, journal
   episodes that do not unpickle, truncated PNGs, and the finished rows/episodes on disk are
   counted. The command is then resumed (``--resume`` for run/compare, the same command for the
   sweeps) and compared with the reference: rows equal (timing columns aside: names ending in
   ``_s`` or containing ``wall``), every row on disk before the resume present in the final file,
   no ``.*.tmp`` or ``.*.lock`` left. Uniform moments rarely land in the short windows that matter,
   so (not with ``--quick``) some kills are aimed too: run/compare as soon as F.csv exists (the
   process not yet gone), the sweeps at their first append (three times) and at half their rows.
2. A lost worker: ``qbrl reproduce`` on its local process pool has one pool worker SIGKILLed once
   the sweep CSV holds rows; and (not with ``--quick``) the same on a ``distributed.LocalCluster``
   of two worker processes whose nanny restarts the killed one. The command must exit 0 with the
   reference rows.
3. Disk faults: a file-size limit (RLIMIT_FSIZE) and a full 96 KiB tmpfs during
   ``qbrl compare --out F.csv --force`` over an existing F.csv (exit 2, one stderr line, the old
   file byte-identical, no temporary file left); a second process on the same output while the
   first runs (``compare --out`` and ``reproduce --out``): refused, exit 2, naming the first's pid.
4. Memory: ``scripts/bench_memory.py --json`` when that script exists.

Every number in the JSON is measured by this run; nothing is assumed. Progress goes to stderr.
``--quick`` is a smoke test (1 kill per command, lighter commands, no Dask, no memory run).

    nice -n 5 python scripts/chaos.py --json docs/bench/chaos.json
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import csv
import io
import json
import os
import pickle
import platform
import random
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PNG_END = b"IEND\xaeB`\x82"
_T0 = time.monotonic()
_LIVE: list[subprocess.Popen] = []  # every command started, killed on the way out


# ---------------------------------------------------------------------------------------------- pure helpers
def is_timing(column: str) -> bool:
    """A timing column: its values differ between equal runs (``*_s``, ``*wall*``)."""
    return column.endswith("_s") or "wall" in column


def scan_csv(path: str | os.PathLike) -> dict:
    """Torn lines of a CSV: the last record when the file does not end in ``\\n``, and every record
    whose field count differs from the header's. Returns ``{"rows": intact data rows as dicts,
    "header": [...], "torn": [line numbers], "torn_lines": n, "empty": bool}``."""
    data = Path(path).read_bytes()
    text = data.decode("utf-8", errors="replace")
    if not text:
        return {"rows": [], "header": [], "torn": [], "torn_lines": 0, "empty": True}
    complete = text.endswith("\n")
    reader = csv.reader(io.StringIO(text, newline=""))
    records, starts, line = [], [], 1
    for rec in reader:
        records.append(rec)
        starts.append(line)
        line = reader.line_num + 1
    torn: list[int] = []
    if not complete:
        torn.append(starts[-1])
    header = records[0] if records else []
    if torn and len(records) == 1:  # a header cut short: nothing else to read
        return {"rows": [], "header": header, "torn": torn, "torn_lines": 1, "empty": False}
    rows = []
    for i, rec in enumerate(records[1:], start=1):
        if starts[i] in torn:
            continue
        if len(rec) != len(header):
            torn.append(starts[i])
            continue
        rows.append(dict(zip(header, rec)))
    return {"rows": rows, "header": header, "torn": sorted(torn), "torn_lines": len(torn), "empty": False}


def scan_jsonl(path: str | os.PathLike) -> int:
    """Torn lines of a JSON Lines file: a last line without ``\\n`` or a line that does not parse."""
    text = Path(path).read_bytes().decode("utf-8", errors="replace")
    if not text:
        return 0
    lines = text.splitlines(keepends=True)
    bad = 0
    for i, ln in enumerate(lines):
        if i == len(lines) - 1 and not ln.endswith("\n"):
            bad += 1
            continue
        if ln.strip():
            try:
                json.loads(ln)
            except ValueError:
                bad += 1
    return bad


def json_ok(path: str | os.PathLike) -> bool:
    try:
        json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return True


def png_ok(path: str | os.PathLike) -> bool:
    """A whole PNG: the signature at the start, the IEND chunk at the end."""
    data = Path(path).read_bytes()
    return data.startswith(b"\x89PNG\r\n\x1a\n") and data.endswith(PNG_END)


def episode_ok(path: str | os.PathLike) -> bool:
    try:
        pickle.loads(Path(path).read_bytes())
    except Exception:  # noqa: BLE001 - any failure to load is a damaged episode
        return False
    return True


def comparable(rows: Iterable[dict]) -> list[tuple]:
    """Rows as hashable tuples without their timing columns (see :func:`is_timing`)."""
    return [tuple((k, v) for k, v in r.items() if not is_timing(k)) for r in rows]


def compare_rows(reference: Sequence[dict], final: Sequence[dict]) -> dict:
    """Equal rows in the same order, timing columns aside; where they differ, say how."""
    a, b = comparable(reference), comparable(final)
    out = {"equal": a == b, "reference_rows": len(a), "final_rows": len(b)}
    if a != b:
        diff = [i for i, (x, y) in enumerate(zip(a, b)) if x != y]
        out["rows_differing"] = len(diff) + abs(len(a) - len(b))
        if diff:
            i = diff[0]
            cols = [k for (k, v), (k2, v2) in zip(a[i], b[i]) if v != v2 or k != k2]
            out["first_difference"] = {"row": i, "columns": cols[:12]}
        ca, cb = collections.Counter(a), collections.Counter(b)
        missing, extra = list((ca - cb).elements()), list((cb - ca).elements())
        out["missing_rows"], out["extra_rows"] = len(missing), len(extra)  # as sets of rows, order aside
        if missing:
            out["missing_examples"] = [dict(r) for r in missing[:3]]
        if extra:
            out["extra_examples"] = [dict(r) for r in extra[:3]]
    return out


def lost_rows(before: Iterable[dict], final: Iterable[dict]) -> int:
    """Rows on disk before the resume (timing aside) that the final file does not hold (multiset)."""
    have = collections.Counter(comparable(final))
    lost = 0
    for r in comparable(before):
        if have[r] > 0:
            have[r] -= 1
        else:
            lost += 1
    return lost


def finished_runs(rows: Iterable[dict]) -> int:
    """Runs of a sweep CSV with one row per step 0..steps-1."""
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r.get("config_hash"), r.get("seed"), r.get("run")), []).append(r)
    n = 0
    for rs in groups.values():
        try:
            if sorted(int(r["t"]) for r in rs) == list(range(int(rs[0]["steps"]))):
                n += 1
        except (KeyError, ValueError):
            continue
    return n


def stale_files(root: str | os.PathLike) -> list[str]:
    """Temporary files (``.*.tmp``) and lock files (``.*.lock``) under ``root``, relative paths."""
    root = Path(root)
    return sorted(str(p.relative_to(root)) for p in root.rglob(".*")
                  if p.is_file() and (p.name.endswith(".tmp") or p.name.endswith(".lock")))


def scan_outputs(root: str | os.PathLike) -> dict:
    """Every file under ``root``: torn lines of CSV and JSONL files, JSON files that do not parse,
    journal episodes that do not unpickle, truncated PNGs, and the stale temporary/lock files."""
    root = Path(root)
    out = {"torn_lines": 0, "torn_files": {}, "bad_json": [], "bad_episodes": [], "bad_png": [],
           "episodes": 0, "csv_rows": {}, "stale": stale_files(root)}
    for p in sorted(root.rglob("*")):
        if not p.is_file() or p.name.startswith("."):
            continue
        rel = str(p.relative_to(root))
        if p.suffix == ".csv":
            s = scan_csv(p)
            out["csv_rows"][rel] = len(s["rows"])
            if s["torn_lines"]:
                out["torn_files"][rel] = s["torn"]
                out["torn_lines"] += s["torn_lines"]
        elif p.suffix == ".jsonl":
            n = scan_jsonl(p)
            if n:
                out["torn_files"][rel] = n
                out["torn_lines"] += n
        elif p.suffix == ".json" and not json_ok(p):
            out["bad_json"].append(rel)
        elif p.suffix == ".episode":
            if episode_ok(p):
                out["episodes"] += 1
            else:
                out["bad_episodes"].append(rel)
        elif p.suffix == ".png" and not png_ok(p):
            out["bad_png"].append(rel)
    return out


def read_csv(path: str | os.PathLike) -> list[dict]:
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def journal_rows(folder: Path, problem: str) -> list[dict]:
    """The CSV rows the finished episodes of a ``--out`` journal stand for, formatted as
    ``qbrl run/compare --out`` writes them (damaged episodes are skipped; they are counted apart)."""
    from qbrl.experiments import STEP_COLUMNS, step_rows
    from qbrl.problems import load

    if not folder.is_dir():
        return []
    ddn = load(problem)
    buf = io.StringIO(newline="")
    w = csv.DictWriter(buf, fieldnames=list(STEP_COLUMNS))
    w.writeheader()
    for p in sorted(folder.glob("*.episode")):
        try:
            ep = pickle.loads(p.read_bytes())
        except Exception:  # noqa: BLE001 - counted by scan_outputs
            continue
        w.writerows(step_rows(ddn, ep))
    return list(csv.DictReader(io.StringIO(buf.getvalue(), newline="")))


def spread(total: int, names: Sequence[str]) -> dict[str, int]:
    """``total`` kills spread evenly over ``names`` (the first ones take the remainder)."""
    q, r = divmod(int(total), len(names))
    return {n: q + (1 if i < r else 0) for i, n in enumerate(names)}


# ---------------------------------------------------------------------------------------------- processes
def say(msg: str) -> None:
    print(f"[chaos +{time.monotonic() - _T0:6.0f}s] {msg}", file=sys.stderr, flush=True)


def qbrl_argv(argv: Sequence[str]) -> list[str]:
    return [sys.executable, "-m", "qbrl.cli", *argv]


def start(argv: Sequence[str], cwd: Path, log: Path, *, preexec: Callable[[], None] | None = None) -> subprocess.Popen:
    """Start ``qbrl ARGV`` in its own session (so its whole process group can be killed)."""
    log.parent.mkdir(parents=True, exist_ok=True)
    with open(log.with_suffix(".out"), "w") as fo, open(log.with_suffix(".err"), "w") as fe:
        proc = subprocess.Popen(qbrl_argv(argv), cwd=cwd, stdout=fo, stderr=fe, stdin=subprocess.DEVNULL,
                                start_new_session=True, preexec_fn=preexec)
    proc.log = log  # type: ignore[attr-defined]
    proc.t0 = time.monotonic()  # type: ignore[attr-defined]
    _LIVE.append(proc)
    return proc


def stderr_of(proc: subprocess.Popen) -> str:
    return proc.log.with_suffix(".err").read_text(errors="replace")  # type: ignore[attr-defined]


def group_alive(pgid: int) -> int:
    """Processes of group ``pgid`` still running (zombies not counted)."""
    n = 0
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
        except OSError:
            continue
        rest = text[text.rfind(")") + 2:].split()
        if len(rest) > 2 and int(rest[2]) == pgid and rest[0] not in ("Z", "X"):
            n += 1
    return n


def kill_group(proc: subprocess.Popen) -> int:
    """SIGKILL ``proc``'s whole process group; wait for it; returns the survivors (0 expected)."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(timeout=30)
    deadline = time.monotonic() + 10
    while group_alive(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    return group_alive(proc.pid)


def finish(proc: subprocess.Popen, timeout: float) -> dict:
    """Wait for ``proc``; a command past ``timeout`` is a hang: its group is killed and recorded."""
    try:
        rc = proc.wait(timeout=timeout)
        hang = False
    except subprocess.TimeoutExpired:
        kill_group(proc)
        rc, hang = proc.returncode, True
    wall = time.monotonic() - proc.t0  # type: ignore[attr-defined]
    if proc in _LIVE:
        _LIVE.remove(proc)
    err = stderr_of(proc)
    return {"rc": rc, "wall_s": round(wall, 2), "hang": hang, "stderr_lines": err.count("\n"),
            "stderr_tail": err.strip().splitlines()[-3:] if err.strip() else []}


def run_to_end(argv: Sequence[str], cwd: Path, log: Path, timeout: float, **kw) -> dict:
    return finish(start(argv, cwd, log, **kw), timeout)


def children(pid: int) -> list[int]:
    """``pid``'s child processes: ``/proc/PID/task/*/children`` where the kernel has it, else the
    ``ppid`` field of every ``/proc/*/stat`` (as ``ps --ppid`` reads it)."""
    files = list(Path(f"/proc/{pid}/task").glob("*/children"))
    out: set[int] = set()
    for f in files:
        with contextlib.suppress(OSError, ValueError):
            out.update(int(x) for x in f.read_text().split())
    if not files:
        for stat in Path("/proc").glob("[0-9]*/stat"):
            with contextlib.suppress(OSError, ValueError, IndexError):
                text = stat.read_text()
                if int(text[text.rfind(")") + 2:].split()[1]) == pid:
                    out.add(int(stat.parent.name))
    return sorted(out)


def cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def pool_workers(pid: int) -> list[int]:
    """The process-pool workers among ``pid``'s children (not multiprocessing's resource tracker)."""
    return [c for c in children(pid) if "spawn_main" in cmdline(c) and "resource_tracker" not in cmdline(c)]


def data_rows(path: Path) -> int:
    try:
        return len(scan_csv(path)["rows"])
    except OSError:
        return 0


# ---------------------------------------------------------------------------------------------- commands
@dataclass(frozen=True)
class Command:
    name: str
    argv: tuple[str, ...]  # without --out
    out: str  # "F.csv" (a file, journalled) or "DIR" (a sweep folder)
    files: tuple[str, ...]  # compared with the reference: the main CSV, then its sidecar
    resume: tuple[str, ...] = ()
    problem: str | None = None  # for the journal's rows
    extra: dict = field(default_factory=dict)

    @property
    def journalled(self) -> bool:
        return self.out.endswith(".csv")

    def command(self, *more: str) -> list[str]:
        return [*self.argv, "--out", self.out, *more]


def commands(quick: bool) -> list[Command]:
    np_ = ("--no-progress",)
    if quick:
        run = ("run", "tiger", "--agent", "quantum", "--backend", "aer", "--runs", "3", "--steps", "4")
        cmp_ = ("compare", "tiger", "--agents", "classical,quantum", "--backend", "ideal", "--runs", "4", "--steps", "6")
        rep = ("reproduce", "--quick", "--problems", "tiger", "--no-figures")
        adv = ("advantage", "--quick", "--suite", "tiger", "--aer-problems", "none", "--no-figures")
    else:
        run = ("run", "tiger", "--agent", "quantum", "--backend", "aer", "--runs", "6", "--steps", "6")
        cmp_ = ("compare", "tiger", "--agents", "classical,quantum", "--backend", "ideal", "--runs", "6", "--steps", "8")
        rep = ("reproduce", "--quick")
        adv = ("advantage", "--quick")
    return [
        Command("run", run + np_, "F.csv", ("F.csv",), ("--resume",), "tiger"),
        Command("compare", cmp_ + np_, "F.csv", ("F.csv",), ("--resume",), "tiger"),
        Command("reproduce", rep + np_, "DIR", ("DIR/sweep.csv", "DIR/sweep.runs.csv")),
        Command("advantage", adv + np_, "DIR", ("DIR/advantage.csv", "DIR/advantage.runs.csv")),
    ]


def compare_files(cmd: Command, ref_dir: Path, wd: Path) -> dict:
    out: dict = {"equal": True, "files": {}}
    for rel in cmd.files:
        a, b = ref_dir / rel, wd / rel
        if not b.exists():
            out["files"][rel] = {"equal": False, "missing": True}
            out["equal"] = False
            continue
        c = compare_rows(read_csv(a), read_csv(b))
        out["files"][rel] = c
        out["equal"] = out["equal"] and c["equal"]
    return out


def rows_on_disk(cmd: Command, wd: Path) -> tuple[dict[str, list[dict]], dict]:
    """The intact rows on disk now, per compared file, and the counts of finished work."""
    rows: dict[str, list[dict]] = {}
    if cmd.journalled:
        from qbrl.experiments.journal import journal_path

        part = journal_path(wd / cmd.out)
        rows[cmd.files[0]] = journal_rows(part, cmd.problem or "tiger")
        if (wd / cmd.out).exists():  # killed between the CSV's rename and the journal's removal:
            done = scan_csv(wd / cmd.out)["rows"]  # the journal's episodes are in the CSV too; count each row once
            have = {(r["agent"], r["run"], r["t"]) for r in done}
            rows[cmd.files[0]] = done + [r for r in rows[cmd.files[0]] if (r["agent"], r["run"], r["t"]) not in have]
        eps = sum(1 for _ in part.glob("*.episode")) if part.is_dir() else 0
        return rows, {"episodes": eps, "rows": len(rows[cmd.files[0]]), "out_exists": (wd / cmd.out).exists()}
    for rel in cmd.files:
        p = wd / rel
        rows[rel] = scan_csv(p)["rows"] if p.exists() else []
    main = rows[cmd.files[0]]
    return rows, {"runs": finished_runs(main), "rows": len(main),
                  "sidecar_rows": len(rows[cmd.files[1]]) if len(cmd.files) > 1 else None}


def phase(cmd: Command, counts: dict, ref: dict) -> str:
    """Where the kill landed, read from the disk: before any finished work, mid-work, or after it
    (run/compare: the CSV written; sweeps: every run in the CSV, the table or figures being made)."""
    if cmd.journalled:
        if counts["out_exists"]:
            return "after the CSV was written"
        return "mid-run" if counts["episodes"] else "before the first episode"
    total = ref["runs"]
    if counts["runs"] >= total:
        return "after the sweep"
    return "mid-sweep" if counts["rows"] else "before the first run"


def reference(cmd: Command, root: Path) -> dict:
    wd = root / f"{cmd.name}-reference"
    wd.mkdir()
    say(f"{cmd.name}: reference run: qbrl {' '.join(cmd.command())}")
    proc = start(cmd.command(), wd, root / "logs" / f"{cmd.name}-reference")
    done_at = None  # run/compare: when the CSV is written and the journal gone (the process still exits after)
    if cmd.journalled:
        from qbrl.experiments.journal import journal_path

        while proc.poll() is None and time.monotonic() - proc.t0 < 900:  # type: ignore[attr-defined]
            if done_at is None and (wd / cmd.out).exists() and not journal_path(wd / cmd.out).exists():
                done_at = time.monotonic() - proc.t0  # type: ignore[attr-defined]
            time.sleep(0.01)
    res = finish(proc, 900)
    res["output_complete_at_s"] = None if done_at is None else round(done_at, 2)
    res["dir"] = wd
    res["rows"] = {rel: len(read_csv(wd / rel)) if (wd / rel).exists() else None for rel in cmd.files}
    res["runs"] = finished_runs(read_csv(wd / cmd.files[0])) if (wd / cmd.files[0]).exists() else None
    res["stale"] = stale_files(wd)
    say(f"{cmd.name}: reference rc={res['rc']} wall {res['wall_s']} s, rows {res['rows']}")
    return res


def kill_trial(cmd: Command, ref: dict, moment: float | None, root: Path, i: int, *,
               until_rows: int | None = None, until_file: str | None = None) -> dict:
    """One kill: at ``moment`` seconds after the start, or as soon as the sweep CSV holds
    ``until_rows`` rows, or as soon as ``until_file`` exists; then scan, resume, compare."""
    tag = (f"rows{until_rows}-kill{i}" if until_rows is not None else f"file-kill{i}" if until_file else f"kill{i}")
    wd = root / f"{cmd.name}-{tag}"
    wd.mkdir()
    log = root / "logs" / f"{cmd.name}-{tag}"
    T = ref["wall_s"]
    rec: dict = {"command": cmd.name, "argv": cmd.command(), "trial": i,
                 "moment_s": None if moment is None else round(moment, 2), "reference_wall_s": T}
    if until_rows is not None:
        rec["trigger"] = f"as soon as {cmd.files[0]} held >= {until_rows} rows"
    if until_file is not None:
        rec["trigger"] = f"as soon as {until_file} existed"
    proc = start(cmd.command(), wd, log)
    if until_rows == 1:  # the first append: a tight stat loop, so the kill lands within its fsync
        rec["trigger"] += " (the file grew past its header: a stat loop, no sleep)"
        with open(ref["dir"] / cmd.files[0], "rb") as fh:
            header = len(fh.readline())
        target, k = wd / cmd.files[0], 0
        while True:
            try:
                if os.stat(target).st_size > header:
                    break
            except FileNotFoundError:
                pass
            k += 1
            if k % 2000 == 0 and proc.poll() is not None:
                break
    while proc.poll() is None and until_rows != 1:
        if moment is not None and time.monotonic() - proc.t0 >= moment:  # type: ignore[attr-defined]
            break
        if until_rows is not None and data_rows(wd / cmd.files[0]) >= until_rows:
            break
        if until_file is not None and (wd / until_file).exists():
            break
        time.sleep(0.005)
    if proc.poll() is None:
        rec["killed_at_s"] = round(time.monotonic() - proc.t0, 2)  # type: ignore[attr-defined]
        rec["group_survivors"] = kill_group(proc)
        rec["killed"] = True
        _LIVE.remove(proc)
    else:
        rec["killed"] = False
        rec["finished_first"] = finish(proc, 10)
    scan = scan_outputs(wd)
    before, counts = rows_on_disk(cmd, wd)
    rec["phase"] = phase(cmd, counts, ref)
    rec.update(torn_lines=scan["torn_lines"], torn_files=scan["torn_files"], bad_json=scan["bad_json"],
               bad_episodes=scan["bad_episodes"], bad_png=scan["bad_png"],
               stale_before_resume=scan["stale"], finished_before_resume=counts)
    if rec["killed"]:
        res = run_to_end(cmd.command(*cmd.resume), wd, log.with_name(log.name + "-resume"), timeout=max(600, 6 * T))
        rec.update(resume_rc=res["rc"], resume_wall_s=res["wall_s"], resume_hang=res["hang"])
        if res["rc"] != 0:
            rec["resume_stderr"] = res["stderr_tail"]
        complete = any("is complete" in line for line in res["stderr_tail"])
        rec["resume_outcome"] = ("ok" if res["rc"] == 0 else "hang" if res["hang"] else
                                 "refused: the output was already complete" if res["rc"] == 2 and complete else "failed")
    else:
        rec.update(resume_rc=None, resume_wall_s=None, resume_outcome="not run: the command finished before the kill")
    cmp_ = compare_files(cmd, ref["dir"], wd)
    rec["equal"] = cmp_["equal"]
    rec["compared"] = cmp_["files"]
    lost, lost_side = 0, 0
    for k, rel in enumerate(cmd.files):
        final = read_csv(wd / rel) if (wd / rel).exists() else []
        n = lost_rows(before.get(rel, []), final)
        if k == 0:
            lost = n
        else:
            lost_side += n
    rec["lost_rows"] = lost
    rec["lost_sidecar_rows"] = lost_side if len(cmd.files) > 1 else None
    left = stale_files(wd)
    if cmd.journalled:
        from qbrl.experiments.journal import journal_path

        if journal_path(wd / cmd.out).exists():
            left.append(journal_path(wd / cmd.out).name + "/")
    rec["stale_files"] = left
    say(f"{cmd.name} {tag}: at {rec.get('killed_at_s') or moment or 0:.1f}/{T:.1f} s ({rec['phase']}), on disk {counts}, "
        f"torn {rec['torn_lines']}, resume rc={rec['resume_rc']}, equal={rec['equal']}, lost={lost}"
        + (f"+{lost_side}" if lost_side else "") + (f", stale {left}" if left else ""))
    return rec


# ---------------------------------------------------------------------------------------------- lost workers
def wait_rows(proc: subprocess.Popen, csv_path: Path, n: int, timeout: float) -> int:
    t0 = time.monotonic()
    while proc.poll() is None and time.monotonic() - t0 < timeout:
        k = data_rows(csv_path)
        if k >= n:
            return k
        time.sleep(0.1)
    return data_rows(csv_path)


def pool_worker_trial(cmd: Command, ref: dict, root: Path) -> dict:
    wd = root / "worker-pool"
    wd.mkdir()
    rec: dict = {"executor": "process pool (default)", "argv": cmd.command()}
    proc = start(cmd.command(), wd, root / "logs" / "worker-pool")
    csv_path = wd / cmd.files[0]
    try:
        rows = wait_rows(proc, csv_path, 1, 600)
        workers = pool_workers(proc.pid)
        rec["rows_at_kill"] = rows
        rec["workers_seen"] = len(workers)
        if proc.poll() is not None or not workers:
            rec["killed"] = False
            rec["error"] = "no pool worker found while the sweep ran" if proc.poll() is None else \
                "the command finished before a worker could be killed"
        else:
            victim = workers[0]
            os.kill(victim, signal.SIGKILL)
            rec.update(killed=True, killed_pid=victim,
                       killed_at_s=round(time.monotonic() - proc.t0, 2))  # type: ignore[attr-defined]
            say(f"worker (pool): killed worker {victim} of {proc.pid} with {rows} rows on disk")
            seen_after: set[int] = set()
            t0 = time.monotonic()
            while proc.poll() is None and time.monotonic() - t0 < 20:
                seen_after.update(w for w in pool_workers(proc.pid) if w not in workers)
                time.sleep(0.1)
            rec["new_workers_seen"] = len(seen_after)
        res = finish(proc, 900)
    finally:
        if proc in _LIVE:
            kill_group(proc)
            _LIVE.remove(proc)
    rec.update(rc=res["rc"], wall_s=res["wall_s"], hang=res["hang"], stderr_tail=res["stderr_tail"])
    c = compare_files(cmd, ref["dir"], wd)
    rec.update(equal=c["equal"], compared=c["files"], stale_files=stale_files(wd))
    rec["ok"] = bool(rec.get("killed")) and res["rc"] == 0 and c["equal"] and not rec["stale_files"]
    say(f"worker (pool): rc={res['rc']} equal={c['equal']} new workers {rec.get('new_workers_seen')}")
    return rec


def dask_worker_trial(cmd: Command, ref: dict, root: Path) -> dict:
    rec: dict = {"executor": "dask LocalCluster(n_workers=2, threads_per_worker=1, processes=True)"}
    try:
        import logging

        from distributed import Client, LocalCluster
    except ImportError as exc:
        rec.update(skipped=f"distributed not installed ({exc})", ok=None)
        return rec
    wd = root / "worker-dask"
    wd.mkdir()
    cluster = client = proc = None
    try:
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                               silence_logs=logging.ERROR)
        client = Client(cluster)
        before = client.run(os.getpid)
        rec["worker_pids_before"] = sorted(before.values())
        argv = cmd.command("--scheduler", cluster.scheduler_address)
        rec["argv"] = [a if not a.startswith("tcp://") else "tcp://HOST:PORT" for a in argv]
        proc = start(argv, wd, root / "logs" / "worker-dask")
        rows = wait_rows(proc, wd / cmd.files[0], 1, 600)
        rec["rows_at_kill"] = rows
        if proc.poll() is not None:
            rec.update(killed=False, error="the command finished before a worker could be killed")
        else:
            victim = sorted(before.values())[0]
            os.kill(victim, signal.SIGKILL)
            rec.update(killed=True, killed_pid=victim,
                       killed_at_s=round(time.monotonic() - proc.t0, 2))  # type: ignore[attr-defined]
            say(f"worker (dask): killed worker process {victim} with {rows} rows on disk")
        res = finish(proc, 900)
        rec.update(rc=res["rc"], wall_s=res["wall_s"], hang=res["hang"], stderr_tail=res["stderr_tail"])
        try:
            client.wait_for_workers(2, timeout=60)
            after = client.run(os.getpid)
            rec["worker_pids_after"] = sorted(after.values())
            rec["restarted_by_nanny"] = len(after) == 2 and rec.get("killed_pid") not in after.values()
        except Exception as exc:  # noqa: BLE001 - recorded, not hidden
            rec["restarted_by_nanny"] = False
            rec["restart_error"] = f"{type(exc).__name__}: {exc}"
        c = compare_files(cmd, ref["dir"], wd)
        rec.update(equal=c["equal"], compared=c["files"], stale_files=stale_files(wd))
        rec["ok"] = bool(rec.get("killed")) and res["rc"] == 0 and c["equal"] and not rec["stale_files"]
        say(f"worker (dask): rc={res['rc']} equal={c['equal']} restarted={rec.get('restarted_by_nanny')}")
    except Exception as exc:  # noqa: BLE001 - recorded, not hidden
        rec.update(ok=False, error=f"{type(exc).__name__}: {exc}")
        say(f"worker (dask): error {rec['error']}")
    finally:
        if proc is not None and proc in _LIVE:
            kill_group(proc)
            _LIVE.remove(proc)
        if client is not None:
            with contextlib.suppress(Exception):
                client.close()
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close()
    return rec


# ---------------------------------------------------------------------------------------------- disk faults
OLD = b"the previous results\n" * 10


def _fsize_limit(nbytes: int) -> Callable[[], None]:
    def set_limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (nbytes, nbytes))
    return set_limit


def disk_checks(rec: dict, res: dict, wd: Path, expect: str) -> dict:
    err = res["stderr_tail"]
    rec.update(rc=res["rc"], stderr_lines=res["stderr_lines"], stderr=err, hang=res["hang"])
    rec["old_file_identical"] = (wd / "F.csv").read_bytes() == OLD
    rec["temp_files_left"] = [s for s in stale_files(wd) if s.endswith(".tmp")]
    rec["message_names_cause"] = any(expect in line for line in err)
    from qbrl.experiments.journal import journal_path

    part = journal_path(wd / "F.csv")
    rec["journal_episodes_kept"] = sum(1 for _ in part.glob("*.episode")) if part.is_dir() else 0
    rec["ok"] = (res["rc"] == 2 and res["stderr_lines"] == 1 and rec["old_file_identical"]
                 and not rec["temp_files_left"] and rec["message_names_cause"])
    return rec


def disk_fsize(cmd: Command, ref: dict, root: Path) -> dict:
    wd = root / "disk-fsize"
    wd.mkdir()
    (wd / "F.csv").write_bytes(OLD)
    size = (ref["dir"] / "F.csv").stat().st_size
    limit = size - 256  # below the whole CSV, above one journal episode: the final write is the one that fails
    episodes = len({(r["agent"], r["run"]) for r in read_csv(ref["dir"] / "F.csv")})
    argv = cmd.command("--force")
    rec: dict = {"fault": "file-size limit (RLIMIT_FSIZE)", "argv": argv, "limit_bytes": limit,
                 "reference_csv_bytes": size, "episodes_total": episodes}
    res = run_to_end(argv, wd, root / "logs" / "disk-fsize", timeout=600, preexec=_fsize_limit(limit))
    disk_checks(rec, res, wd, "File too large")
    from qbrl.experiments.journal import journal_path

    part = journal_path(wd / "F.csv")
    rec["largest_episode_bytes"] = max((p.stat().st_size for p in part.glob("*.episode")), default=None)
    rec["failed_write"] = ("the final CSV (every episode was in the journal)" if rec["journal_episodes_kept"] == episodes
                           else "a journal episode")
    if rec["journal_episodes_kept"]:  # the finished episodes are kept: --resume without the limit finishes it
        again = run_to_end(cmd.command("--resume"), wd, root / "logs" / "disk-fsize-resume", timeout=600)
        rec["resume_without_limit_rc"] = again["rc"]
        rec["resume_equal"] = compare_files(cmd, ref["dir"], wd)["equal"] if again["rc"] == 0 else False
    say(f"disk (fsize {limit} B): rc={rec['rc']} lines={rec['stderr_lines']} old identical={rec['old_file_identical']}"
        f" temps={rec['temp_files_left']} resume={rec.get('resume_without_limit_rc')} equal={rec.get('resume_equal')}")
    return rec


def disk_full(cmd: Command, root: Path) -> dict:
    mnt = root / "disk-full"
    mnt.mkdir()
    rec: dict = {"fault": "full disk (96 KiB tmpfs)", "argv": cmd.command("--force")}
    if os.geteuid() != 0:
        rec.update(skipped="not root: cannot mount a tmpfs", ok=None)
        return rec
    m = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=96k", "tmpfs", str(mnt)], capture_output=True, text=True)
    if m.returncode:
        rec.update(skipped=f"mount -t tmpfs failed: {m.stderr.strip() or m.returncode}", ok=None)
        return rec
    try:
        (mnt / "F.csv").write_bytes(OLD)
        res = run_to_end(cmd.command("--force"), mnt, root / "logs" / "disk-full", timeout=600)
        disk_checks(rec, res, mnt, "No space left on device")
        say(f"disk (full tmpfs): rc={rec['rc']} lines={rec['stderr_lines']} old identical={rec['old_file_identical']}"
            f" temps={rec['temp_files_left']}")
    finally:
        u = subprocess.run(["umount", str(mnt)], capture_output=True, text=True)
        rec["unmounted"] = u.returncode == 0
    return rec


def wait_file(proc: subprocess.Popen, path: Path, timeout: float) -> bool:
    t0 = time.monotonic()
    while not path.exists():
        if proc.poll() is not None or time.monotonic() - t0 > timeout:
            return False
        time.sleep(0.02)
    return True


def concurrent_trial(cmd: Command, ref: dict, root: Path, lock_rel: str, seconds: Sequence[Sequence[str]]) -> dict:
    """Start ``cmd``; once its lock exists, start each of ``seconds`` on the same output: each must be
    refused (exit 2, one line naming the first's pid); the first must then finish with the reference rows."""
    wd = root / f"concurrent-{cmd.name}"
    wd.mkdir()
    rec: dict = {"command": cmd.name, "argv": cmd.command(), "lock": lock_rel, "seconds": []}
    first = start(cmd.command(), wd, root / "logs" / f"concurrent-{cmd.name}-first")
    try:
        rec["lock_seen"] = wait_file(first, wd / lock_rel, 600)
        procs = [start(argv, wd, root / "logs" / f"concurrent-{cmd.name}-second{j}") for j, argv in enumerate(seconds)]
        for argv, p in zip(seconds, procs):  # all started at once, while the first holds the lock
            res = finish(p, 300)
            names = any(f"pid {first.pid}" in line for line in res["stderr_tail"])
            rec["seconds"].append({"argv": list(argv), "first_running": first.poll() is None,
                                   "rc": res["rc"], "stderr_lines": res["stderr_lines"], "stderr": res["stderr_tail"],
                                   "names_first_pid": names,
                                   "ok": res["rc"] == 2 and res["stderr_lines"] == 1 and names})
        r1 = finish(first, 900)
    finally:
        if first in _LIVE:
            kill_group(first)
            _LIVE.remove(first)
    rec.update(first_pid=first.pid, first_rc=r1["rc"], first_wall_s=r1["wall_s"])
    c = compare_files(cmd, ref["dir"], wd)
    rec.update(first_equal=c["equal"], stale_files=stale_files(wd))
    rec["ok"] = (rec["lock_seen"] and all(s["ok"] and s["first_running"] for s in rec["seconds"])
                 and r1["rc"] == 0 and c["equal"] and not rec["stale_files"])
    say(f"concurrent ({cmd.name}): seconds rc={[s['rc'] for s in rec['seconds']]} "
        f"named pid={[s['names_first_pid'] for s in rec['seconds']]}, first rc={r1['rc']} equal={c['equal']}")
    return rec


# ---------------------------------------------------------------------------------------------- memory, machine
def memory(root: Path, quick: bool) -> dict:
    script = ROOT / "scripts" / "bench_memory.py"
    if not script.exists():
        return {"skipped": "scripts/bench_memory.py not present"}
    if quick:
        return {"skipped": "--quick (scripts/bench_memory.py is run by the full chaos run)"}
    out = root / "memory.json"
    say("memory: scripts/bench_memory.py --json")
    t0 = time.monotonic()
    try:
        p = subprocess.run([sys.executable, str(script), "--json", str(out)], cwd=ROOT, capture_output=True,
                           text=True, timeout=900)
    except subprocess.TimeoutExpired:
        return {"error": "scripts/bench_memory.py ran past 900 s", "command": "scripts/bench_memory.py --json FILE"}
    rec: dict = {"command": "scripts/bench_memory.py --json FILE", "rc": p.returncode,
                 "wall_s": round(time.monotonic() - t0, 1)}
    doc = None
    if out.exists():
        with contextlib.suppress(ValueError):
            doc = json.loads(out.read_text())
    elif p.stdout.strip().startswith(("{", "[")):
        with contextlib.suppress(ValueError):
            doc = json.loads(p.stdout)
    if doc is None:
        rec["error"] = (p.stderr.strip().splitlines() or ["no JSON written"])[-1]
    else:
        rec["rows"] = doc.get("rows", doc) if isinstance(doc, dict) else doc
        if isinstance(doc, dict):
            rec.update({k: doc[k] for k in ("settings", "goal") if k in doc})
    return rec


def _version(name: str) -> str | None:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(name)
    except PackageNotFoundError:
        return None


def machine() -> dict:
    mem = None
    with contextlib.suppress(OSError, ValueError, IndexError):
        line = next(ln for ln in Path("/proc/meminfo").read_text().splitlines() if ln.startswith("MemTotal"))
        mem = round(int(line.split()[1]) / 2**20, 1)
    return {"platform": platform.platform(), "machine": platform.machine(), "python": platform.python_version(),
            "cpus": os.cpu_count(), "cpus_usable": len(os.sched_getaffinity(0)), "memory_gib": mem,
            "loadavg_start": list(os.getloadavg()), "nice": os.nice(0), "root": os.geteuid() == 0}


def snapshot(root: Path) -> dict:
    """Copy the ``qbrl`` package to ``root/src`` and put it first on the path of this process and of
    every command: the whole run then tests one state of the code, even while the working tree is
    being edited (a half-saved edit mid-run otherwise shows up as a failed resume)."""
    import hashlib

    src = root / "src"
    shutil.copytree(ROOT / "qbrl", src / "qbrl", ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    h = hashlib.sha256()
    files = sorted(p for p in (src / "qbrl").rglob("*") if p.is_file())
    for p in files:
        h.update(str(p.relative_to(src)).encode() + b"\0" + p.read_bytes())
    os.environ["PYTHONPATH"] = os.pathsep.join([str(src), *filter(None, [os.environ.get("PYTHONPATH")])])
    sys.path.insert(0, str(src))
    # compile the copy and warm the page cache once, so that no reference run pays for it
    subprocess.run([sys.executable, "-m", "compileall", "-q", str(src / "qbrl")], capture_output=True)
    subprocess.run([sys.executable, "-c", "import contextlib, qbrl.cli, qbrl.experiments\n"
                    "for m in ('qiskit_aer', 'matplotlib.pyplot', 'distributed'):\n"
                    "    with contextlib.suppress(ImportError): __import__(m)"], cwd=root, capture_output=True)
    probe = subprocess.run([sys.executable, "-c", "import qbrl; print(qbrl.__file__)"], cwd=root,
                           capture_output=True, text=True)
    where = probe.stdout.strip()
    return {"copied_from": "qbrl", "files": len(files), "sha256": h.hexdigest()[:16],
            "commands_import": "the snapshot" if where.startswith(str(src)) else where or probe.stderr.strip()}


def versions() -> dict:
    import qbrl

    v = {"qbrl": qbrl.__version__}
    for name in ("numpy", "qiskit", "qiskit-aer", "dask", "distributed", "matplotlib"):
        v[name] = _version(name)
    with contextlib.suppress(OSError, subprocess.SubprocessError):
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT,
                               capture_output=True, text=True)
        if head.returncode == 0:
            v["git"] = head.stdout.strip() + (" (with uncommitted changes)" if dirty.stdout.strip() else "")
    return v


def _outcome(r: dict) -> str:
    if "resume_outcome" in r:
        return r["resume_outcome"]
    return "ok" if r.get("resume_rc") == 0 else "failed" if r.get("resume_rc") else "not run"


def summarize(kills: list[dict], names: Sequence[str]) -> dict:
    def block(rs: list[dict]) -> dict:
        killed = [r for r in rs if r["killed"]]
        return {"trials": len(rs), "kills": len(killed), "torn_lines": sum(r["torn_lines"] for r in rs),
                "damaged_other": sum(len(r["bad_json"]) + len(r["bad_episodes"]) for r in rs),
                "truncated_png_before_resume": sum(len(r["bad_png"]) for r in rs),
                "lost_rows": sum(r["lost_rows"] for r in rs),
                "lost_sidecar_rows": sum(r["lost_sidecar_rows"] or 0 for r in rs),
                "all_equal": all(r["equal"] for r in rs),
                "resumes_ok": sum(1 for r in killed if r["resume_rc"] == 0),
                "resumes_refused_complete": sum(1 for r in killed if _outcome(r).startswith("refused")),
                "resumes_failed": sum(1 for r in killed if _outcome(r) in ("failed", "hang")),
                "finished_before_kill": sum(1 for r in rs if not r["killed"]),
                "stale_files": sum(len(r["stale_files"]) for r in rs),
                "group_survivors": sum(r.get("group_survivors", 0) for r in killed),
                "phases": dict(collections.Counter(r.get("phase", "not recorded") for r in rs))}

    out = block(kills)
    out["per_command"] = {n: {**block([r for r in kills if r["command"] == n]),
                              "reference_wall_s": next((r["reference_wall_s"] for r in kills if r["command"] == n), None)}
                          for n in names}
    return out


# ---------------------------------------------------------------------------------------------- tables
def _yn(v) -> str:
    return "—" if v is None else ("yes" if v else "**no**")


def markdown(doc: dict) -> str:
    """The result tables of a chaos JSON, as Markdown (``--table PATH``)."""
    out = []
    refs = doc.get("references", {})

    def kill_table(title: str, kills: list[dict]) -> None:
        if not kills:
            return
        summary = summarize(kills, list(dict.fromkeys(k["command"] for k in kills)))
        out.append(f"**{title}**\n")
        out.append("| command | reference T (s) | kills landed | where they landed | torn lines | finished on disk "
                   "before resume | lost rows | resumed exit 0 | result equal | stale files |")
        out.append("|---|---|---|---|---|---|---|---|---|---|")
        for name, b in summary["per_command"].items():
            rs = [k for k in kills if k["command"] == name]
            fin = []
            for k in rs:
                f = k["finished_before_resume"]
                fin.append(f"{f['episodes']} ep" if "episodes" in f and not f.get("out_exists") else
                           "CSV done" if f.get("out_exists") else f"{f.get('runs')} runs")
            phases = ", ".join(f"{v} {p}" for p, v in b["phases"].items())
            resumed = f"{b['resumes_ok']}/{b['kills']}"
            if b["resumes_refused_complete"]:
                resumed += f" (+{b['resumes_refused_complete']} refused: already complete)"
            out.append(f"| {name} | {refs.get(name, {}).get('wall_s', '')} | {b['kills']}/{b['trials']} | {phases} | "
                       f"{b['torn_lines']} | {', '.join(fin)} | {b['lost_rows'] + b['lost_sidecar_rows']} | {resumed} | "
                       f"{_yn(b['all_equal'])} | {b['stale_files']} |")
        out.append("")

    kill_table("SIGKILL at uniform moments in (0.05·T, 0.95·T)", doc.get("kills", []))
    kill_table("SIGKILL aimed: run/compare as soon as F.csv exists; sweeps at the first append (3 times) and at half the rows",
               doc.get("targeted_kills", []))
    if doc.get("workers"):
        out.append("**A lost worker** (`qbrl reproduce --quick`)\n")
        out.append("| executor | rows on disk at the kill | exit | rows equal | replacement | ok |")
        out.append("|---|---|---|---|---|---|")
        for w in doc["workers"]:
            if w.get("skipped"):
                out.append(f"| {w['executor']} | skipped: {w['skipped']} | | | | |")
                continue
            rep = (f"pool restarted ({w.get('new_workers_seen')} new workers)" if "new_workers_seen" in w else
                   f"nanny restarted it: {_yn(w.get('restarted_by_nanny'))}")
            out.append(f"| {w['executor']} | {w.get('rows_at_kill')} | {w.get('rc')} | {_yn(w.get('equal'))} | {rep} | "
                       f"{_yn(w.get('ok'))} |")
        out.append("")
    if doc.get("disk"):
        out.append("**Disk faults** (`qbrl compare ... --out F.csv --force` over an existing F.csv)\n")
        out.append("| fault | exit | stderr | old F.csv byte-identical | temp files left | episodes kept | ok |")
        out.append("|---|---|---|---|---|---|---|")
        for d in doc["disk"]:
            if d.get("skipped"):
                out.append(f"| {d['fault']} | skipped: {d['skipped']} | | | | | |")
                continue
            extra = ""
            if "resume_without_limit_rc" in d:
                extra = f" (then `--resume` without the limit: exit {d['resume_without_limit_rc']}, " \
                        f"equal {_yn(d.get('resume_equal'))})"
            out.append(f"| {d['fault']} | {d['rc']} | {d['stderr_lines']} line: `{' '.join(d['stderr'])}` | "
                       f"{_yn(d['old_file_identical'])} | {len(d['temp_files_left'])} | "
                       f"{d['journal_episodes_kept']}{extra} | {_yn(d['ok'])} |")
        out.append("")
    if doc.get("concurrent"):
        out.append("**A second process on the same output**\n")
        out.append("| first command | second command | exit | names the first's pid | first then: exit, rows equal | ok |")
        out.append("|---|---|---|---|---|---|")
        for c in doc["concurrent"]:
            for s2 in c["seconds"]:
                extra = " (+ `--resume`)" if "--resume" in s2["argv"] else ""
                out.append(f"| `qbrl {c['command']} --out {c['argv'][-1]}` | the same{extra} | {s2['rc']} | "
                           f"{_yn(s2['names_first_pid'])} | {c['first_rc']}, {_yn(c['first_equal'])} | {_yn(s2['ok'])} |")
        out.append("")
    m = doc.get("memory")
    if isinstance(m, dict) and m.get("rows"):
        out.append("**Memory** (`scripts/bench_memory.py`: peak RSS of one Aer episode, fresh process each)\n")
        out.append("| problem | steps | peak RSS (MiB) | ratio to 40 steps | wall (s) |")
        out.append("|---|---|---|---|---|")
        for r in m["rows"]:
            out.append(f"| {r.get('problem')} | {r.get('steps')} | {r.get('peak_rss_mib')} | {r.get('ratio_to_40')} | "
                       f"{r.get('wall_s')} |")
        out.append("")
    elif isinstance(m, dict):
        out.append(f"**Memory**: {m.get('skipped') or m.get('error')}\n")
    return "\n".join(out)


# ---------------------------------------------------------------------------------------------- main
def parse(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", metavar="PATH", help="write the results here (atomically); required to run")
    ap.add_argument("--table", metavar="PATH", help="print the result tables of a chaos JSON as Markdown, run nothing")
    ap.add_argument("--kills", type=int, default=20, help="SIGKILLs in all, spread over the four commands (default 20)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the kill moments (default 0)")
    ap.add_argument("--quick", action="store_true", help="smoke test: 1 kill per command, lighter commands, no Dask")
    ap.add_argument("--keep", action="store_true", help="keep the scratch folder (printed) for inspection")
    ap.add_argument("--snapshot", action=argparse.BooleanOptionalAction, default=True,
                    help="run a copy of the qbrl package taken at the start (default on)")
    return ap.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse(argv)
    if args.table:
        print(markdown(json.loads(Path(args.table).read_text(encoding="utf-8"))))
        return 0
    if not args.json:
        print("chaos.py: --json PATH is required (or --table PATH)", file=sys.stderr)
        return 2
    root = Path(tempfile.mkdtemp(prefix="qbrl-chaos-"))
    snap = snapshot(root) if args.snapshot else {"skipped": "--no-snapshot: the commands import the working tree"}
    from qbrl.io import check_output_file, write_text

    check_output_file(args.json, force=True, flag="--json")
    cmds = commands(args.quick)
    names = [c.name for c in cmds]
    per = {n: 1 for n in names} if args.quick else spread(args.kills, names)
    rng = random.Random(args.seed)
    started = time.strftime("%Y-%m-%dT%H:%M:%S")
    doc: dict = {"complete": False, "started": started, "quick": args.quick, "seed": args.seed,
                 "kills_requested": sum(per.values()), "machine": machine(),
                 "versions": {**versions(), "snapshot": snap},
                 "references": {}, "kills": [], "summary": {}, "targeted_kills": [], "targeted_summary": {},
                 "workers": [], "disk": [], "concurrent": [], "memory": None}

    def save() -> None:
        doc["summary"] = summarize(doc["kills"], names) if doc["kills"] else {}
        tk = doc["targeted_kills"]
        doc["targeted_summary"] = summarize(tk, sorted({r["command"] for r in tk})) if tk else {}
        write_text(args.json, json.dumps(doc, indent=1, default=str) + "\n")

    say(f"scratch folder {root}; kills {per}; seed {args.seed}")
    try:
        refs = {}
        for cmd in cmds:
            ref = reference(cmd, root)
            refs[cmd.name] = ref
            doc["references"][cmd.name] = {"argv": cmd.command(), "rc": ref["rc"], "wall_s": ref["wall_s"],
                                           "output_complete_at_s": ref["output_complete_at_s"],
                                           "rows": ref["rows"], "stale_files": ref["stale"]}
            if ref["rc"] != 0:
                doc["references"][cmd.name]["stderr"] = ref["stderr_tail"]
                say(f"{cmd.name}: the reference run failed; its kills are skipped")
                continue
            T = ref["wall_s"]
            for i in range(per[cmd.name]):
                moment = rng.uniform(0.05 * T, 0.95 * T)
                doc["kills"].append(kill_trial(cmd, ref, moment, root, i))
                save()
        by = {c.name: c for c in cmds}
        if not args.quick:  # aim at the moments uniform draws rarely hit
            for name in ("run", "compare"):  # the CSV written, the process not yet gone
                if refs[name]["rc"] == 0:
                    doc["targeted_kills"].append(kill_trial(by[name], refs[name], None, root, 0,
                                                            until_file=by[name].out))
                    save()
            for name in ("reproduce", "advantage"):  # inside the sweep's few seconds of runs
                ref = refs[name]
                if ref["rc"] != 0:
                    continue
                n = ref["rows"][by[name].files[0]]
                for i, until in enumerate((1, 1, 1, max(1, n // 2))):
                    doc["targeted_kills"].append(kill_trial(by[name], ref, None, root, i, until_rows=until))
                    save()
        rep = by["reproduce"]
        if refs["reproduce"]["rc"] == 0:
            doc["workers"].append(pool_worker_trial(rep, refs["reproduce"], root))
            save()
            if args.quick:
                doc["workers"].append({"executor": "dask", "skipped": "--quick", "ok": None})
            else:
                doc["workers"].append(dask_worker_trial(rep, refs["reproduce"], root))
            save()
        cmp_ = by["compare"]
        if refs["compare"]["rc"] == 0:
            doc["disk"].append(disk_fsize(cmp_, refs["compare"], root))
            save()
            doc["disk"].append(disk_full(cmp_, root))
            save()
            doc["concurrent"].append(concurrent_trial(cmp_, refs["compare"], root, ".F.csv.lock",
                                                      [cmp_.command(), cmp_.command("--resume")]))
            save()
        if refs["reproduce"]["rc"] == 0:
            doc["concurrent"].append(concurrent_trial(rep, refs["reproduce"], root, "DIR/.sweep.csv.lock",
                                                      [rep.command()]))
            save()
        doc["memory"] = memory(root, args.quick)
        doc["complete"] = True
    except KeyboardInterrupt:
        doc["interrupted"] = True
        say("interrupted: the JSON holds what finished")
    finally:
        for proc in list(_LIVE):
            kill_group(proc)
        _LIVE.clear()
        doc["finished"] = time.strftime("%Y-%m-%dT%H:%M:%S")
        doc["wall_s"] = round(time.monotonic() - _T0, 1)
        doc["machine"]["loadavg_end"] = list(os.getloadavg())
        save()
        if args.keep:
            say(f"kept {root}")
        else:
            shutil.rmtree(root, ignore_errors=True)
    s = doc["summary"]
    if s:
        say(f"done in {doc['wall_s']} s: {s['kills']} kills, {s['torn_lines']} torn lines, {s['lost_rows']} lost rows, "
            f"all equal {s['all_equal']}; workers ok {[w.get('ok') for w in doc['workers']]}; "
            f"disk ok {[d.get('ok') for d in doc['disk']]}; concurrent ok {[c.get('ok') for c in doc['concurrent']]}")
    return 0 if doc["complete"] else 1


if __name__ == "__main__":
    sys.exit(main())
