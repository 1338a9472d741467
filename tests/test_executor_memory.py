"""What the Aer executor keeps between calls is bounded (qbrl.quantum.aer.SizedLRU), and a
bounded cache still hits: the simulator's assembled circuits and the ladder circuits."""

from __future__ import annotations

import gc
import weakref

import numpy as np
import pytest
from qiskit import QuantumCircuit

import qbrl
import qbrl.quantum.aer as aer
from qbrl.compile import CompileCache, belief_update_template
from qbrl.quantum import rejection_sample
from qbrl.quantum.aer import ASSEMBLED_CACHE_BYTES, AerExecutor, SizedLRU

needs_fast_path = pytest.mark.skipif(aer.fast_path_problem() is not None,
                                     reason=f"fast path not usable here: {aer.fast_path_problem()}")


def test_sized_lru_bound_order_and_hits():
    lru = SizedLRU(100, size=len)
    for i in range(50):
        lru.put(i, "x" * (i % 7 + 10))
        assert lru.nbytes <= 100 and lru.nbytes == sum(len(lru._data[k][0]) for k in lru._data)
    assert len(lru) < 50 and lru.evictions == 50 - len(lru)
    newest = list(lru._data)
    assert newest == list(range(50 - len(lru), 50))  # the oldest went first
    oldest = newest[0]
    assert lru.get(oldest) is not None and lru.hits == 1  # a hit moves it to the end ...
    lru.put(1000, "y" * 12)
    assert oldest in lru and newest[1] not in lru  # ... so the next eviction takes the one after it
    assert lru.get(-1) is None and lru.misses == 1
    lru.put("big", "z" * 500)  # alone above the bound: kept, everything else goes
    assert list(lru._data) == ["big"] and lru.nbytes == 500
    lru.pop("big")
    assert len(lru) == 0 and lru.nbytes == 0
    with pytest.raises(ValueError):
        SizedLRU(-1, size=len)


def _random_circuit(i: int) -> QuantumCircuit:
    rng = np.random.default_rng(i)
    qc = QuantumCircuit(3)
    for _ in range(5 + i % 11):
        qc.u(*rng.uniform(0, 3, 3), int(rng.integers(3)))
        qc.cx(0, 1 + int(rng.integers(2)))
    qc.measure_all()
    return qc


@needs_fast_path
def test_simulator_cache_never_exceeds_its_bound_and_hits():
    bound = 40 * aer.AER_BYTES_PER_INSTRUCTION * 10  # about ten of these circuits
    sim = aer._assembling_simulator_class()(cache_bytes=bound)
    cache = sim._qbrl_assembled
    keep = []
    for i in range(120):  # many distinct circuits, some jobs with several
        circuits = [_random_circuit(i)] + ([_random_circuit(1000 + i)] if i % 3 == 0 else [])
        keep.extend(circuits)  # alive, so ids are not reused
        assert sim.run(circuits, shots=8, seed_simulator=i).result().success
        assert cache.nbytes <= bound and len(cache) >= 1
    assert cache.evictions > 0
    last = keep[-1]
    before = cache.hits
    entry = cache._data[id(last)][0]
    assert sim.run([last], shots=8, seed_simulator=0).result().success
    assert cache.hits == before + 1 and cache._data[id(last)][0] is entry  # a hit still hits


@needs_fast_path
def test_default_bound_keeps_a_planner_working_set():
    # every (action, observation) template of tiger and robot at k = 0..6 fits the default bound
    exe = AerExecutor(cache=CompileCache())
    n = 0
    for name in ("tiger", "robot"):
        d = qbrl.load(name)
        for a in range(d.n_actions):
            for o in range(d.n_observations):
                tpl = belief_update_template(d, a, o, cache=exe.cache)
                for k in range(7):
                    c = tpl.amplified(k, target=exe.target)
                    n += 512 + aer.AER_BYTES_PER_INSTRUCTION * len(c.data)
    assert n < ASSEMBLED_CACHE_BYTES
    d = qbrl.load("tiger")
    for _ in range(2):
        rejection_sample(d, [0.5, 0.5], 0, 0, accepted=30, backend=exe, rng=3)
    cache = exe.simulator._qbrl_assembled
    misses = cache.misses
    rejection_sample(d, [0.5, 0.5], 0, 0, accepted=30, backend=exe, rng=3)  # the same circuits again
    assert cache.misses == misses and cache.hits > 0 and cache.evictions == 0


def test_ladder_cache_bounded_and_holds_templates_weakly(monkeypatch):
    monkeypatch.setattr(aer, "LADDER_CACHE_BYTES", 200_000)
    exe = AerExecutor(ladder=True, cache=CompileCache())
    d = qbrl.load("tiger")
    tpls = [belief_update_template(d, a, o, cache=exe.cache) for a in range(d.n_actions) for o in range(2)]
    for depth in range(1, 25):
        for tpl in tpls:
            exe._ladder_circuit(tpl, depth)
            assert exe._ladder_cache.nbytes <= 200_000 or len(exe._ladder_cache) == 1
    assert exe._ladder_cache.evictions > 0
    c = exe._ladder_circuit(tpls[-1], 24)
    assert exe._ladder_circuit(tpls[-1], 24) is c  # a hit still hits
    # the ladder cache holds its template weakly: it keeps no template (nor network) alive
    other = CompileCache()
    tpl = belief_update_template(qbrl.load("robot"), 0, 0, cache=other)
    ref = weakref.ref(tpl)
    exe._ladder_circuit(tpl, 2)
    del tpl, other
    gc.collect()
    assert ref() is None
