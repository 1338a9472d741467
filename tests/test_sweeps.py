"""Sweeps: configuration checks, executor equivalence (serial, process pool, Dask), resume."""

from __future__ import annotations

import io

import pytest

from qbrl.experiments.sweeps import (
    SWEEP_COLUMNS,
    SerialExecutor,
    Sweep,
    SweepConfig,
    SweepProgress,
    count_finished_runs,
    make_pool,
    read_rows,
    run_sweep,
    sweep_rows,
)

RUN = SWEEP_COLUMNS.index("run")
SEED = SWEEP_COLUMNS.index("seed")


def tiny_sweep(seed: int = 3) -> Sweep:
    return Sweep((
        SweepConfig("tiger", "classical", steps=3),
        SweepConfig("tiger", "quantum", backend="ideal", steps=3),
        SweepConfig("tiger", "quantum", backend="ideal", protocol="budget", steps=3),
        SweepConfig("robot", "emulated", samples=4, steps=2),
    ), runs=3, seed=seed)


def test_config_validation_and_hash():
    a = SweepConfig("tiger", "classical", samples=5, label="x", runs=7)
    b = SweepConfig("tiger", "classical", samples=5, label="y")
    assert a.hash() == b.hash() and len(a.hash()) == 12  # label and runs are not part of the records
    assert SweepConfig("tiger", "classical", samples=6).hash() != b.hash()
    assert SweepConfig("tiger", "classical").label == "tiger/samples/classical/l=5"
    with pytest.raises(ValueError, match="unknown agent 'q'"):
        SweepConfig("tiger", "q")
    with pytest.raises(ValueError, match="unknown protocol"):
        SweepConfig("tiger", "classical", protocol="fast")
    with pytest.raises(ValueError, match="samples must be an int >= 1"):
        SweepConfig("tiger", "classical", samples=0)
    with pytest.raises(ValueError, match="steps must be an int >= 0"):
        SweepConfig("tiger", "classical", steps=-1)
    with pytest.raises(ValueError, match="listed twice"):
        Sweep((b, SweepConfig("tiger", "classical", label="z")), runs=1)
    with pytest.raises(ValueError, match="runs must be a positive int"):
        Sweep((b,), runs=0)
    with pytest.raises(ValueError, match="scheduler must be"):
        make_pool("nowhere")


def test_rows_have_config_columns_and_common_random_numbers(tmp_path):
    sw = tiny_sweep()
    res = run_sweep(sw, tmp_path / "s.csv", executor=SerialExecutor())
    assert res.complete and res.done == 12 and res.skipped == 0
    rows = read_rows(res.path)
    assert tuple(rows[0]) == SWEEP_COLUMNS
    assert len(rows) == 3 * (3 + 3 + 3 + 2)
    hashes = {c.label: c.hash() for c in sw.configs}
    assert all(r["config_hash"] == hashes[r["label"]] for r in rows)
    # common random numbers: run r of every tiger configuration starts in the same hidden state
    for run in range(3):
        starts = {r["state"] for r in rows if r["problem"] == "tiger" and r["run"] == str(run) and r["t"] == "0"}
        assert len(starts) == 1
    assert len(read_rows(res.runs_path)) == 12


def test_executors_give_identical_csvs(tmp_path):
    distributed = pytest.importorskip("distributed")
    sw = tiny_sweep()
    paths = {}
    paths["serial"] = run_sweep(sw, tmp_path / "serial.csv", executor=SerialExecutor()).path
    with make_pool("process", workers=2) as ex:
        paths["process"] = run_sweep(sw, tmp_path / "process.csv", executor=ex).path
    with distributed.LocalCluster(n_workers=2, processes=False, dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        ex = client.get_executor()
        paths["dask"] = run_sweep(sw, tmp_path / "dask.csv", executor=ex).path
    ref = paths["serial"].read_bytes()
    assert ref.count(b"\n") == 1 + 33
    for name in ("process", "dask"):
        assert paths[name].read_bytes() == ref, name


def test_resume_after_interruption_gives_the_same_csv(tmp_path):
    sw = tiny_sweep(seed=11)
    full = run_sweep(sw, tmp_path / "full.csv", executor=SerialExecutor()).path.read_bytes()
    path = tmp_path / "part.csv"
    part = run_sweep(sw, path, executor=SerialExecutor(), stop_after=5)
    assert not part.complete and part.done == 5
    # a kill in the middle of writing the next run: a partial run and a truncated last line
    rows = path.read_text().splitlines(keepends=True)
    extra = run_sweep(sw, tmp_path / "other.csv", executor=SerialExecutor()).path.read_text().splitlines(keepends=True)
    done_keys = {(r.split(",")[0], r.split(",")[RUN]) for r in rows[1:]}
    pending = [r for r in extra[1:] if (r.split(",")[0], r.split(",")[RUN]) not in done_keys]
    path.write_text("".join(rows) + pending[0] + pending[1][: len(pending[1]) // 2])
    seen = []
    res = run_sweep(sw, path, executor=SerialExecutor(), progress=lambda d, t: seen.append((d, t)))
    assert res.complete and res.skipped == 5 and res.done == 7
    assert seen[0] == (5, 12) and seen[-1] == (12, 12)
    assert path.read_bytes() == full
    # a finished sweep resumes to nothing
    again = run_sweep(sw, path, executor=SerialExecutor())
    assert again.done == 0 and again.skipped == 12 and path.read_bytes() == full


def test_resume_keeps_the_runs_of_another_configuration(tmp_path):
    """Issue 12: resuming into a file of another sweep never drops its finished runs."""
    path = tmp_path / "s.csv"
    run_sweep(Sweep((SweepConfig("tiger", "exact", steps=1),), runs=1), path, executor=SerialExecutor())
    other = Sweep((SweepConfig("tiger", "classical", steps=1),), runs=1)
    res = run_sweep(other, path, executor=SerialExecutor())
    assert res.done == 1 and res.kept == 1 and res.complete
    rows = read_rows(path)
    assert [r["agent"] for r in rows] == ["classical", "exact"]  # this sweep first, kept runs after
    assert [r["agent"] for r in sweep_rows(rows, other)] == ["classical"]
    assert count_finished_runs(path) == 2
    res = run_sweep(other, path, executor=SerialExecutor(), resume=False)  # resume=False starts afresh
    assert res.done == 1 and {r["agent"] for r in read_rows(path)} == {"classical"}


def test_resume_with_another_seed_keeps_the_finished_runs(tmp_path):
    cfg = SweepConfig("tiger", "classical", steps=2)
    path = tmp_path / "s.csv"
    first = run_sweep(Sweep((cfg,), runs=2, seed=0), path, executor=SerialExecutor()).path.read_text()
    res = run_sweep(Sweep((cfg,), runs=2, seed=1), path, executor=SerialExecutor())
    assert res.done == 2 and res.kept == 2
    rows = read_rows(path)
    assert sorted({r["seed"] for r in rows}) == ["0", "1"] and len(rows) == 8
    # the seed-0 rows are the ones written before, unchanged
    before = first.splitlines()[1:]
    assert [ln for ln in path.read_text().splitlines()[1:] if ln.split(",")[SEED] == "0"] == before


def test_progress_bar():
    buf = io.StringIO()
    bar = SweepProgress("sw", enabled=True, stream=buf)
    bar(0, 4)
    bar(4, 4)
    assert "4/4 runs" in buf.getvalue() and buf.getvalue().endswith("\n")
    quiet = io.StringIO()
    SweepProgress(stream=quiet)(1, 2)  # not a terminal: a plain line every 5 s only, none yet
    assert quiet.getvalue() == ""


def test_resume_with_fewer_runs_keeps_the_extra_runs(tmp_path):
    cfg = SweepConfig("tiger", "classical", steps=2)
    path = tmp_path / "s.csv"
    three = run_sweep(Sweep((cfg,), runs=3), path, executor=SerialExecutor()).path.read_bytes()
    res = run_sweep(Sweep((cfg,), runs=2), path, executor=SerialExecutor())
    assert res.done == 0 and res.skipped == 2 and res.kept == 1
    assert sorted({r["run"] for r in read_rows(path)}) == ["0", "1", "2"]
    assert path.read_bytes() == three  # nothing lost, same canonical order
    ref = run_sweep(Sweep((cfg,), runs=2), tmp_path / "ref.csv", executor=SerialExecutor()).path
    assert sweep_rows(read_rows(path), Sweep((cfg,), runs=2)) == read_rows(ref)


def test_unreachable_dask_scheduler_fails_in_one_line_within_the_timeout():
    pytest.importorskip("distributed")
    import socket
    import time

    with socket.socket() as sock:  # a port nothing listens on
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=rf"cannot reach the Dask scheduler tcp://127.0.0.1:{port} within 2 s"):
        make_pool(f"tcp://127.0.0.1:{port}", timeout=2)
    assert time.perf_counter() - t0 < 10


def test_count_finished_runs_of_a_non_sweep_file(tmp_path):
    bad = tmp_path / "x.csv"
    bad.write_bytes(b"\xff\xfe garbage")
    assert count_finished_runs(bad) == 0
    assert count_finished_runs(tmp_path / "missing.csv") == 0


def test_make_executor_is_a_deprecated_alias_of_make_pool():
    import qbrl.experiments as E
    from qbrl.experiments import sweeps

    assert E.make_pool is make_pool and sweeps.make_executor is E.make_executor
    with pytest.warns(DeprecationWarning, match="make_pool"):
        ex = E.make_executor("serial")
    assert isinstance(ex, SerialExecutor)
    with pytest.warns(DeprecationWarning, match="make_pool"), pytest.raises(ValueError, match="scheduler must be"):
        E.make_executor("nowhere")


def test_a_run_resolves_its_configs_names_once(monkeypatch):
    """A configuration's names (agent, protocol, backend, schedule) become objects once per run,
    not per step: the worker builds one agent, whose planner holds the quantum executor and
    schedule for the whole episode."""
    from qbrl.experiments import sweeps

    built, planners = [], []
    real_agents, real_planner_for = sweeps.protocol_agents, sweeps.Agent.planner_for

    def agents(*args, **kwargs):
        built.extend(real_agents(*args, **kwargs))
        return built[-1:]

    def planner_for(self, belief):
        planner, ratio = real_planner_for(self, belief)
        planners.append(planner)
        return planner, ratio

    monkeypatch.setattr(sweeps, "protocol_agents", agents)
    monkeypatch.setattr(sweeps.Agent, "planner_for", planner_for)
    rows, _ = sweeps.run_task(SweepConfig("tiger", "quantum", backend="ideal", schedule="warm", steps=4), 0, 0)
    assert len(rows) == 4 and len(built) == 1
    estimator = built[0].planner.estimator
    assert not isinstance(estimator.executor, str) and not isinstance(estimator.schedule, str)
    assert len(planners) == 4 and all(p is built[0].planner for p in planners)  # one planner for every step


def test_a_config_refuses_unregistered_names_at_once():
    from qbrl.experiments.sweeps import SweepConfig

    with pytest.raises(ValueError, match=r"unknown backend 'qpu'.*'aer-mps'"):
        SweepConfig("tiger", "quantum", backend="qpu")
    with pytest.raises(ValueError, match=r"unknown schedule 'fastest'"):
        SweepConfig("tiger", "quantum", schedule="fastest")
    assert SweepConfig("tiger", "quantum", backend="aer-mps", schedule="adaptive").backend == "aer-mps"
