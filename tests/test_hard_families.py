"""The families built to be hard for classical belief updates (``qbrl.problems.hard``): ``static:``,
``parity:`` and ``needle:`` against hand-derived CPTs and exact values, their specs, the compiler's
statevector, and the hardness they claim: for a static state the optimal proposal's effective-sample
rate (E_b w)² / E_b w², w(s) = P(o | s, a), is P(o | b, a) (noiseless sensors) or a stated formula."""

from __future__ import annotations

import hashlib
import itertools

import numpy as np
import pytest
from circuit_helpers import assert_b_matches_exact, random_belief

import qbrl
import qbrl.exact as ex
from qbrl.model import DynamicDecisionNetwork
from qbrl.planning.tables import dense_tables
from qbrl.problems import FAMILIES
from qbrl.problems.hard import (
    SUGGESTED,
    needle_dict,
    needle_problem,
    needle_spec,
    parity_dict,
    parity_problem,
    parity_spec,
    parity_subsets,
    static_dict,
    static_problem,
    static_spec,
)


def _flip(e):
    return [[1 - e, e], [e, 1 - e]]


def _hash(d) -> str:
    h = hashlib.sha256()
    for n in d.topological_order:
        if n in d.states or n in d.actions:
            continue
        h.update(n.encode() + repr(d.parents(n)).encode())
        h.update(np.ascontiguousarray(d.cpt(n)).tobytes())
    return h.hexdigest()


def _point(d, bits):
    """The point-mass belief on the state with these bits (x0 first)."""
    b = np.zeros(d.state_shape)
    b[tuple(bits)] = 1.0
    return b


def _ess_rate(d, belief, a):
    """(E_b w)² / E_b w² per joint observation, w(s) = P(o | s, a) from the dense tables."""
    w = dense_tables(d).O[a]  # (S, O)
    b = np.asarray(belief, dtype=float).reshape(-1)
    with np.errstate(invalid="ignore", divide="ignore"):  # 0/0 where P(o | b, a) = 0
        return (b @ w) ** 2 / (b @ w**2)


# ---------------------------------------------------------------------------------------------- static
def test_static_cpts_by_hand():
    d = qbrl.load("static:bits=4,read=2,noise=0.1,mix=0.2")
    assert d.states == ("x0", "x1", "x2", "x3") and d.observations == ("o0", "o1")
    assert d.action_labels == ("probe0", "probe1") and d.rewards == ("reward",) and d.discount == 0.95
    for i in range(4):
        assert d.parents(f"x{i}'") == (f"x{i}",)
        np.testing.assert_array_equal(d.cpt(f"x{i}'"), [[0.8, 0.2], [0.2, 0.8]])  # flips w.p. mix
    # probe0 reads x0 x1, probe1 reads x2 x3: o0's parents x0', x2'; o1's x1', x3'
    assert d.parents("o0") == ("x0'", "x2'", "probe") and d.parents("o1") == ("x1'", "x3'", "probe")
    t = d.cpt("o0")
    for u, v in itertools.product(range(2), repeat=2):
        np.testing.assert_allclose(t[u, v, 0], _flip(0.1)[u], rtol=0, atol=1e-15)
        np.testing.assert_allclose(t[u, v, 1], _flip(0.1)[v], rtol=0, atol=1e-15)
    r = d.cpt("reward")  # (x0, x1, x2, x3, probe, 2): 1 when the read pair is 00
    assert d.parents("reward") == ("x0", "x1", "x2", "x3", "probe")
    for s in itertools.product(range(2), repeat=4):
        assert r[s + (0, 1)] == float(s[0] == s[1] == 0) and r[s + (1, 1)] == float(s[2] == s[3] == 0)
    np.testing.assert_array_equal(d.initial_belief(), np.full((2,) * 4, 1 / 16))


def test_static_cyclic_reads_noiseless():
    """bits=5, read=2, actions=5: action j reads bits 2j, 2j+1 (mod 5); a point mass observes them."""
    d = static_problem(bits=5, read=2, noise=0.0, actions=5)
    assert d.parents("o0") == ("x0'", "x1'", "x2'", "x3'", "x4'", "probe")
    reads = [(0, 1), (2, 3), (4, 0), (1, 2), (3, 4)]
    for s in itertools.product(range(2), repeat=5):
        for j, (u, v) in enumerate(reads):
            p = ex.observation_probabilities(d, _point(d, s), j)
            assert p[s[u], s[v]] == 1.0, (s, j)
            assert ex.expected_reward(d, _point(d, s), j) == float(s[u] == s[v] == 0)


def test_static_transition_is_independent_flips():
    """T(s' | s) = mix^h (1 - mix)^(N - h), h = Hamming distance; mix=0 is the identity."""
    d = static_problem(bits=3, read=1, noise=0.1, mix=0.3, actions=3)
    t = ex.transition_kernel(d, 2).sum(axis=2)
    for s, s1 in itertools.product(range(8), repeat=2):
        h = bin(s ^ s1).count("1")
        assert abs(t[s, s1] - 0.3**h * 0.7 ** (3 - h)) < 1e-15
    np.testing.assert_array_equal(ex.transition_kernel(static_problem(bits=3, read=1, noise=0.1), 0).sum(axis=2),
                                  np.eye(8))


@pytest.mark.parametrize("spec", ["static:bits=6,read=3,noise=0.0", "static:bits=5,read=3,noise=0.0,actions=5"])
def test_static_noiseless_proposal_pays_what_rejection_pays(spec):
    """mix=0, noise=0: w(s) = P(o | s, a) is 0 or 1, so the ESS rate is P(o | b, a), at any belief;
    from the uniform belief it is 2^-K for every o."""
    d = qbrl.load(spec)
    k = len(d.observations)
    for belief in (d.initial_belief(), random_belief(d, np.random.default_rng(5))):
        for a in range(d.n_actions):
            p = ex.observation_probabilities(d, belief, a).reshape(-1)
            assert abs(p.sum() - 1) < 1e-12
            ok = p > 0
            np.testing.assert_allclose(_ess_rate(d, belief, a)[ok], p[ok], rtol=1e-9, atol=0)
    np.testing.assert_allclose(ex.observation_probabilities(d, d.initial_belief(), 1), 2.0**-k, rtol=1e-12)


@pytest.mark.parametrize("noise, mix", [(0.05, 0.0), (0.1, 0.0), (0.05, 0.02)])
def test_static_noisy_proposal_rate_by_hand(noise, mix):
    """From uniform the read bits of s' are s's flipped w.p. mix, then read flipped w.p. noise: an
    effective flip e = noise (1 - mix) + (1 - noise) mix, so w(s) = Π e^d (1 - e)^(1 - d) and the
    ESS rate is (2 (e² + (1 - e)²))^-K for every o, while P(o | b, a) = 2^-K."""
    d = static_problem(bits=6, read=3, noise=noise, mix=mix)
    e = noise * (1 - mix) + (1 - noise) * mix
    for a in range(2):
        np.testing.assert_allclose(_ess_rate(d, d.initial_belief(), a), (2 * (e**2 + (1 - e) ** 2)) ** -3, rtol=1e-9)
        np.testing.assert_allclose(ex.observation_probabilities(d, d.initial_belief(), a), 1 / 8, rtol=1e-12)


def test_static_sampled_proposal_and_rejection_rates():
    """Monte Carlo: the proposal's empirical ESS per draw and rejection's acceptance rate, for the
    suggested ``static:bits=6,read=3,noise=0.05``, match (2(e² + (1-e)²))^-3 and 1/8."""
    d = qbrl.load("static:bits=6,read=3,noise=0.05")
    tab, rng, n, o = dense_tables(d), np.random.default_rng(11), 400_000, 5
    s = rng.integers(64, size=n)  # s ~ uniform belief
    w = tab.O[0, s, o]
    assert abs(w.sum() ** 2 / (n * (w**2).sum()) / (1.81**-3) - 1) < 0.01
    s1 = tab.transition_sampler.draw(s, rng.random(n))  # mix=0: s' = s
    obs = tab.observation_sampler.draw(s, rng.random(n))  # o ~ P(o | s, a=0)
    assert np.array_equal(s1, s)
    accept = np.mean(obs == o)
    assert abs(accept - 1 / 8) < 5 * np.sqrt(1 / 8 * 7 / 8 / n)


# ---------------------------------------------------------------------------------------------- parity
PARITY = dict(bits=5, obs=2, order=3, noise=0.0, seed=4)
STATE = (1, 0, 1, 1, 0)  # x0 … x4


def test_parity_subsets_and_cpts():
    sub = parity_subsets(**PARITY)
    assert sub.shape == (2, 2, 3) and sub[0].tolist() == [[2, 3, 4], [0, 2, 3]]
    assert all(len(set(r)) == 3 and list(r) == sorted(r) for r in sub.reshape(-1, 3).tolist())
    noisy = parity_problem(**{**PARITY, "noise": 0.1})
    assert np.array_equal(parity_subsets(**{**PARITY, "noise": 0.1}), sub)  # the noise draws nothing
    for j in range(2):
        bits = sorted(set(sub[:, j].ravel().tolist()))
        assert noisy.parents(f"o{j}") == tuple(f"x{b}'" for b in bits) + ("probe",)
        t = noisy.cpt(f"o{j}")
        for vals in itertools.product(range(2), repeat=len(bits)):
            x = dict(zip(bits, vals))
            for a in range(2):
                np.testing.assert_allclose(t[vals + (a,)], _flip(0.1)[sum(x[b] for b in sub[a, j]) % 2], atol=1e-15)
    assert noisy.parents("reward") == tuple(f"x{b}" for b in sorted(set(sub.ravel().tolist()))) + ("probe",)


@pytest.mark.parametrize("fn, t, want", [("parity", None, (0, 1)), ("majority", None, (1, 1)),
                                         ("threshold", 3, (0, 1)), ("threshold", 1, (1, 1))])
def test_parity_functions_by_hand(fn, t, want):
    """x = 10110 reads (x2, x3, x4) = (1, 1, 0) and (x0, x2, x3) = (1, 1, 1) under probe0."""
    d = parity_problem(**PARITY, fn=fn, t=t)
    p = ex.observation_probabilities(d, _point(d, STATE), 0)
    assert p[want] == 1.0
    assert ex.expected_reward(d, _point(d, STATE), 0) == 0.0  # reward: all features 0
    zero = _point(d, (0,) * 5)
    assert ex.expected_reward(d, zero, 1) == float(fn != "threshold" or t > 0)


def test_parity_majority_tie_is_zero():
    d = parity_problem(bits=2, obs=1, order=2, noise=0.0, fn="majority")
    np.testing.assert_array_equal(d.cpt("o0")[:, :, 0, 1], [[0, 0], [0, 1]])  # parents x0', x1', probe


def test_parity_is_invisible_to_fewer_than_m_bits():
    """One parity of M = 4 bits, from uniform: after any o every marginal over M - 1 bits of the
    subset (indeed over any 3 bits) stays uniform: only the joint of all M bits moved."""
    d = parity_problem(bits=6, obs=1, order=4, noise=0.1)
    sub = parity_subsets(bits=6, obs=1, order=4, noise=0.1)[0, 0]
    for o in range(2):
        post = ex.belief_update(d, d.initial_belief(), 0, o)
        for keep in itertools.combinations(range(6), 3):
            drop = tuple(i for i in range(6) if i not in keep)
            np.testing.assert_allclose(post.sum(axis=drop), 1 / 8, rtol=1e-12)
        on = post.sum(axis=tuple(i for i in range(6) if i not in sub))  # the M bits: 0.9/8 or 0.1/8
        np.testing.assert_allclose(np.sort(on.reshape(-1)), [0.1 / 8] * 8 + [0.9 / 8] * 8, rtol=1e-12)


def test_parity_mixing_flattens_the_weights_by_hand():
    """mix m, noise e: P(o = f(s) | s, a) = 1/2 + (1 - 2e)(1 - 2m)^M / 2 (each of the M bits flips)."""
    e, m = 0.1, 0.1
    d = parity_problem(bits=4, obs=1, order=3, noise=e, mix=m)
    sub = parity_subsets(bits=4, obs=1, order=3, noise=e, mix=m)
    w = dense_tables(d).O  # (A, S, O)
    for a, s in itertools.product(range(2), range(16)):
        x = [(s >> (3 - i)) & 1 for i in range(4)]
        f = sum(x[b] for b in sub[a, 0]) % 2
        assert abs(w[a, s, f] - (0.5 + (1 - 2 * e) * (1 - 2 * m) ** 3 / 2)) < 1e-12


@pytest.mark.parametrize("spec", ["parity:bits=6,obs=3,order=4,noise=0.0",
                                  "parity:bits=5,obs=3,order=3,noise=0.0,fn=majority,actions=3,seed=2"])
def test_parity_static_noiseless_proposal_pays_what_rejection_pays(spec):
    d = qbrl.load(spec)
    for belief in (d.initial_belief(), random_belief(d, np.random.default_rng(6))):
        for a in range(d.n_actions):
            p = ex.observation_probabilities(d, belief, a).reshape(-1)
            assert abs(p.sum() - 1) < 1e-12
            np.testing.assert_allclose(_ess_rate(d, belief, a)[p > 0], p[p > 0], rtol=1e-9, atol=0)


def test_parity_seed_draws_the_subsets():
    base = dict(bits=8, obs=3, order=4, noise=0.1)
    assert np.array_equal(parity_subsets(**base, seed=1), parity_subsets(**base, seed=1))
    assert not np.array_equal(parity_subsets(**base, seed=1), parity_subsets(**base, seed=2))
    assert _hash(qbrl.load(parity_spec(**base, seed=1))) != _hash(qbrl.load(parity_spec(**base, seed=2)))


# ---------------------------------------------------------------------------------------------- needle
def test_needle_cpts_by_hand():
    d, dt, fa = qbrl.load("needle:bits=4,actions=4,detect=0.75,false_alarm=0.125,extra=1,noise=0.1"), 0.75, 0.125
    assert d.observations == ("hit", "e0") and d.parents("hit") == ("x0'", "x1'", "probe")
    assert d.parents("e0") == ("x0'", "x1'", "x2'", "probe") and d.parents("reward") == ("x0", "x1", "probe")
    for x0, x1, a in itertools.product(range(2), range(2), range(4)):
        inside = 2 * x0 + x1 == a
        assert d.cpt("hit")[x0, x1, a].tolist() == ([1 - dt, dt] if inside else [1 - fa, fa])
        assert d.cpt("reward")[x0, x1, a].tolist() == [float(not inside), float(inside)]
        for x2 in range(2):
            np.testing.assert_allclose(d.cpt("e0")[x0, x1, x2, a], _flip(0.1)[x2] if inside else [0.5, 0.5], atol=1e-15)
    for i in range(4):
        np.testing.assert_array_equal(d.cpt(f"x{i}'"), np.eye(2))  # static


@pytest.mark.parametrize("spec", ["needle:bits=5,actions=4,detect=0.9,false_alarm=0.01,extra=2,noise=0.05",
                                  "needle:bits=4,actions=8,detect=0.5,false_alarm=0.2,extra=1,mix=0.1"])
def test_needle_observation_probabilities_from_uniform(spec):
    """P(hit = h, e) = 2^-K (P(h | in) / A + P(h | out) (1 - 1/A)): e is uniform either way."""
    d = qbrl.load(spec)
    a_, k = d.n_actions, len(d.observations) - 1
    dt, fa = (float(x.split("=")[1]) for x in spec.split(",")[2:4])
    for a in range(a_):
        p = ex.observation_probabilities(d, d.initial_belief(), a)
        np.testing.assert_allclose(p[1], 2.0**-k * (dt / a_ + fa * (1 - 1 / a_)), rtol=1e-12)
        np.testing.assert_allclose(p[0], 2.0**-k * ((1 - dt) / a_ + (1 - fa) * (1 - 1 / a_)), rtol=1e-12)


def test_needle_perfect_hit_is_the_rare_branch():
    """detect=1, false_alarm=0, noise=0: a hit with bits e has P = 2^-(R + K), the posterior is
    uniform on the 2^(N-R-K) cells of the region with those bits, and the proposal's ESS rate is
    P for every hit o (w is 0 or 1), at any belief."""
    d = needle_problem(bits=6, actions=8, detect=1.0, false_alarm=0.0, extra=2)
    p = ex.observation_probabilities(d, d.initial_belief(), 5)
    np.testing.assert_allclose(p[1], 2.0**-5, rtol=1e-12)
    post = ex.belief_update(d, d.initial_belief(), 5, (1, 1, 0)).reshape(-1)
    want = np.array([c >> 3 == 5 and (c >> 1) & 3 == 2 for c in range(64)]) / 2
    np.testing.assert_allclose(post, want, atol=1e-15)
    for belief in (d.initial_belief(), random_belief(d, np.random.default_rng(7))):
        for a in (0, 5):
            q = ex.observation_probabilities(d, belief, a).reshape(-1)  # (miss, e) first, then (hit, e)
            hit = np.arange(8) >= 4
            np.testing.assert_allclose(_ess_rate(d, belief, a)[hit], q[hit], rtol=1e-9, atol=0)
            # a miss: w = 2^-K outside the region, 0 inside: the rate is P(miss | b, a), not 1
            np.testing.assert_allclose(_ess_rate(d, belief, a)[~hit], q[~hit].sum(), rtol=1e-9, atol=0)


# ---------------------------------------------------------------------------------------------- all three
SMALL = ["static:bits=3,read=1,noise=0.1,mix=0.2,actions=3", "static:bits=4,read=2,noise=0.05",
         "parity:bits=3,obs=2,order=2,noise=0.1,mix=0.1", "parity:bits=4,obs=2,order=3,noise=0.1,fn=threshold,t=2",
         "needle:bits=3,actions=2,detect=0.9,false_alarm=0.1,extra=1,noise=0.1",
         "needle:bits=3,actions=4,detect=0.8,false_alarm=0.05,mix=0.1"]


@pytest.mark.parametrize("spec", SMALL)
def test_compiled_b_statevector_equals_exact_joint(spec):
    d = qbrl.load(spec)
    assert_b_matches_exact(d)
    assert_b_matches_exact(d, belief=random_belief(d, np.random.default_rng(3), sparse=True), actions=[1],
                           kinds=("belief_update",))


@pytest.mark.parametrize("spec", SMALL)
def test_networks_validate_and_observations_sum_to_one(spec):
    fam = spec.partition(":")[0]
    params = dict(item.split("=") for item in spec.partition(":")[2].split(","))
    build = {"static": static_dict, "parity": parity_dict, "needle": needle_dict}[fam]
    typed = {k: (v if k == "fn" else float(v) if "." in v else int(v)) for k, v in params.items()}
    d = DynamicDecisionNetwork.from_dict(build(**typed))  # from_dict validates
    assert d.name == spec and _hash(d) == _hash(qbrl.load(spec))
    for n in d.topological_order:
        if n not in d.states and n not in d.actions:
            assert d.cpt(n).shape == tuple(d.card(p) for p in d.parents(n)) + (d.card(n),)
            np.testing.assert_allclose(d.cpt(n).sum(axis=-1), 1.0, rtol=0, atol=1e-12)
    for a in range(d.n_actions):
        p = ex.observation_probabilities(d, random_belief(d, np.random.default_rng(a)), a)
        assert p.min() >= 0 and abs(p.sum() - 1) < 1e-12


@pytest.mark.parametrize("spec, qubits", SUGGESTED)
def test_suggested_instances(spec, qubits):
    """Canonical names, the stated qubits (2N + observation bits), dense tables, and P(o | b0, a)."""
    from qbrl.compile import belief_update_template

    d = qbrl.load(spec)
    assert d.name == spec
    assert belief_update_template(d, 0, 0).layout.num_variable_qubits == qubits == 2 * len(d.states) + len(
        d.observations)
    tab = dense_tables(d)
    assert tab is not None
    p = tab.O[0].T @ d.initial_belief().reshape(-1)
    if not spec.startswith("needle"):
        np.testing.assert_allclose(p, 2.0 ** -len(d.observations), rtol=1e-9)  # independent readings


@pytest.mark.parametrize("spec, canonical", [
    ("static: noise=0.05 , read=3,bits=6, mix=0, actions=2, seed=0, discount=0.95", "static:bits=6,read=3,noise=0.05"),
    ("static:bits=7,read=5,noise=0,mix=0.01,actions=7,seed=3", "static:bits=7,read=5,noise=0.0,mix=0.01,actions=7,seed=3"),
    ("parity:bits=6,obs=3,order=4,noise=0.05,fn=parity", "parity:bits=6,obs=3,order=4,noise=0.05"),
    ("parity:t=2,fn=threshold,bits=6,obs=3,order=4,noise=0.05,actions=3,discount=0.9",
     "parity:bits=6,obs=3,order=4,noise=0.05,fn=threshold,t=2,actions=3,discount=0.9"),
    ("needle:bits=6,actions=8,detect=0.9,false_alarm=0.01,extra=0,noise=0", "needle:bits=6,actions=8,detect=0.9,"
     "false_alarm=0.01"),
    ("needle:bits=7,actions=16,detect=1,false_alarm=0,extra=3,noise=0.1,mix=0.05",
     "needle:bits=7,actions=16,detect=1.0,false_alarm=0.0,extra=3,noise=0.1,mix=0.05"),
])
def test_canonical_spec_round_trips(spec, canonical):
    d = qbrl.load(spec)
    assert d.name == canonical and qbrl.load(d.name).name == canonical
    assert _hash(qbrl.load(d.name)) == _hash(d)
    for n in d.topological_order:
        if n not in d.states and n not in d.actions:
            np.testing.assert_array_equal(qbrl.load(d.name).cpt(n), d.cpt(n))


def test_keyword_builders_and_registry():
    assert static_problem(bits=6, read=3, noise=0.05).name == static_spec(bits=6, read=3, noise=0.05, mix=0)
    assert parity_spec(bits=6, obs=3, order=4, noise=0.05, seed=1) == "parity:bits=6,obs=3,order=4,noise=0.05,seed=1"
    assert needle_spec(bits=3, actions=2, detect=0.9, false_alarm=0.1) == "needle:bits=3,actions=2,detect=0.9," \
        "false_alarm=0.1"
    for fam in ("static", "parity", "needle"):
        assert fam in FAMILIES
    with pytest.raises(TypeError):
        static_problem(6, 3, 0.1)  # keyword-only
    with pytest.raises(ValueError, match="noise must be a number"):
        static_problem(bits=6, read=3, noise="0.1")
    with pytest.raises(ValueError, match=r"unknown problem 'needle'.*'needle:bits=N,actions=A,detect=D"):
        qbrl.load("needle")


@pytest.mark.parametrize("spec, words", [
    ("static:bits=6,read=3", "missing noise"),
    ("static:bits=6,noise=0.1,colour=red", "unknown key 'colour'"),
    ("static:bits=0,read=1,noise=0.1", "bits must be an int >= 1"),
    ("static:bits=13,read=1,noise=0.1", "bits=13 is above the limit of 12"),
    ("static:bits=6,read=7,noise=0.1", "read=7 is above the limit of 6"),
    ("static:bits=6,read=0,noise=0.1", "read must be an int >= 1"),
    ("static:bits=6,read=3,noise=0.6", "noise must be a number in [0.0, 0.5], got 0.6"),
    ("static:bits=6,read=3,noise=0.1,mix=0.7", "mix must be a number in [0.0, 0.5], got 0.7"),
    ("static:bits=6,read=3,noise=0.1,actions=3", "actions=3 is more than the 2 distinct readings"),
    ("static:bits=3,read=3,noise=0.1", "actions=2 is more than the 1 distinct readings"),
    ("static:bits=6,read=3,noise=0.1,actions=1", "actions must be an int >= 2"),
    ("static:bits=6,read=3,noise=0.1,seed=-1", "seed must be an int >= 0"),
    ("static:bits=6,read=3,noise=0.1,discount=1.5", "discount must be in (0, 1]"),
    ("static:bits=6,read=three,noise=0.1", "read='three' is not an int"),
    ("parity:bits=6,obs=3,noise=0.1", "missing order"),
    ("parity:bits=6,obs=3,order=7,noise=0.1", "order=7 is above the limit of 6"),
    ("parity:bits=12,obs=3,order=9,noise=0.1", "order=9 is above the limit of 8"),
    ("parity:bits=6,obs=0,order=2,noise=0.1", "obs must be an int >= 1"),
    ("parity:bits=6,obs=3,order=2,noise=0.1,fn=xor", "fn must be one of ['parity', 'majority', 'threshold']"),
    ("parity:bits=6,obs=3,order=4,noise=0.1,fn=threshold", "t (the threshold) is needed with fn=threshold"),
    ("parity:bits=6,obs=3,order=4,noise=0.1,t=2", "t (the threshold) is needed with fn=threshold and only there"),
    ("parity:bits=6,obs=3,order=4,noise=0.1,fn=threshold,t=5", "t=5 is above the limit of 4"),
    ("parity:bits=6,obs=3,order=4,noise=0.1,actions=65", "actions=65 is above the limit of 64"),
    ("parity:bits=6,obs=3,order=4,noise=-0.1", "noise must be a number in [0.0, 0.5]"),
    ("needle:bits=6,actions=8,detect=0.9", "missing false_alarm"),
    ("needle:bits=6,actions=6,detect=0.9,false_alarm=0.1", "actions must be a power of two, got 6"),
    ("needle:bits=2,actions=8,detect=0.9,false_alarm=0.1", "actions=8 is above the limit of 4"),
    ("needle:bits=6,actions=8,detect=1.1,false_alarm=0.1", "detect must be a number in [0.0, 1.0], got 1.1"),
    ("needle:bits=6,actions=8,detect=0.9,false_alarm=nan", "false_alarm must be a number in [0.0, 1.0]"),
    ("needle:bits=6,actions=8,detect=0.9,false_alarm=0.1,extra=4", "extra=4 is above the limit of 3"),
    ("needle:bits=6,actions=8,detect=0.9,false_alarm=0.1,noise=0.9", "noise must be a number in [0.0, 0.5]"),
])
def test_bad_specs_name_the_culprit(spec, words):
    with pytest.raises(ValueError) as info:
        qbrl.load(spec)
    assert words in str(info.value) and spec in str(info.value)
