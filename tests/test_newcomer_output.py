"""What a newcomer hits (issue 20, item 6): errors found before the work instead of after it, a
second Ctrl-C, and output that defines its own words.

- figures need matplotlib: ``reproduce`` and ``advantage`` say so before the first run (the
  missing package is simulated by a ``None`` in ``sys.modules``), ``--no-figures`` does the rest;
- ``reproduce --bench-json F`` is read and checked before the sweep;
- output paths are probed by writing (``/proc``, a read-only folder), not by permission bits;
- two SIGINTs in quick succession still give one line and status 130;
- ``run``/``compare`` define their columns, one agent has no cost ratio, one run no error bar;
  ``track`` names the values of its beliefs; the progress ETA is sane on a synthetic sequence.
"""

from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from qbrl.cli import guarded, main
from qbrl.experiments.progress import Progress

NO_MATPLOTLIB = ("import sys; sys.modules['matplotlib'] = None; from qbrl.cli import main; "
                 "sys.exit(main(sys.argv[1:]))")
TINY_REPRODUCE = ["reproduce", "--quick", "--problems", "tiger", "--runs", "1", "--steps", "1", "--aer-steps", "1",
                  "--scheduler", "serial", "--no-progress"]
TINY_ADVANTAGE = ["advantage", "--quick", "--suite", "tiger", "--aer-problems", "none", "--runs", "1", "--steps", "1",
                  "--scheduler", "serial"]


def _without_matplotlib(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", NO_MATPLOTLIB, *args], cwd=cwd, capture_output=True, text=True,
                          timeout=120)


# ---------------------------------------------------------------------------------- 1. the plot extra

@pytest.mark.parametrize("command", [["reproduce", "--quick"], ["advantage", "--quick"]])
def test_missing_matplotlib_is_refused_before_any_run(tmp_path, command):
    out = tmp_path / "out"
    t0 = time.perf_counter()
    proc = _without_matplotlib([*command, "--out", str(out)], tmp_path)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    assert "pip install 'qbrl[plot]'" in lines[0] and "--no-figures" in lines[0]
    assert not out.exists()  # nothing ran: not even the output folder was made
    assert time.perf_counter() - t0 < 30  # the quick runs alone take about a minute


def test_reproduce_no_figures_needs_no_matplotlib(tmp_path):
    out = tmp_path / "out"
    proc = _without_matplotlib([*TINY_REPRODUCE, "--no-figures", "--out", str(out)], tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert {"sweep.csv", "table.md", "table.json"} <= {p.name for p in out.iterdir()}
    assert not (out / "figures").exists() and not list(out.rglob("*.png"))
    assert "no figures (--no-figures)" in proc.stdout
    assert json.loads((out / "table.json").read_text())["files"]["figures"] == []


def test_advantage_no_figures_and_progress_by_default(tmp_path, capsys):
    out = tmp_path / "adv"
    assert main([*TINY_ADVANTAGE, "--no-figures", "--out", str(out)]) == 0
    std = capsys.readouterr()
    assert "no figures (--no-figures)" in std.out and not list(out.glob("*.png"))
    assert (out / "advantage.json").exists() and (out / "advantage.md").exists()
    assert "qbrl advantage [" in std.err and " runs " in std.err  # progress on stderr without a flag
    assert main([*TINY_ADVANTAGE, "--no-figures", "--no-progress", "--out", str(out)]) == 0  # resumes all
    assert "qbrl advantage [" not in capsys.readouterr().err


# ---------------------------------------------------------------------------------- 2. --bench-json

def _bench_cases(tmp_path: Path) -> dict[str, tuple[Path, str]]:
    (tmp_path / "folder.json").mkdir()
    (tmp_path / "broken.json").write_text("{")
    (tmp_path / "list.json").write_text("[1, 2]")
    (tmp_path / "nopoint.json").write_text(json.dumps({"points": [{"method": "classical", "p": 0.5}]}))
    (tmp_path / "badp.json").write_text(json.dumps({"points": [
        {"method": "classical", "p": 2, "queries_per_accepted": 1.0}]}))
    return {"missing": (tmp_path / "missing.json", "no such file"),
            "folder": (tmp_path / "folder.json", "is a folder"),
            "broken": (tmp_path / "broken.json", "not valid JSON"),
            "list": (tmp_path / "list.json", "'points' list"),
            "nopoint": (tmp_path / "nopoint.json", "'queries_per_accepted'"),
            "badp": (tmp_path / "badp.json", "0 < p <= 1")}


def test_bench_json_is_checked_before_the_sweep(tmp_path, capsys):
    out = tmp_path / "out"
    for name, (path, why) in _bench_cases(tmp_path).items():
        t0 = time.perf_counter()
        assert main([*TINY_REPRODUCE, "--no-figures", "--bench-json", str(path), "--out", str(out)]) == 2, name
        err = capsys.readouterr().err
        assert len(err.splitlines()) == 1 and str(path) in err and why in err, (name, err)
        assert not out.exists(), name  # refused before the output folder, let alone a run
        assert time.perf_counter() - t0 < 5, name


# ---------------------------------------------------------------------------------- 3. probed output paths

@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs /proc")
@pytest.mark.parametrize("argv, path", [
    (["run", "tiger", "--agent", "classical", "--steps", "1", "--out", "/proc/qbrl-x.csv"], "/proc/qbrl-x.csv"),
    (["compare", "tiger", "--steps", "1", "--out", "/proc/qbrl-x.csv"], "/proc/qbrl-x.csv"),
    (["inspect", "tiger", "--png", "/proc/qbrl-x.png"], "/proc/qbrl-x.png"),
    (["reproduce", "--quick", "--out", "/proc/qbrl-x"], "/proc/qbrl-x"),
    (["advantage", "--quick", "--no-figures", "--out", "/proc"], "/proc"),
])
def test_output_in_proc_fails_before_work(argv, path, capsys):
    t0 = time.perf_counter()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and repr(path) in err and ".tmp" not in err, err
    assert time.perf_counter() - t0 < 10


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0,
                    reason="root writes into a read-only folder anyway")
def test_output_in_a_read_only_folder_fails_before_work(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        assert main(["run", "tiger", "--agent", "classical", "--steps", "1", "--out", str(ro / "x.csv")]) == 2
        assert str(ro / "x.csv") in capsys.readouterr().err
        assert main(["reproduce", "--quick", "--no-figures", "--out", str(ro / "sub")]) == 2
        assert str(ro / "sub") in capsys.readouterr().err
    finally:
        ro.chmod(0o755)


def test_the_probe_catches_what_permission_bits_allow(tmp_path, monkeypatch, capsys):
    """A folder whose bits (and os.access) say yes but which refuses a new file: the probe's write
    fails, and the one line names the user's path, not the temporary file (any user, root too)."""
    import qbrl.io as qio

    real = qio.tempfile.mkstemp

    def refuse(*args, dir=None, **kw):
        if dir is not None and Path(dir) == tmp_path:
            raise PermissionError(13, "Permission denied", str(Path(dir) / ".x.csv.123.abc.tmp"))
        return real(*args, dir=dir, **kw)

    monkeypatch.setattr(qio.tempfile, "mkstemp", refuse)
    assert main(["run", "tiger", "--agent", "classical", "--steps", "1", "--out", str(tmp_path / "x.csv")]) == 2
    err = capsys.readouterr().err
    assert repr(str(tmp_path / "x.csv")) in err and "Permission denied" in err and ".tmp" not in err
    assert main(["reproduce", "--quick", "--no-figures", "--out", str(tmp_path)]) == 2
    assert repr(str(tmp_path)) in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # the probes left nothing behind


# ---------------------------------------------------------------------------------- 4. two Ctrl-Cs

def _default_sigint() -> None:  # a shell's background job ignores SIGINT, and a child inherits that
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
def test_two_quick_sigints_still_give_one_line(tmp_path):
    out = tmp_path / "adv"
    proc = subprocess.Popen([sys.executable, "-m", "qbrl.cli", "advantage", "--quick", "--no-figures",
                             "--no-progress", "--out", str(out)], cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=_default_sigint)
    try:
        deadline = time.monotonic() + 90
        while not (out / "advantage.csv").exists() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        assert proc.poll() is None, proc.communicate()[1]  # the sweep has started, not finished
        time.sleep(0.3)
        proc.send_signal(signal.SIGINT)
        time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "Traceback" not in err and len(err.splitlines()) <= 2, err
    assert "qbrl advantage: interrupted" in err


def test_guarded_called_from_python_puts_the_sigint_handler_back():
    before = signal.getsignal(signal.SIGINT)

    def interrupted():
        raise KeyboardInterrupt

    assert guarded("x", interrupted) == 130
    assert signal.getsignal(signal.SIGINT) is before
    assert guarded("x", lambda: 0) == 0
    assert signal.getsignal(signal.SIGINT) is before


# ---------------------------------------------------------------------------------- 5. readable output

def test_run_with_one_agent_and_one_run(capsys):
    assert main(["run", "tiger", "--agent", "classical", "--backend", "ideal", "--steps", "2", "--runs", "1",
                 "--no-progress"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "cost ratio" not in out and "paired by run" not in out  # nothing to compare with
    assert "one run: no error bar" in out and "s.e.m. over" not in out
    assert "belief queries = " in out and "all queries = " in out and "A query is one use of" in out


def test_compare_defines_protocol_and_cost_ratio(capsys):
    assert main(["compare", "tiger", "--agents", "classical,quantum", "--backend", "ideal", "--runs", "2",
                 "--steps", "2", "--protocol", "budget", "--no-progress"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "protocol budget = every agent gets the same queries per belief update" in out
    assert "cost ratio = the classical agent's" in out and "mean ± s.e.m. over 2 runs" in out
    assert "belief queries = " in out


def test_track_names_the_values_of_its_beliefs(capsys):
    assert main(["track", "tiger", "--steps", "2"]) == 0
    out = capsys.readouterr().out
    assert "door-1=0.8500 door-2=0.1500" in out
    assert main(["track", "tiger", "--steps", "2", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["state_labels"] == ["door-1", "door-2"] and doc["state_variables"] == ["tiger"]
    assert {"problem", "seed", "steps"} <= set(doc) and len(doc["steps"][0]["belief"]) == 2


class _Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_eta_is_sane_on_a_slow_start():
    """The sequence `qbrl advantage --quick` showed (146 runs on 2 cores): the first run finishes
    after 20 s of pool start-up and Aer runs, then about 10 runs a second. The old ETA,
    elapsed / done * left, said 2 900 s at 1/146 for a job that ended at 34 s."""
    clock, buf = _Clock(), io.StringIO()
    bar = Progress("sw", stream=buf, line_interval=0.0, clock=clock)
    bar(0, 146)
    clock.t = 20.0
    bar(1, 146)
    assert bar.eta is None and "eta" not in buf.getvalue()  # one run says nothing yet
    etas = {}
    for done in range(2, 146):
        clock.t = 20.0 + (done - 1) / 10
        bar(done, 146)
        etas[done] = bar.eta
    assert all(etas[d] is None for d in range(2, 15))  # under a tenth of the work: no ETA
    for d in range(15, 146):
        truth = (146 - d) / 10
        assert etas[d] == pytest.approx(truth, rel=0.05), d
    clock.t = 34.5
    bar(146, 146)
    assert bar.eta is None and buf.getvalue().endswith("146/146 runs 34 s\n")


def test_eta_ignores_resumed_runs():
    """A resumed sweep starts with 100 of 146 done at once; its rate is that of the new runs only."""
    clock = _Clock()
    bar = Progress("sw", stream=io.StringIO(), clock=clock)
    bar(100, 146)
    for k in range(1, 20):
        clock.t = 5.0 + 2.0 * k  # one new run every 2 s after 7 s of start-up
        bar(100 + k, 146)
    assert bar.eta == pytest.approx((146 - 119) * 2.0)
