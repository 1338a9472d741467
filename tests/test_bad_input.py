"""Issue 12: every kind of bad input ends in qbrl's own error naming the culprit, in seconds.

One test per category of the issue (plain data, files, size, outputs, CLI), a fuzz test of random
bytes and random mutations, and subprocess tests of Ctrl-C (exit 130, the old file intact).
"""

from __future__ import annotations

import copy
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import qbrl
from qbrl.cli import main
from qbrl.errors import LimitExceeded, ModelError, ParseError

ROOT = Path(__file__).resolve().parents[1]
QBRL = [sys.executable, "-m", "qbrl.cli"]


def spec() -> dict:
    return {
        "states": {"s": ["a", "b"]}, "actions": {"act": ["stay", "go"]},
        "observations": {"o": ["x", "y"]}, "rewards": {"r": [0.0, 1.0]},
        "parents": {"s'": ["s", "act"], "o": ["s'"], "r": ["s"]},
        "cpts": {"s'": [[[0.9, 0.1], [0.5, 0.5]], [[0.2, 0.8], [0.5, 0.5]]], "o": [[0.8, 0.2], [0.3, 0.7]],
                 "r": [[1.0, 0.0], [0.0, 1.0]]},
        "discount": 0.9, "initial_belief": [0.5, 0.5],
    }


# ---------------------------------------------------------------------------------- plain data
@pytest.mark.parametrize("mutate, match", [
    (lambda d: d["cpts"].__setitem__("o", [[0.8, 0.2], [0.3]]), r"CPT of 'o': not a table of numbers"),
    (lambda d: d["cpts"].__setitem__("o", [["high", "low"], [0.3, 0.7]]), r"CPT of 'o'"),
    (lambda d: d["cpts"].__setitem__("o", "uniform"), r"CPT of 'o': expected numbers, got the string"),
    (lambda d: d["cpts"].__setitem__("o", None), r"CPT of 'o'"),
    (lambda d: d.__setitem__("discount", "high"), r"discount must be a number.*'high'"),
    (lambda d: d.__setitem__("discount", True), r"discount must be a number"),
    (lambda d: d.__setitem__("discount", 1.5), r"discount must be in \(0, 1\]"),
    (lambda d: d.__setitem__("initial_belief", "uniform"), r"initial belief: expected numbers"),
    (lambda d: d.__setitem__("initial_belief", [0.5, "x"]), r"initial belief"),
    (lambda d: d["observations"].__setitem__("o", "xy"), r"variable 'o': values must be a list.*string 'xy'"),
    (lambda d: d["observations"].__setitem__("o", 7), r"variable 'o': values must be a list"),
    (lambda d: d["observations"].__setitem__("o", [["x"], ["y"]]), r"variable 'o': value \['x'\] is not a plain label"),
    (lambda d: d["observations"].__setitem__("o", ["1", "0"]), r"variable 'o': value '1' at position 0"),
    (lambda d: d["actions"].__setitem__("act", [1, 2]), r"variable 'act': value 1 at position 0"),
    (lambda d: d["parents"].__setitem__("o", "s'"), r"parents of 'o' must be a list"),
    (lambda d: d["parents"].__setitem__("o", [3]), r"variable 'o': parent 3 is not a variable name"),
    (lambda d: d.__setitem__("states", ["s"]), r"network spec 'states' must be a dict"),
    (lambda d: d.__setitem__("cpts", [1, 2]), r"network spec 'cpts' must be a dict"),
    (lambda d: d.__setitem__("name", 5), r"network name must be a non-empty string"),
    (lambda d: d.__setitem__("beliefs", [0.5, 0.5]), r"unknown keys in network spec: \['beliefs'\]"),
])
def test_plain_data_errors_name_the_entry(mutate, match):
    d = spec()
    mutate(d)
    with pytest.raises(ModelError, match=match):
        qbrl.DynamicDecisionNetwork.from_dict(d)


def test_from_dict_of_a_non_dict():
    with pytest.raises(ModelError, match="must be a dict, got list"):
        qbrl.DynamicDecisionNetwork.from_dict([1, 2])


def test_labels_and_indices_have_one_meaning():
    d = spec()
    d["actions"]["act"] = [0, 1]  # integer labels in order: label == index
    ddn = qbrl.DynamicDecisionNetwork.from_dict(d)
    assert ddn.action_index(1) == ddn.action_index("1") == 1
    assert ddn.action_index(0) == ddn.action_index("0") == 0
    d["actions"]["act"] = ["0", "1"]  # digit strings in order: the same
    ddn = qbrl.DynamicDecisionNetwork.from_dict(d)
    assert ddn.action_index(1) == ddn.action_index("1") == 1
    assert "int is always an index" in ddn.label_rule


def test_one_action_network_works_everywhere_a_single_action_makes_sense():
    from qbrl.exact import belief_update
    from qbrl.planning import LookaheadPlanner
    from qbrl.quantum import rejection_sample

    d = spec()
    d["actions"] = {"act": ["wait"]}
    d["cpts"]["s'"] = [[[0.9, 0.1]], [[0.2, 0.8]]]
    ddn = qbrl.DynamicDecisionNetwork.from_dict(d)
    b = belief_update(ddn, ddn.initial_belief(), 0, "x")
    assert b.sum() == pytest.approx(1.0)
    assert LookaheadPlanner(ddn, horizon=2).plan(ddn.initial_belief()).action == 0
    s, st = rejection_sample(ddn, ddn.initial_belief(), 0, "x", accepted=3, backend="statevector", rng=0)
    assert s.shape == (3, 1) and st.accepted == 3


# ---------------------------------------------------------------------------------- files
HMM = """discount: 0.9
values: reward
states: rain sun
actions: wait
observations: umbrella none
T: wait
0.7 0.3
0.3 0.7
O: wait
0.9 0.1
0.2 0.8
R: wait : rain : * : * 1.0
"""


def test_a_cassandra_file_loads_by_content_whatever_its_name(tmp_path):
    for name in ("weather", "weather.txt", "weather.POMDP"):
        (tmp_path / name).write_text(HMM)
        ddn = qbrl.load(tmp_path / name)
        assert ddn.n_actions == 1 and ddn.states == ("state",)
    (tmp_path / "notes.txt").write_text("hello world\n")
    with pytest.raises(ParseError, match="notes.txt"):
        qbrl.load(str(tmp_path / "notes.txt"))
    with pytest.raises(IsADirectoryError):
        qbrl.load(tmp_path)
    with pytest.raises(FileNotFoundError):
        qbrl.load(tmp_path / "missing.pomdp")


@pytest.mark.parametrize("bad", [None, 3, 2.5, b"tiger", ["tiger"]])
def test_load_of_a_non_path_names_the_argument(bad):
    with pytest.raises(TypeError, match=r"load\(spec\): spec must be"):
        qbrl.load(bad)


def test_load_of_an_empty_string():
    with pytest.raises(ValueError, match="spec is empty"):
        qbrl.load("  ")


def test_one_action_file_in_track_inspect_and_run(tmp_path, capsys):
    f = tmp_path / "weather"
    f.write_text(HMM)
    assert main(["track", str(f), "--steps", "2"]) == 0
    assert main(["inspect", str(f), "--action", "wait", "--observation", "umbrella", "--json"]) == 0
    assert main(["run", str(f), "--agent", "classical", "--steps", "2", "--json"]) == 0
    capsys.readouterr()


# ---------------------------------------------------------------------------------- size
@pytest.mark.parametrize("text, match", [
    ("random:states=3,obs=2,max_parents=2,values=100000", "values=100000 is above the limit"),
    ("random:states=100000000,obs=1,max_parents=1", "states=100000000 is above the limit"),
    ("random:states=30,obs=2,max_parents=2", "joint states"),
    ("random:states=2,obs=2,max_parents=2,values=2000,obs_values=2000", "CPT of"),
    ("random:states=2,obs=1,max_parents=1,seed=99999999999999999999", "far too large"),
])
def test_random_spec_bounds_come_first(text, match):
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=match):
        qbrl.load(text)
    assert time.perf_counter() - t0 < 1.0


def test_cli_size_guards_answer_in_seconds(capsys):
    t0 = time.perf_counter()
    assert main(["inspect", "tiger", "--k", "100000"]) == 2
    assert main(["run", "random:states=15,obs=2,max_parents=2", "--agent", "quantum", "--steps", "1"]) == 2
    assert main(["run", "gridworld", "--agent", "exact", "--horizon", "6", "--steps", "1"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert time.perf_counter() - t0 < 20
    assert len(err) == 3
    assert "k=100000 is above the limit" in err[0]
    assert "33 qubits" in err[1] and "memory limit of 4 GiB" in err[1] and "--memory-limit" in err[1]
    assert "lookahead tree" in err[2] and "--max-tree-size" in err[2]


def test_cli_limits_can_be_raised(capsys):
    assert main(["run", "gridworld", "--agent", "exact", "--horizon", "5", "--steps", "1", "--max-tree-size", "10"]) == 2
    assert "limit of 10" in capsys.readouterr().err
    assert main(["run", "tiger", "--agent", "quantum", "--steps", "1", "--samples", "2", "--memory-limit", "1KiB"]) == 0
    assert main(["run", "tiger", "--agent", "quantum", "--steps", "1", "--memory-limit", "lots"]) == 2
    assert "memory size 'lots'" in capsys.readouterr().err


# ---------------------------------------------------------------------------------- outputs
def test_out_is_checked_before_any_work(tmp_path, capsys):
    cases = [
        ([str(tmp_path)], "is a folder"),
        ([str(tmp_path / "missing" / "x.csv")], "does not exist"),
    ]
    (tmp_path / "old.csv").write_text("precious\n")
    cases.append(([str(tmp_path / "old.csv")], "exists; pass --force"))
    for out, match in cases:
        t0 = time.perf_counter()
        # 5000 steps would take minutes: the refusal must come first
        assert main(["run", "tiger", "--agent", "exact", "--steps", "5000", "--out", *out]) == 2
        assert time.perf_counter() - t0 < 5
        err = capsys.readouterr().err
        assert match in err and err.count("\n") == 1
    assert (tmp_path / "old.csv").read_text() == "precious\n"
    assert main(["run", "tiger", "--agent", "exact", "--steps", "2", "--out", str(tmp_path / "old.csv"), "--force"]) == 0
    assert (tmp_path / "old.csv").read_text().startswith("problem,agent")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.csv"]  # no temporary file left


def test_reproduce_out_a_file_is_one_line(tmp_path, capsys):
    f = tmp_path / "f"
    f.write_text("x")
    assert main(["reproduce", "--quick", "--out", str(f)]) == 2
    err = capsys.readouterr().err
    assert "is a file; give a folder" in err and err.count("\n") == 1


def test_inspect_outputs_are_checked_first(tmp_path, capsys):
    (tmp_path / "c.qasm").write_text("old")
    assert main(["inspect", "tiger", "--qasm", str(tmp_path / "c.qasm")]) == 2
    assert "pass --force" in capsys.readouterr().err
    assert main(["inspect", "tiger", "--qasm", str(tmp_path / "c.qasm"), "--force"]) == 0
    assert (tmp_path / "c.qasm").read_text().startswith("OPENQASM 3")


# ---------------------------------------------------------------------------------- CLI
def test_help_imports_no_qiskit_and_is_fast():
    code = ("import sys, time; t = time.perf_counter(); from qbrl.cli import build_parser; build_parser(); "
            "print(time.perf_counter() - t, [m for m in ('qiskit', 'qiskit_aer', 'numpy') if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT).stdout
    seconds, mods = out.split(" ", 1)
    assert mods.strip() == "[]"
    assert float(seconds) < 0.5


@pytest.mark.parametrize("cmd", [[], ["track"], ["inspect"], ["run"], ["compare"], ["reproduce"]])
def test_help_texts_have_no_rest_markup(cmd, capsys):
    with pytest.raises(SystemExit) as exc:
        main([*cmd, "--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    for markup in ("``", ":class:", ":func:", ":mod:", ":meth:"):
        assert markup not in text, markup


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"qbrl {qbrl.__version__}"


def test_mistyped_flag_shows_that_subcommands_usage(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["run", "tiger", "--stesp", "3"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: qbrl run") and "--stesp (did you mean --steps?)" in err


def test_choices_are_those_of_the_library():
    from qbrl.commands import compare, run
    from qbrl.experiments import AGENT_KINDS, PROTOCOLS
    from qbrl.quantum.registry import backend_names

    assert run.AGENT_KINDS == AGENT_KINDS and compare.PROTOCOLS == PROTOCOLS
    assert tuple(run.BACKENDS) == backend_names("cli")  # the one registry


def test_an_internal_error_is_one_line(monkeypatch, capsys):
    from qbrl.commands import track

    def boom(args):
        raise ZeroDivisionError("deliberate")

    monkeypatch.setattr(track, "run", boom)
    assert main(["track", "tiger"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "internal error: ZeroDivisionError: deliberate" in err and "--traceback" in err
    with pytest.raises(ZeroDivisionError):
        main(["--traceback", "track", "tiger"])


def test_the_main_job_explains_itself(capsys):
    assert main(["compare", "tiger", "--agents", "classical,quantum", "--backend", "ideal", "--runs", "3",
                 "--steps", "3", "--no-progress"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "H = 2: lookahead depth" in out and "l = 5: accepted samples per belief update" in out
    assert "below 1 it paid more" in out and "the paper's ideal ratio" in out
    assert "cum. reward quantum − classical" in out and "s.e.m." in out
    assert "docs/results.md" in out


# ---------------------------------------------------------------------------------- fuzz
VALID_POMDP = (ROOT / "tests" / "data").rglob("*.pomdp")


def _mutations(rng: np.random.Generator, value, depth: int = 0):
    """A random mutation of plain data: a replaced, dropped or retyped entry somewhere inside."""
    junk = [None, "x", "", -1, 0, 1, 2.5, float("nan"), float("inf"), [], {}, [[]], [1, "a"], True, "ny",
            10**12, [0.5, 0.5, 0.5], {"a": 1}]
    if isinstance(value, dict) and value and depth < 4:
        out = dict(value)
        key = list(out)[int(rng.integers(len(out)))]
        roll = rng.random()
        if roll < 0.15:
            del out[key]
        elif roll < 0.3:
            out[[None, 3, 2.5, "", "extra", "s", True][int(rng.integers(7))]] = 1
        else:
            out[key] = _mutations(rng, out[key], depth + 1)
        return out
    if isinstance(value, list) and value and depth < 6 and rng.random() < 0.7:
        out = list(value)
        i = int(rng.integers(len(out)))
        if rng.random() < 0.2:
            del out[i]
        else:
            out[i] = _mutations(rng, out[i], depth + 1)
        return out
    return copy.deepcopy(junk[int(rng.integers(len(junk)))])


def test_fuzz_mutated_dicts_end_in_model_errors():
    rng = np.random.default_rng(12)
    t0 = time.perf_counter()
    outcomes = {"ok": 0, "error": 0}
    for _ in range(400):
        d = _mutations(rng, spec())
        try:
            ddn = qbrl.DynamicDecisionNetwork.from_dict(d)
        except ModelError:
            outcomes["error"] += 1
            continue
        except Exception as exc:  # noqa: BLE001 - the point of the test
            pytest.fail(f"{type(exc).__name__}: {exc} for {d!r}")
        from qbrl.exact import belief_update

        belief_update(ddn, ddn.initial_belief(), 0, 0)  # an accepted network must work
        outcomes["ok"] += 1
    assert outcomes["error"] > 200 and outcomes["ok"] > 5
    assert time.perf_counter() - t0 < 30


def _valid_file_texts() -> list[str]:
    from qbrl.problems.pomdp import format_pomdp

    texts = [HMM] + [format_pomdp(qbrl.load(n), reward="expected") for n in ("tiger", "robot")]
    texts += [p.read_text() for p in sorted(VALID_POMDP)][:3]
    return texts


def test_fuzz_random_bytes_and_mutated_files_end_in_parse_errors(tmp_path):
    rng = np.random.default_rng(7)
    texts = _valid_file_texts()
    f = tmp_path / "fuzz"
    t0 = time.perf_counter()
    parsed = refused = 0
    for i in range(300):
        if i % 3 == 0:
            data = rng.bytes(int(rng.integers(0, 400)))
        else:
            text = texts[int(rng.integers(len(texts)))]
            toks = text.split(" ") if rng.random() < 0.5 else text.split("\n")
            for _ in range(int(rng.integers(1, 4))):
                j = int(rng.integers(len(toks)))
                roll = rng.random()
                if roll < 0.3:
                    del toks[j]
                elif roll < 0.6:
                    toks[j] = str(rng.choice(["0", "-1", "1e400", "nan", "*", ":", "T:", "states:", "99999",
                                              "é", "\x00", "1.5", "reset", "uniform", "a b"]))
                else:
                    toks.insert(j, toks[int(rng.integers(len(toks)))])
            data = (" " if toks is not None and " " in text else "\n").join(toks).encode("utf-8", "replace")
        f.write_bytes(data)
        t1 = time.perf_counter()
        try:
            qbrl.load(f)
            parsed += 1
        except (ParseError, LimitExceeded):
            refused += 1
        except Exception as exc:  # noqa: BLE001 - the point of the test
            pytest.fail(f"{type(exc).__name__}: {exc} for {data[:200]!r}")
        assert time.perf_counter() - t1 < 5, data[:200]
    assert refused > 100
    assert time.perf_counter() - t0 < 60


def test_fuzz_cli_arguments_never_trace(capsys):
    rng = np.random.default_rng(3)
    words = ["tiger", "robot", "random:states=2", "random:", "--steps", "-1", "0", "x", "--horizon", "--samples",
             "--actions", "fly", "--seed", "-5", "--k", "--observation", "9", "--action", "--budget", "auto",
             "--runs", "--memory-limit", "--agents", "wizard,", "--protocol", "budget", "1e3", "", "random:states=0"]
    for _ in range(60):
        cmd = str(rng.choice(["track", "inspect", "run", "compare"]))
        argv = [cmd] + [str(w) for w in rng.choice(words, size=int(rng.integers(0, 6)))]
        if cmd in ("run", "compare"):
            argv += ["--agent" if cmd == "run" else "--agents", "exact", "--steps", "1"][: 2 if cmd == "run" else 2]
        try:
            rc = main(argv)
        except SystemExit as exc:  # argparse usage errors
            rc = exc.code
        out = capsys.readouterr()
        assert rc in (0, 2), (argv, out.err)
        assert "Traceback" not in out.err, argv
        if rc == 2 and not out.err.startswith("usage:"):
            assert out.err.count("\n") == 1, (argv, out.err)


# ---------------------------------------------------------------------------------- interrupts
def _interrupt(argv: list[str], *, after: float, cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([*QBRL, *argv], cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    time.sleep(after)
    os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C in a terminal does: the whole process group
    out, err = proc.communicate(timeout=60)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


@pytest.mark.skipif(os.name != "posix", reason="POSIX signals")
def test_ctrl_c_exits_130_in_one_line_and_keeps_the_old_file(tmp_path):
    out = tmp_path / "runs.csv"
    out.write_text("old,content\n")
    res = _interrupt(["run", "tiger", "--agent", "classical", "--steps", "100000", "--out", str(out), "--force"],
                     after=4.0, cwd=tmp_path)
    assert res.returncode == 130, res.stderr
    lines = [ln for ln in res.stderr.splitlines() if "episodes" not in ln]
    assert lines == [f"qbrl run: interrupted; no episode had finished ({out} is unchanged); rerun the command to start again"]
    assert out.read_text() == "old,content\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["runs.csv"]


WRITER = """
import sys, time
from qbrl.io import atomic_write
with atomic_write(sys.argv[1]) as fh:
    for i in range(10**9):
        fh.write(f"{i:012d}\\n")
        if i == 1000:
            print("writing", flush=True)
"""


@pytest.mark.skipif(os.name != "posix", reason="POSIX signals")
def test_sigint_while_writing_leaves_the_old_file_intact(tmp_path):
    target = tmp_path / "data.txt"
    target.write_text("old\n")
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(target)], stdout=subprocess.PIPE, text=True,
                            stderr=subprocess.PIPE, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert proc.stdout.readline().strip() == "writing"
    time.sleep(0.3)
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=60)
    assert proc.returncode != 0
    assert target.read_text() == "old\n"  # the old file, never a half-written new one
    assert sorted(p.name for p in tmp_path.iterdir()) == ["data.txt"]


def test_reproduce_resume_keeps_other_seeds(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    out = tmp_path / "r"
    base = ["reproduce", "--quick", "--problems", "tiger", "--runs", "1", "--steps", "1", "--aer-steps", "1",
            "--scheduler", "serial", "--bench-json", str(_bench_json(tmp_path)), "--out", str(out)]
    assert main([*base, "--seed", "0", "--no-progress"]) == 0
    n0 = len((out / "sweep.csv").read_text().splitlines())
    assert (out / "figures" / "fig2_reward_difference.png").exists()  # figures under --out by default
    assert main([*base, "--seed", "1", "--no-progress"]) == 0
    rows = (out / "sweep.csv").read_text().splitlines()
    assert len(rows) == 2 * n0 - 1  # both seeds' runs, one header
    assert "other finished runs kept" in capsys.readouterr().out
    table = json.loads((out / "table.json").read_text())
    assert table["sweep"]["runs_kept_other"] > 0
    assert main([*base, "--seed", "1", "--no-resume", "--no-progress"]) == 2
    assert "pass --force" in capsys.readouterr().err


def _bench_json(tmp_path: Path) -> Path:
    f = tmp_path / "bench.json"
    f.write_text(json.dumps({"backend": "test", "points": [
        {"method": m, "p": p, "queries_per_accepted": 1 / p, "stderr": 0.1, "limit": 1 / p}
        for m in ("classical", "exponential", "warm", "optimal") for p in (0.5, 0.1)]}))
    return f
