"""The guarded Aer fast path (qbrl.quantum.aer_fastpath, importable from qbrl.quantum.aer): the
same counts as Aer's stock AerSimulator, bit for bit, for the same seed, on its own path and on the
jobs it hands to Aer's; the fallback to the stock class when the installed qiskit-aer is not the
one it was written for (one UserWarning) or QBRL_AER_FAST_PATH=0; and the oldest supported
qiskit-aer (pyproject's lower bound, which .ci/oldest.sh installs) is one the fast path runs on."""

from __future__ import annotations

import dataclasses
import re
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest
import qiskit_aer
from qiskit import QuantumCircuit
from qiskit.circuit import Parameter
from qiskit_aer import AerSimulator
from qiskit_aer.backends.aerbackend import AerBackend
from qiskit_aer.noise import NoiseModel, ReadoutError, depolarizing_error

import qbrl
import qbrl.quantum.aer as aer
import qbrl.quantum.aer_fastpath as fastpath
from qbrl.compile import CompileCache, belief_update_template
from qbrl.quantum import rejection_sample
from qbrl.quantum.aer import FAST_PATH_ENV, FAST_PATH_TESTED, AerExecutor, fast_path_problem, simulator_class
from qbrl.quantum.backends import AER_BASIS

INSTALLED_TESTED = fast_path_problem() is None
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def stock_env(monkeypatch):
    """No fast-path variable set and the once-only warning re-armed (restored afterwards)."""
    monkeypatch.delenv(FAST_PATH_ENV, raising=False)
    monkeypatch.setattr(fastpath, "_WARNED", False)
    return monkeypatch


def _template_circuits():
    """(circuit, parameter rows or None): parameterised templates B·G^k of tiger and robot,
    a 12-qubit 4x3 one, a circuit with a Parameter expression and one without parameters."""
    out = []
    cache = CompileCache()
    for name, pairs, ks in (("tiger", [(0, 0), (0, 1)], (0, 1, 3)), ("robot", [(0, 0), (1, 1)], (0, 2)),
                            ("4x3.95", [(0, 0)], (1,))):
        d = qbrl.load(name)
        for a, o in pairs:
            tpl = belief_update_template(d, a, o, cache=cache)
            rng = np.random.default_rng(len(out))
            beliefs = rng.dirichlet(np.ones(d.n_states), size=3)
            rows = tpl.parameter_table(beliefs)
            for k in ks:
                c = tpl.amplified(k, target=list(AER_BASIS))
                out.append((c, rows if c.num_parameters else None))
    x = Parameter("x")
    qc = QuantumCircuit(3)
    qc.h(0)
    qc.ry(2 * x + 0.1, 1)
    qc.rz(x * x, 0)
    qc.cx(0, 2)
    qc.measure_all()
    out.append((qc, np.array([[0.2], [0.9], [1.7]])))
    plain = QuantumCircuit(2)
    plain.h(0)
    plain.cx(0, 1)
    plain.measure_all()
    out.append((plain, None))
    return out


def _run(sim, circuits, rows, seed):
    binds = [{p: table[:, j].tolist() for j, p in enumerate(c.parameters)} if table is not None else {}
             for c, table in zip(circuits, rows)]
    kw = {"parameter_binds": binds} if any(binds) else {}
    res = sim.run(circuits, shots=257, seed_simulator=seed, max_parallel_threads=1, fusion_enable=False, **kw).result()
    assert res.success
    return [r.data.counts for r in res.results]


@pytest.mark.skipif(not INSTALLED_TESTED, reason=f"fast path not usable here: {fast_path_problem()}")
@pytest.mark.parametrize("seed", [0, 7, 123456789])
def test_fast_and_stock_counts_identical(seed):
    pairs = _template_circuits()
    circuits, rows = [c for c, _ in pairs], [r for _, r in pairs]
    fast, stock = aer._assembling_simulator_class()(), AerSimulator()
    want = _run(stock, circuits, rows, seed)
    assert _run(fast, circuits, rows, seed) == want  # first job: assembles
    assert _run(fast, circuits, rows, seed) == want  # second job: every circuit from the cache
    assert fast._qbrl_assembled.hits >= len(circuits)
    assert all(sum(cnt.values()) == 257 for cnt in want)
    for c, table in pairs:  # one circuit a job, from the cache
        assert _run(fast, [c], [table], seed + 1) == _run(stock, [c], [table], seed + 1)


@pytest.mark.skipif(not INSTALLED_TESTED, reason=f"fast path not usable here: {fast_path_problem()}")
def test_ladder_save_probabilities_identical():
    d = qbrl.load("tiger")
    exe = AerExecutor(ladder=True)
    tpl = belief_update_template(d, 0, 0, cache=exe.cache)
    c = exe._ladder_circuit(tpl, 4)
    table = tpl.parameter_table(np.array([[0.5, 0.5], [0.8, 0.2]]))
    binds = [{p: table[:, j].tolist() for j, p in enumerate(c.parameters)}]
    outs = []
    for sim in (aer._assembling_simulator_class()(), AerSimulator()):
        r = sim.run([c], shots=1, seed_simulator=3, parameter_binds=binds).result()
        outs.append([{k: np.asarray(v).tolist() for k, v in r.data(i).items()} for i in range(2)])
    assert outs[0] == outs[1]


@pytest.mark.skipif(not INSTALLED_TESTED, reason=f"fast path not usable here: {fast_path_problem()}")
@pytest.mark.parametrize("name, a, o, ladder", [("tiger", 0, 1, None), ("robot", 1, 1, None), ("tiger", 0, 0, True)])
def test_executor_samples_identical_on_both_paths(stock_env, name, a, o, ladder):
    d = qbrl.load(name)
    b = d.initial_belief()
    fast = AerExecutor(ladder=ladder)
    stock_env.setenv(FAST_PATH_ENV, "0")
    stock = AerExecutor(ladder=ladder)
    assert fast.fast_path and not stock.fast_path and type(stock.simulator) is AerSimulator
    for exe_seed in (5, 6):
        s1, st1 = rejection_sample(d, b, a, o, accepted=60, backend=fast, rng=exe_seed)
        s2, st2 = rejection_sample(d, b, a, o, accepted=60, backend=stock, rng=exe_seed)
        assert np.array_equal(s1, s2) and st1.queries == st2.queries and st1.queries == st2.queries
        assert dataclasses.replace(st1, wall_s=0.0, simulation_s=0.0) == dataclasses.replace(st2, wall_s=0.0, simulation_s=0.0)


def test_untested_version_falls_back_with_one_warning(stock_env):
    stock_env.setattr(qiskit_aer, "__version__", "0.99.1")
    assert "0.99.1" in fast_path_problem()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        exes = [AerExecutor() for _ in range(3)]
        assert simulator_class() is AerSimulator
    msgs = [w for w in caught if issubclass(w.category, UserWarning)]
    assert len(msgs) == 1, [str(w.message) for w in msgs]
    text = str(msgs[0].message)
    assert "0.99.1" in text and "stock" in text and FAST_PATH_ENV in text
    assert msgs[0].filename == __file__  # it points at the code that built the executor
    for exe in exes:
        assert not exe.fast_path and type(exe.simulator) is AerSimulator
    s, st = rejection_sample(qbrl.load("tiger"), [0.5, 0.5], 0, 0, accepted=10, backend=exes[0], rng=1)
    assert st.accepted == 10 and len(s) == 10


def test_changed_private_signature_falls_back(stock_env):
    def _convert_binds(self, circuits, parameter_binds, idx_maps=None, *, extra=None):
        raise AssertionError("never called")

    stock_env.setattr(AerBackend, "_convert_binds", _convert_binds)
    why = fast_path_problem()
    assert why is not None and "_convert_binds" in why and qiskit_aer.__version__ in why
    with pytest.warns(UserWarning, match="stock AerSimulator"):
        exe = AerExecutor()
    assert not exe.fast_path


def test_missing_private_method_falls_back(stock_env):
    stock_env.delattr(AerBackend, "_execute_circuits_job")
    assert "_execute_circuits_job is missing" in fast_path_problem()


@pytest.mark.parametrize("value", ["0", "false", "OFF", " no "])
def test_env_variable_forces_stock_path_silently(stock_env, value):
    stock_env.setenv(FAST_PATH_ENV, value)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        exe = AerExecutor()
    assert not exe.fast_path and type(exe.simulator) is AerSimulator


@pytest.mark.skipif(not INSTALLED_TESTED, reason=f"fast path not usable here: {fast_path_problem()}")
@pytest.mark.parametrize("value", [None, "1", "yes"])
def test_fast_path_by_default(stock_env, value):
    if value is not None:
        stock_env.setenv(FAST_PATH_ENV, value)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        exe = AerExecutor()
    assert exe.fast_path and type(exe.simulator) is aer._assembling_simulator_class()


def _series(version: str) -> tuple[int, int]:
    m = re.match(r"(\d+)\.(\d+)", version)
    assert m is not None, version
    return int(m[1]), int(m[2])


def _aer_lower_bound() -> str:
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]["dependencies"]
    (spec,) = [d for d in deps if re.match(r"qiskit-aer\s*>=", d)]
    return spec.split(">=", 1)[1].strip()


def test_oldest_supported_aer_is_a_tested_series_and_oldest_sh_runs_it():
    """pyproject's lower bound of qiskit-aer is a series the fast path is written for, and
    .ci/oldest.sh installs exactly that version and runs this file (so the oldest Aer runs the
    identity tests above, not only the fallback)."""
    low = _aer_lower_bound()
    assert _series(low) in FAST_PATH_TESTED, (low, FAST_PATH_TESTED)
    script = (ROOT / ".ci" / "oldest.sh").read_text(encoding="utf-8")
    assert f'AER="${{AER:-qiskit-aer=={low}}}"' in script
    assert "tests/test_aer_fastpath.py" in script


def test_tested_series_takes_the_fast_path():
    """On a qiskit-aer of a tested series (the oldest supported one included) the guard finds
    nothing, so the fast-path tests here run instead of being skipped."""
    installed = qiskit_aer.__version__
    if _series(installed) not in FAST_PATH_TESTED:
        pytest.skip(f"qiskit-aer {installed} is not a tested series: the fallback tests cover it")
    assert fast_path_problem() is None
    assert simulator_class() is aer._assembling_simulator_class()


def _noise_model() -> NoiseModel:
    nm = NoiseModel()
    nm.add_all_qubit_quantum_error(depolarizing_error(0.05, 1), ["u", "sx", "x", "rz", "ry"])
    nm.add_all_qubit_quantum_error(depolarizing_error(0.1, 2), ["cx"])
    nm.add_all_qubit_readout_error(ReadoutError([[0.97, 0.03], [0.05, 0.95]]))
    return nm


@pytest.mark.skipif(not INSTALLED_TESTED, reason=f"fast path not usable here: {fast_path_problem()}")
def test_jobs_on_aers_own_path_are_identical_to_stock():
    """What the fast path hands to Aer's own code (a noise model as an option or a run option, one
    circuit twice in a job) gives the stock counts and assembles nothing; unbound parameters fail
    as they do on the stock simulator."""
    pairs = _template_circuits()
    circuits, rows = [c for c, _ in pairs[:3]], [r for _, r in pairs[:3]]
    cls, nm = aer._assembling_simulator_class(), _noise_model()
    by_option = cls(noise_model=nm)
    assert _run(by_option, circuits, rows, 4) == _run(AerSimulator(noise_model=nm), circuits, rows, 4)
    by_run = cls()
    want = AerSimulator().run(circuits[:1], shots=300, seed_simulator=8, noise_model=nm,
                              parameter_binds=[{p: rows[0][:, j].tolist() for j, p in enumerate(circuits[0].parameters)}])
    got = by_run.run(circuits[:1], shots=300, seed_simulator=8, noise_model=nm,
                     parameter_binds=[{p: rows[0][:, j].tolist() for j, p in enumerate(circuits[0].parameters)}])
    assert [r.data.counts for r in got.result().results] == [r.data.counts for r in want.result().results]
    twice = cls()
    assert _run(twice, circuits[:1] * 2, rows[:1] * 2, 5) == _run(AerSimulator(), circuits[:1] * 2, rows[:1] * 2, 5)
    for sim in (by_option, by_run, twice):
        assert len(sim._qbrl_assembled) == 0
    errors = []
    for sim in (cls(), AerSimulator()):
        with pytest.raises(Exception) as info:
            sim.run(circuits[:1], shots=10, seed_simulator=1).result()
        errors.append((type(info.value), str(info.value)))
    assert errors[0] == errors[1]
