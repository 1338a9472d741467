"""Faults a long run meets (issue 20): SIGKILL at any moment, a worker lost mid-sweep, a full disk
or a file-size limit during a write, a second writer on the same output, stale temporary files.

Each kill test runs the real command in a subprocess, kills it with SIGKILL once it has finished
some episodes, resumes, and compares with an uninterrupted run (timing columns aside)."""

from __future__ import annotations

import csv
import os
import resource
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from qbrl.experiments.journal import journal_path
from qbrl.experiments.sweeps import Sweep, SweepConfig, make_pool, read_rows, run_sweep
from qbrl.io import clean_stale_temps, output_lock, write_text

TIMING = {"plan_wall_s", "simulation_s"}
COMPARE = ["compare", "tiger", "--agents", "classical,quantum", "--backend", "ideal", "--runs", "4", "--steps", "6",
           "--no-progress"]


def qbrl(*argv: str, cwd: Path, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "qbrl.cli", *argv], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def finish(*argv: str, cwd: Path, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "qbrl.cli", *argv], cwd=cwd, capture_output=True, text=True,
                          timeout=300, **kw)


def rows(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return [{k: v for k, v in r.items() if k not in TIMING} for r in csv.DictReader(fh)]


def episodes(folder: Path) -> int:
    return sum(1 for _ in folder.glob("*.episode")) if folder.is_dir() else 0


def kill_after(proc: subprocess.Popen, part: Path, n: int, timeout: float = 120.0) -> int:
    """SIGKILL ``proc`` once ``part`` holds ``n`` finished episodes; returns how many it held."""
    t0 = time.monotonic()
    while episodes(part) < n:
        assert proc.poll() is None, f"finished before the kill: {proc.communicate()}"
        assert time.monotonic() - t0 < timeout
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    return episodes(part)


@pytest.mark.parametrize("command", [COMPARE, ["run", "tiger", "--agent", "quantum", "--backend", "aer", "--runs", "5",
                                               "--steps", "5", "--no-progress"]], ids=["compare", "run"])
def test_a_killed_run_resumes_to_the_uninterrupted_result(command, tmp_path):
    full = finish(*command, "--out", "full.csv", cwd=tmp_path)
    assert full.returncode == 0, full.stderr
    proc = qbrl(*command, "--out", "k.csv", cwd=tmp_path)
    kept = kill_after(proc, journal_path(tmp_path / "k.csv"), 2)
    assert not (tmp_path / "k.csv").exists() and kept >= 2
    again = finish(*command, "--out", "k.csv", cwd=tmp_path)  # no --resume: refused, nothing lost
    assert again.returncode == 2 and "--resume" in again.stderr and again.stderr.count("\n") == 1
    assert episodes(journal_path(tmp_path / "k.csv")) == kept
    res = finish(*command, "--out", "k.csv", "--resume", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert rows(tmp_path / "k.csv") == rows(tmp_path / "full.csv")
    assert not journal_path(tmp_path / "k.csv").exists()
    assert not list(tmp_path.glob(".*.tmp"))


def test_resume_refuses_another_configuration_and_names_what_differs(tmp_path):
    proc = qbrl(*COMPARE, "--out", "k.csv", cwd=tmp_path)
    kill_after(proc, journal_path(tmp_path / "k.csv"), 1)
    other = [a if a != "6" else "7" for a in COMPARE]  # --steps 7
    res = finish(*other, "--out", "k.csv", "--resume", cwd=tmp_path)
    assert res.returncode == 2 and "another configuration" in res.stderr and "steps" in res.stderr
    res = finish(*other, "--out", "k.csv", "--force", cwd=tmp_path)  # --force starts afresh
    assert res.returncode == 0, res.stderr
    assert {r["t"] for r in rows(tmp_path / "k.csv")} == {str(t) for t in range(7)}


def test_a_second_writer_on_the_same_out_is_refused_with_the_holders_pid(tmp_path):
    slow = [a if a != "6" else "40" for a in COMPARE]
    first = qbrl(*slow, "--out", "x.csv", cwd=tmp_path)
    try:
        t0 = time.monotonic()
        while not (tmp_path / ".x.csv.lock").exists():
            assert first.poll() is None and time.monotonic() - t0 < 60
            time.sleep(0.02)
        second = finish(*slow, "--out", "x.csv", "--resume", cwd=tmp_path)
        assert second.returncode == 2 and second.stderr.count("\n") == 1
        assert f"pid {first.pid}" in second.stderr and "another qbrl process" in second.stderr
    finally:
        first.kill()
        first.wait()


def test_the_lock_is_exclusive_and_dies_with_its_process(tmp_path):
    out = tmp_path / "o.csv"
    with output_lock(out):
        child = subprocess.run([sys.executable, "-c", "from qbrl.io import output_lock\n"
                                f"with output_lock({str(out)!r}): pass"], capture_output=True, text=True)
        assert child.returncode != 0 and f"pid {os.getpid()}" in child.stderr
    holder = subprocess.Popen([sys.executable, "-c", "import time\nfrom qbrl.io import output_lock\n"
                               f"with output_lock({str(out)!r}):\n print('held', flush=True)\n time.sleep(60)"],
                              stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "held"
    holder.kill()
    holder.wait()
    with output_lock(out):  # a SIGKILLed holder leaves no lock behind that blocks
        pass


def test_stale_temporary_files_of_dead_writers_are_removed(tmp_path):
    target = tmp_path / "x.csv"
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    stale = tmp_path / f".x.csv.{int(dead.stdout)}.abc123.tmp"
    live = tmp_path / f".x.csv.{os.getpid()}.def456.tmp"
    other = tmp_path / f".y.csv.{int(dead.stdout)}.ghi789.tmp"
    for p in (stale, live, other):
        p.write_text("")
    write_text(target, "a\n")
    assert not stale.exists() and live.exists() and other.exists()
    assert clean_stale_temps(tmp_path / "y.csv") == [other]


def _limit_file_size(nbytes: int):
    def set_limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (nbytes, nbytes))
    return set_limit


def test_a_file_size_limit_during_the_write_is_one_line_and_keeps_the_old_file(tmp_path):
    old = "the previous results\n" * 10
    (tmp_path / "x.csv").write_text(old)
    res = finish(*COMPARE, "--out", "x.csv", "--force", cwd=tmp_path, preexec_fn=_limit_file_size(3_000))
    assert res.returncode == 2, res.stderr
    assert res.stderr.count("\n") == 1 and "File too large" in res.stderr
    assert "x.csv" in res.stderr and ("unchanged" in res.stderr or "nothing was written" in res.stderr)
    assert (tmp_path / "x.csv").read_text() == old
    assert not list(tmp_path.glob(".x.csv.*.tmp"))


@pytest.fixture
def tiny_disk(tmp_path):
    mnt = tmp_path / "disk"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=96k", "tmpfs", str(mnt)], capture_output=True).returncode:
        pytest.skip("cannot mount a small tmpfs here (needs root); the file-size-limit test covers the same path")
    yield mnt
    subprocess.run(["umount", str(mnt)], capture_output=True)


def test_a_full_disk_during_the_write_is_one_line_and_keeps_the_old_file(tiny_disk):
    old = "the previous results\n"
    (tiny_disk / "x.csv").write_text(old)
    res = finish(*COMPARE, "--out", "x.csv", "--force", cwd=tiny_disk)
    assert res.returncode == 2, res.stderr
    assert res.stderr.count("\n") == 1 and "No space left on device" in res.stderr and "x.csv" in res.stderr
    assert (tiny_disk / "x.csv").read_text() == old
    assert not list(tiny_disk.glob(".x.csv.*.tmp"))


def _sweep() -> Sweep:
    configs = [SweepConfig(problem="tiger", agent=a, backend="ideal", protocol="samples", horizon=2, samples=3,
                           steps=6) for a in ("classical", "quantum")]
    return Sweep(configs, runs=6, seed=3)


def test_a_worker_killed_mid_sweep_gives_the_rows_of_a_serial_run(tmp_path):
    serial = run_sweep(_sweep(), tmp_path / "serial.csv", executor=make_pool("serial"))
    assert serial.complete
    ex = make_pool("process", workers=2)
    killed = []

    def killer():
        t0 = time.monotonic()
        while time.monotonic() - t0 < 60:
            procs = list((getattr(ex, "_processes", None) or {}).values())
            if procs and (tmp_path / "pool.csv").exists() and len(read_rows(tmp_path / "pool.csv")) >= 6:
                procs[0].kill()
                killed.append(procs[0].pid)
                return
            time.sleep(0.01)

    th = threading.Thread(target=killer)
    th.start()
    try:
        res = run_sweep(_sweep(), tmp_path / "pool.csv", executor=ex)
    finally:
        th.join()
        ex.shutdown(wait=True, cancel_futures=True)
    assert killed, "no worker was killed (the sweep finished first)"
    assert res.complete and res.total == 12
    assert rows(tmp_path / "pool.csv") == rows(tmp_path / "serial.csv")


def test_resume_of_a_complete_output_runs_nothing_and_succeeds(tmp_path):
    """A kill after the CSV was written and before the process exited leaves a complete output
    and no journal: ``--resume`` then says so and exits 0 (a retry loop ends), the file unchanged."""
    assert finish(*COMPARE, "--out", "x.csv", cwd=tmp_path).returncode == 0
    before = (tmp_path / "x.csv").read_bytes()
    res = finish(*COMPARE, "--out", "x.csv", "--resume", cwd=tmp_path)
    assert res.returncode == 0 and "already complete" in res.stderr and "nothing was run" in res.stderr
    assert (tmp_path / "x.csv").read_bytes() == before


def test_a_kill_between_the_two_appends_of_a_sweep_run_loses_no_timing_row(tmp_path):
    """The run's timing row is appended before its rows: a kill between the two leaves a stray
    timing row, which the resume drops and writes again with the redone run."""
    full = run_sweep(_sweep(), tmp_path / "a.csv", executor=make_pool("serial"))
    assert full.complete
    rows_a = read_rows(tmp_path / "a.csv")
    runs_a = read_rows(full.runs_path)
    victim = (rows_a[0]["config_hash"], rows_a[0]["run"])
    kept = [r for r in rows_a if (r["config_hash"], r["run"]) != victim]  # its rows never reached the CSV
    with open(tmp_path / "b.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows_a[0]))
        w.writeheader()
        w.writerows(kept)
    (tmp_path / "b.runs.csv").write_bytes(full.runs_path.read_bytes())  # ... but its timing row did
    res = run_sweep(_sweep(), tmp_path / "b.csv", executor=make_pool("serial"))
    assert res.complete and res.done == 1
    runs_b = read_rows(res.runs_path)
    key = lambda r: (r["config_hash"], r["seed"], r["run"])
    assert sorted(map(key, runs_b)) == sorted(map(key, runs_a))  # one timing row per run, none lost
    assert rows(tmp_path / "b.csv") == rows(tmp_path / "a.csv")
