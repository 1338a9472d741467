"""``qbrl run`` and ``qbrl compare`` through ``qbrl.cli.main``."""

from __future__ import annotations

import csv
import io
import json

import pytest

from qbrl.cli import main
from qbrl.commands.run import Progress
from qbrl.experiments import STEP_COLUMNS


def run_json(capsys, argv):
    assert main(argv + ["--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_run_classical_json_and_csv(tmp_path, capsys):
    out = tmp_path / "steps.csv"
    doc = run_json(capsys, ["run", "tiger", "--agent", "classical", "--steps", "4", "--runs", "2",
                            "--samples", "3", "--seed", "5", "--out", str(out)])
    assert doc["command"] == "run" and doc["problem"] == "tiger" and doc["seed"] == 5
    [agent] = doc["agents"]
    assert agent["kind"] == "classical" and agent["planner"]["samples"]["belief"] == 3
    [summary] = doc["summary"]
    assert summary["runs"] == 2 and summary["reward"]["n"] == 2
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == 8 and tuple(rows[0]) == STEP_COLUMNS
    assert [r["t"] for r in rows] == ["0", "1", "2", "3"] * 2
    totals = {e["run"]: e["total_reward"] for e in doc["episodes"]}
    for run in (0, 1):
        mine = [float(r["reward"]) for r in rows if r["run"] == str(run)]
        assert sum(mine) == pytest.approx(totals[run])
    # the same command reproduces the same episodes
    again = run_json(capsys, ["run", "tiger", "--agent", "classical", "--steps", "4", "--runs", "2",
                              "--samples", "3", "--seed", "5"])
    assert again["episodes"] == doc["episodes"]


def test_run_table(capsys):
    assert main(["run", "robot", "--agent", "exact", "--steps", "3"]) == 0
    out = capsys.readouterr().out
    assert "robot: 1 run(s) x 3 steps" in out and "cum. reward" in out and "exact" in out


def test_run_quantum_ideal(capsys):
    doc = run_json(capsys, ["run", "tiger", "--agent", "quantum", "--backend", "ideal", "--steps", "2",
                            "--samples", "2"])
    assert doc["agents"][0]["planner"]["backend"] == "ideal"
    assert doc["summary"][0]["belief_queries"]["mean"] > 0


@pytest.mark.parametrize("protocol, names", [
    ("samples", ["classical", "quantum"]),
    ("budget", ["classical", "quantum"]),
    ("emulated", ["classical", "emulated"]),
])
def test_compare_protocols(capsys, protocol, names):
    doc = run_json(capsys, ["compare", "tiger", "--agents", "classical,quantum", "--protocol", protocol,
                            "--backend", "ideal", "--runs", "2", "--steps", "3", "--samples", "3"])
    assert [a["name"] for a in doc["agents"]] == names
    assert doc["protocol"] == protocol
    summ = {s["agent"]: s for s in doc["summary"]}
    assert summ["classical"]["cost_ratio"]["mean"] == pytest.approx(1.0)
    assert all(s["runs"] == 2 for s in doc["summary"])
    if protocol == "emulated":
        assert [a["emulation"] for a in doc["agents"]] == [False, True]


def test_compare_table_labels_the_emulation(capsys):
    assert main(["compare", "tiger", "--agents", "exact,classical", "--protocol", "emulated",
                 "--runs", "2", "--steps", "2"]) == 0
    out = capsys.readouterr().out
    assert "protocol emulated" in out and "mean ± s.e.m." in out
    assert main(["compare", "tiger", "--agents", "classical,emulated", "--runs", "1", "--steps", "1"]) == 0
    assert "emulation" in capsys.readouterr().out


@pytest.mark.parametrize("argv, match", [
    (["compare", "tiger", "--agents", "classical,wizard"], "unknown agent"),
    (["compare", "tiger", "--protocol", "samples", "--budget", "10"], "budget"),
    (["run", "tiger", "--agent", "classical", "--horizon", "0"], "horizon"),
    (["run", "tiger", "--agent", "classical", "--steps", "-1"], "steps"),
    (["run", "no-such-problem", "--agent", "exact"], "unknown problem"),
])
def test_bad_input_exits_2_with_one_line(capsys, argv, match):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert match in err and err.count("\n") == 1


def test_argparse_rejects_bad_flags(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["run", "tiger", "--agent", "oracle"])
    assert exc.value.code == 2
    with pytest.raises(SystemExit):
        main(["run", "tiger", "--budget", "lots"])
    assert "budget" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:  # --backend lists its choices
        main(["run", "tiger", "--backend", "qpu"])
    assert exc.value.code == 2
    assert "choose from 'aer', 'aer-mps', 'ideal', 'statevector'" in capsys.readouterr().err


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_progress_bar():
    stream = _Terminal()
    bar = Progress("qbrl run", enabled=True, stream=stream, width=10)
    bar(1, 4)
    bar(4, 4)
    text = stream.getvalue()
    assert "[##........] 1/4" in text and "[##########] 4/4" in text and text.endswith("\n")
    quiet = io.StringIO()
    Progress("x", enabled=False, stream=quiet)(1, 1)
    assert quiet.getvalue() == ""


def test_progress_on_a_pipe_writes_plain_lines():
    """Piped stderr (a log, CI) gets progress too: plain lines, no carriage returns, one at the end."""
    pipe = io.StringIO()  # not a terminal
    bar = Progress("qbrl run", stream=pipe, width=10, line_interval=0.0)
    assert bar.enabled  # on by default, terminal or not
    bar(1, 4)
    bar(4, 4)
    text = pipe.getvalue()
    assert "\r" not in text and text.splitlines() == [
        line for line in text.splitlines() if line.startswith("qbrl run [")]
    assert "1/4 episodes" in text and text.endswith("4/4 episodes 0 s\n")
    slow = io.StringIO()
    bar = Progress("x", stream=slow, line_interval=60.0)
    bar(1, 4)  # within the first minute: no line on a pipe ...
    bar(4, 4)  # ... but always the final one
    assert slow.getvalue().count("\n") == 1 and "4/4" in slow.getvalue()


def test_progress_flag_writes_to_stderr(capsys):
    assert main(["run", "tiger", "--agent", "exact", "--steps", "1", "--runs", "2", "--progress"]) == 0
    assert "2/2 episodes" in capsys.readouterr().err
