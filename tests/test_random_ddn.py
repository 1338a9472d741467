"""Random sparse factored DDNs: structure respects N, K, M; seeded; Dirichlet CPTs with the stated
concentration (Kolmogorov–Smirnov at significance 0.001); no joint tables; valid for the compiler."""

from __future__ import annotations

import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

import qbrl
import qbrl.exact as ex
from qbrl.problems.random_ddn import MAX_JOINT_STATES, from_spec, random_ddn, random_ddn_dict

ALPHA = 0.001  # significance of the distribution tests


def _check_structure(d, n, k, m, *, exact: bool, values=2, actions=2):
    assert d.states == tuple(f"s{i}" for i in range(n)) and d.next_states == tuple(f"s{i}'" for i in range(n))
    assert d.observations == tuple(f"o{j}" for j in range(k)) and d.actions == ("action",)
    assert d.n_actions == actions and d.state_shape == (values,) * n
    for i, s1 in enumerate(d.next_states):
        ps = d.parents(s1)
        assert f"s{i}" in ps, "every next state depends on its own slice-t copy"
        assert set(ps) <= set(d.states) | {"action"} and len(ps) <= m
        if exact:
            assert len(ps) == min(m, n + 1)
    for o in d.observations:
        ps = d.parents(o)
        assert 1 <= len(ps) <= m and set(ps) <= set(d.next_states)
        if exact:
            assert len(ps) == min(m, n)
    ps = d.parents("reward")
    assert ps[-1] == "action" and set(ps[:-1]) <= set(d.states) and len(ps) - 1 <= min(m, 2)


@settings(max_examples=40, deadline=None)
@given(n=st.integers(1, 8), k=st.integers(1, 4), m=st.integers(1, 5), seed=st.integers(0, 2**32),
       parents=st.sampled_from(["max", "uniform"]), values=st.integers(2, 3), actions=st.integers(2, 3))
def test_structure_respects_n_k_m(n, k, m, seed, parents, values, actions):
    d = random_ddn(n, k, m, seed, parents=parents, values=values, actions=actions)
    _check_structure(d, n, k, m, exact=parents == "max", values=values, actions=actions)


def test_same_seed_same_network_other_seed_other_network():
    a, b, c = (random_ddn(4, 2, 3, s) for s in (11, 11, 12))
    assert a.name == b.name == "random:states=4,obs=2,max_parents=3,seed=11"
    for n in a.topological_order:
        assert a.parents(n) == b.parents(n)
        if n in a.states or n in a.actions:
            continue
        np.testing.assert_array_equal(a.cpt(n), b.cpt(n))
    assert any(a.parents(n) != c.parents(n) or a.cpt(n).shape != c.cpt(n).shape
               or not np.array_equal(a.cpt(n), c.cpt(n)) for n in a.next_states)
    g1, g2 = np.random.default_rng(5), np.random.default_rng(5)  # a Generator seeds it too
    np.testing.assert_array_equal(random_ddn(3, 1, 2, g1).cpt("o0"), random_ddn(3, 1, 2, g2).cpt("o0"))


def test_spec_strings():
    d = qbrl.load("random:states=3,obs=2,max_parents=2,seed=4,values=3,concentration=0.5")
    e = random_ddn(3, 2, 2, 4, values=3, concentration=0.5)
    assert d.name == e.name == "random:states=3,obs=2,max_parents=2,seed=4,values=3,concentration=0.5"
    for n in ("s0'", "s2'", "o1", "reward"):
        np.testing.assert_array_equal(d.cpt(n), e.cpt(n))
    assert from_spec("random: states=2 , obs=1, max_parents=1").name == "random:states=2,obs=1,max_parents=1,seed=0"
    assert from_spec(d.name).name == d.name  # the name is a spec that rebuilds the network
    det = from_spec("random:states=2,obs=1,max_parents=2,seed=1,reward=deterministic,actions=3")
    assert det.n_actions == 3 and np.all(det.cpt("reward").max(axis=-1) == 1.0)


@pytest.mark.parametrize("spec, words", [
    ("random:states=2,obs=1", "missing max_parents"),
    ("random:states=2,obs=1,max_parents=1,colour=red", "unknown key 'colour'"),
    ("random:states=two,obs=1,max_parents=1", "states='two' is not an int"),
    ("random:states=2,states=3,obs=1,max_parents=1", "'states' given twice"),
    ("random:states=2,obs,max_parents=1", "'obs' is not key=value"),
    ("random:states=2,obs=1,max_parents=1,values=1", "values must be an int >= 2"),
    ("random:states=0,obs=1,max_parents=1", "states must be an int >= 1"),
    ("random:states=2,obs=1,max_parents=0", "max_parents must be an int >= 1"),
    ("random:states=2,obs=1,max_parents=1,concentration=0", "concentration must be a positive number"),
    ("random:states=2,obs=1,max_parents=1,concentration=nan", "concentration must be a positive number"),
    ("random:states=2,obs=1,max_parents=1,reward=sometimes", "reward must be 'dirichlet' or 'deterministic'"),
    ("random:states=2,obs=1,max_parents=1,parents=all", "parents must be 'max' or 'uniform'"),
    ("random:states=2,obs=1,max_parents=1,reward_parents=2", "reward_parents must be at most"),
    ("random:states=2,obs=1,max_parents=1,seed=-1", "seed must be >= 0"),
    ("random:states=2,obs=1,max_parents=1,discount=0", "discount must be in (0, 1]"),
])
def test_bad_specs_name_the_culprit(spec, words):
    with pytest.raises(ValueError) as info:
        qbrl.load(spec)
    assert words in str(info.value)


def _first_components(spec: dict) -> tuple[np.ndarray, np.ndarray]:
    """P(value 0) of every binary and every ternary CPT row (reward excluded)."""
    two, three = [], []
    for n, t in spec["cpts"].items():
        if n != "reward":
            (two if t.shape[-1] == 2 else three).append(t[..., 0].reshape(-1))
    return np.concatenate(two) if two else np.array([]), np.concatenate(three) if three else np.array([])


@pytest.mark.parametrize("c", [0.3, 1.0, 4.0])
def test_cpt_rows_follow_the_stated_dirichlet(c):
    """Dirichlet(c, ..., c): the first entry of a d-valued row is Beta(c, (d - 1) c)."""
    spec = random_ddn_dict(30, 30, 4, 2024, values=[2, 3] * 15, obs_values=3, concentration=c)
    two, three = _first_components(spec)
    assert two.size > 200 and three.size > 500
    assert stats.kstest(two, stats.beta(c, c).cdf).pvalue > ALPHA
    assert stats.kstest(three, stats.beta(c, 2 * c).cdf).pvalue > ALPHA
    wrong = 4.0 if c < 1 else 0.3  # the same test tells concentrations apart
    assert stats.kstest(two, stats.beta(wrong, wrong).cdf).pvalue < ALPHA


def test_scales_to_thirty_variables_without_joint_tables():
    t0 = time.perf_counter()
    spec = random_ddn_dict(30, 30, 4, 0)
    assert time.perf_counter() - t0 < 2.0
    sizes = [t.size for t in spec["cpts"].values()]
    assert max(sizes) <= 2**4 * 3  # at most M parents: (2^M rows) x (3 reward values)
    assert all(m.size == 2 for m in spec["initial_belief"].values())  # marginals, not a joint
    with pytest.raises(ValueError, match="stores the belief densely"):
        random_ddn(30, 30, 4, 0)  # 2^30 joint states: the model's dense belief is the limit
    assert MAX_JOINT_STATES == 1 << 24
    d = random_ddn(16, 8, 4, 0)
    assert d.n_states == 2**16 and abs(d.initial_belief().sum() - 1) < 1e-9


def test_exact_inference_runs_on_random_networks():
    d = random_ddn(5, 3, 3, 9, values=3)
    b = d.initial_belief()
    p = ex.observation_probabilities(d, b, 1)
    assert p.shape == (2, 2, 2) and abs(p.sum() - 1) < 1e-12
    post = ex.belief_update(d, b, 1, (0, 1, 0))
    assert post.shape == (3,) * 5 and abs(post.sum() - 1) < 1e-12


@settings(max_examples=10, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10**6), n=st.integers(1, 3), k=st.integers(1, 2), m=st.integers(1, 3),
       values=st.integers(2, 3))
def test_compiled_b_statevector_equals_exact_joint(seed, n, k, m, values):
    """Reuses the compiler's test helper; ternary networks stay at <= 2 state variables (the
    statevector simulation of their untranspiled UCRY cascades is slow, not wrong)."""
    from circuit_helpers import assert_b_matches_exact, random_belief

    d = random_ddn(min(n, 2) if values == 3 else n, k, m, seed, values=values)
    assert_b_matches_exact(d, belief=random_belief(d, np.random.default_rng(seed), sparse=bool(seed % 2)))


def test_scaling_benchmark_quick(tmp_path):
    """scripts/bench_scaling.py --quick --json: one object with the issue's row fields, in < 60 s."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "scripts" / "bench_scaling.py"
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, str(script), "--quick", "--json", "--out", str(tmp_path)],
                         capture_output=True, text=True, timeout=120, check=True)
    assert time.perf_counter() - t0 < 60
    res = json.loads(out.stdout)
    assert {(r["N"], r["M"]) for r in res["rows"]} == {(n, m) for n in (2, 3, 4) for m in (1, 2, 3, 4)}
    for r in res["rows"]:
        assert {"N", "M", "qubits", "cx_B", "cx_G", "compile_s", "transpile_s", "aer_s_per_shot",
                "aer_s_per_update"} <= set(r)
        assert r["qubits"] >= 2 * r["N"] + 2 and r["cx_G"] > r["cx_B"] > 0
        assert r["cx_belief"] == 2 ** r["N"] - 1 - r["N"]  # the Gray-code belief cascade (docs/compile.md)
        assert r["aer_s_per_update"] > 0 and r["update_shots"] >= 2
    assert 0.3 < res["cx_fit_constant"] < 3
    assert json.loads((tmp_path / "bench_scaling.json").read_text())["rows"] == res["rows"]
