"""qbrl.experiments.pomcp: the pomdp-py adapter against the network's own CPTs, POMCP's decisions,
the timed qbrl runner against run_episode, and scripts/bench_pomcp.py --quick.

Reference tables are built here by indexing every CPT at every joint assignment (a hand
computation of P(s', o | s, a) = Π CPTs), independent of qbrl.exact.
"""

from __future__ import annotations

import importlib.util
import json
import random
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

import qbrl
from qbrl.exact import expected_reward
from qbrl.experiments import make_agent, run_agents
from qbrl.experiments.pomcp import (
    UPDATE_KINDS,
    POMCPConfig,
    PomdpPyModel,
    import_pomdp_py,
    run_agent_episode,
    run_pomcp_episode,
)

ROOT = Path(__file__).resolve().parents[1]
needs_pomdp_py = pytest.mark.skipif(importlib.util.find_spec("pomdp_py") is None,
                                    reason="pomdp-py is not installed (pip install 'qbrl[pomcp]')")
FACTORED = "random:states=6,obs=3,max_parents=2,seed=1"


def brute_tables(ddn) -> tuple[np.ndarray, np.ndarray]:
    """``K (A, S, S, O)`` = Π over next-state and observation CPTs at every joint assignment, and
    ``Z (A, S, O)`` = Π over observation CPTs (networks whose observations have no slice-t parent)."""
    order = [*ddn.states, *ddn.actions, *ddn.next_states, *ddn.observations]
    grid = dict(zip(order, np.indices([ddn.card(n) for n in order]).reshape(len(order), -1)))
    p = np.ones(next(iter(grid.values())).size)
    for n in [*ddn.next_states, *ddn.observations]:
        p = p * ddn.cpt(n)[tuple(grid[q] for q in ddn.parents(n)) + (grid[n],)]
    S, A, nO = ddn.n_states, ddn.n_actions, ddn.n_observations
    K = p.reshape(S, A, S, nO).transpose(1, 0, 2, 3)
    zo = [*ddn.actions, *ddn.next_states, *ddn.observations]
    zgrid = dict(zip(zo, np.indices([ddn.card(n) for n in zo]).reshape(len(zo), -1)))
    z = np.ones(next(iter(zgrid.values())).size)
    for n in ddn.observations:
        z = z * ddn.cpt(n)[tuple(zgrid[q] for q in ddn.parents(n)) + (zgrid[n],)]
    return K, z.reshape(A, S, nO)


def test_missing_pomdp_py_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "pomdp_py", None)  # makes `import pomdp_py` raise ImportError
    with pytest.raises(ImportError, match=r"qbrl\[pomcp\]"):
        import_pomdp_py()


@needs_pomdp_py
@pytest.mark.parametrize("spec", ["tiger", FACTORED])
def test_adapter_probabilities_equal_the_network_tables(spec):
    ddn = qbrl.load(spec)
    model = PomdpPyModel(ddn)
    K, Z = brute_tables(ddn)
    T = K.sum(axis=3)
    np.testing.assert_allclose(model.tables.K, K, rtol=0, atol=1e-12)
    np.testing.assert_allclose(model.tables.Z, Z, rtol=0, atol=1e-12)
    rng = random.Random(0)
    agent = model.agent(POMCPConfig(num_sims=1), rng)
    ns = model.ns
    for a in range(ddn.n_actions):
        for s in range(0, ddn.n_states, max(1, ddn.n_states // 8)):
            onehot = np.eye(ddn.n_states)[s]
            assert model.tables.reward_mean[a, s] == pytest.approx(expected_reward(ddn, onehot, a), abs=1e-12)
            for sp in range(ddn.n_states):
                got = agent.transition_model.probability(ns.State(sp), ns.State(s), model.actions[a])
                assert got == pytest.approx(T[a, s, sp], abs=1e-12)
                if T[a, s, sp] == 0:
                    continue
                drawn = ns.State(sp)
                drawn.prev = s  # a state as the adapter's transition draws it: P(o | s, s', a)
                for o in range(ddn.n_observations):
                    p_prev = agent.observation_model.probability(model.observations[o], drawn, model.actions[a])
                    p_next = agent.observation_model.probability(model.observations[o], ns.State(sp), model.actions[a])
                    assert p_prev == pytest.approx(K[a, s, sp, o] / T[a, s, sp], abs=1e-12)
                    assert p_next == pytest.approx(Z[a, sp, o], abs=1e-12)


@needs_pomdp_py
def test_transition_draws_follow_the_kernel():
    """Chi-square goodness of fit of 20 000 joint (s', o) draws at (s, a) = (0, listen), seed 0,
    rejected only at significance 1e-3."""
    ddn = qbrl.load("tiger")
    model = PomdpPyModel(ddn)
    rng = random.Random(0)
    a, s, n = 0, 0, 20_000
    counts = np.zeros(ddn.n_states * ddn.n_observations)
    for _ in range(n):
        nxt = model.draw(s, a, rng)
        counts[nxt.index * ddn.n_observations + nxt.obs] += 1
        assert nxt.prev == s and nxt.reward == pytest.approx(model.tables.R[a, s, nxt.index, nxt.obs])
    p = model.tables.K[a, s].reshape(-1)
    keep = p > 0
    assert counts[~keep].sum() == 0
    assert stats.chisquare(counts[keep], n * p[keep]).pvalue > 1e-3


@needs_pomdp_py
def test_pomcp_on_tiger_returns_legal_actions_and_is_reproducible():
    ddn = qbrl.load("tiger")
    model = PomdpPyModel(ddn)
    cfg = POMCPConfig(horizon=2, num_sims=50, num_particles=50)
    before = random.getstate()
    one = run_pomcp_episode(model, cfg, steps=6, seed=3)
    assert random.getstate() == before  # the global stream pomdp-py uses is restored
    two = run_pomcp_episode(model, cfg, steps=6, seed=3)
    assert set(one.actions) <= set(range(ddn.n_actions)) and len(one.actions) == 6
    assert one.actions == two.actions and one.rewards == two.rewards and one.observations == two.observations
    assert all(w == 50 for w in one.work) and set(one.updates) <= set(UPDATE_KINDS)
    assert one.total_reward == pytest.approx(sum(one.rewards))


@needs_pomdp_py
def test_pomcp_meets_the_environment_the_qbrl_agents_meet():
    """Same seed and run: the same s_0 and step noise, so a POMCP run and a qbrl run that choose the
    same actions see the same observations and rewards (common random numbers)."""
    ddn = qbrl.load("tiger")
    agent = make_agent("classical", ddn, horizon=2, samples=5)
    ref = run_agent_episode(agent, steps=4, seed=5, run=1)
    ep = run_pomcp_episode(PomdpPyModel(ddn), POMCPConfig(num_sims=20, num_particles=20), steps=4, seed=5, run=1)
    for t in range(4):
        if ep.actions[: t + 1] != ref.actions[: t + 1]:
            break
        assert (ep.observations[t], ep.rewards[t]) == (ref.observations[t], ref.rewards[t])


def test_timed_runner_draws_as_run_episode():
    ddn = qbrl.load("tiger")
    agent = make_agent("classical", ddn, horizon=2, samples=5)
    ref = run_agents([agent], runs=2, steps=5, seed=2)[agent.name][1]
    got = run_agent_episode(agent, steps=5, seed=2, run=1)
    assert got.actions == tuple(s.action for s in ref.steps)
    assert got.observations == tuple(s.observation for s in ref.steps)
    assert got.rewards == tuple(s.reward for s in ref.steps)
    assert got.discounted_reward(ddn.discount) == pytest.approx(sum(r * ddn.discount ** t for t, r in enumerate(got.rewards)))
    assert len(got.decision_s) == 5 and all(t > 0 for t in got.decision_s)


@needs_pomdp_py
def test_config_rejects_two_budgets_or_none():
    with pytest.raises(ValueError, match="exactly one"):
        POMCPConfig(planning_time=0.01, num_sims=10)
    with pytest.raises(ValueError, match="exactly one"):
        POMCPConfig()
    with pytest.raises(ValueError, match="positive int"):
        POMCPConfig(num_sims=0)


@needs_pomdp_py
def test_bench_script_quick_writes_the_documented_keys(tmp_path, capsys):
    out = tmp_path / "pomcp.json"
    cmd = [sys.executable, str(ROOT / "scripts" / "bench_pomcp.py"), "--quick", "--json", str(out), "--no-progress"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    res = json.loads(out.read_text())
    assert {"settings", "platform", "problems", "wall_s"} <= set(res)
    assert res["platform"]["packages"]["pomdp-py"]
    prob = res["problems"]["tiger.95"]
    assert {"states", "actions", "observations", "discount", "rows", "paired", "sarsop"} <= set(prob)
    rows = prob["rows"]
    assert {"classical", "quantum_ideal", "pomcp@classical", "pomcp@quantum_ideal", "pomcp_sims"} <= set(rows)
    for r in rows.values():
        assert {"return", "discounted_return", "decision_s", "plan_s", "update_s", "work_per_decision"} <= set(r)
        assert len(r["per_run"]["return"]) == 2
    assert rows["pomcp@classical"]["budget"]["planning_time"] == pytest.approx(rows["classical"]["decision_s"])
    assert prob["sarsop"]["bounds_at_initial_belief"] == [19.3711, 19.3721]
    spec = importlib.util.spec_from_file_location("bench_pomcp", ROOT / "scripts" / "bench_pomcp.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    assert bench.main(["--table", str(out)]) == 0 and "pomcp@classical" in capsys.readouterr().out
    assert bench.main(["--quick", "--json", str(out)]) == 2  # an existing output is refused without --force
    assert "--force" in capsys.readouterr().err


@needs_pomdp_py
def test_docs_page_examples_run():
    import doctest

    failed, _ = doctest.testfile(str(ROOT / "docs" / "pomcp.md"), module_relative=False,
                                 optionflags=doctest.NORMALIZE_WHITESPACE)
    assert failed == 0


def test_docs_page_table_is_the_committed_json():
    """docs/pomcp.md carries the tables `bench_pomcp.py --table docs/bench/pomcp.json` prints."""
    spec = importlib.util.spec_from_file_location("bench_pomcp_table", ROOT / "scripts" / "bench_pomcp.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    result = json.loads((ROOT / "docs" / "bench" / "pomcp.json").read_text())
    assert bench.format_table(result) in (ROOT / "docs" / "pomcp.md").read_text()
    assert set(result["settings"]) >= {"runs", "steps", "seed", "horizon", "samples", "fairness"}


def test_an_episode_leaves_the_global_random_generator_alone():
    import random

    from qbrl.experiments.pomcp import POMCPConfig, PomdpPyModel, run_pomcp_episode

    model = PomdpPyModel(qbrl.load("tiger"))
    random.seed(11)
    expected = random.random()
    random.seed(11)
    a = run_pomcp_episode(model, POMCPConfig(num_sims=50), steps=3, seed=2)
    assert random.random() == expected  # not seeded, not consumed
    b = run_pomcp_episode(model, POMCPConfig(num_sims=50), steps=3, seed=2)
    assert (a.actions, a.observations, a.work) == (b.actions, b.observations, b.work)
