"""Problem families for mapping the quantum advantage (issue 11): the ``search:`` family (cube and
ring layouts) against hand-derived exact values, through the compiler's statevector and through a
``.pomdp`` round trip; and the random DDNs' knobs (``obs_noise``, ``obs_concentration``, ``mix``),
which leave every existing seeded network bit-for-bit unchanged when off."""

from __future__ import annotations

import hashlib
import itertools
import math

import numpy as np
import pytest
from circuit_helpers import assert_b_matches_exact, random_belief
from pomdp_helpers import assert_same_network, assert_same_updates
from scipy import stats

import qbrl
import qbrl.exact as ex
from qbrl.problems import FAMILIES, search_problem, search_spec
from qbrl.problems.pomdp import flatten, write_pomdp
from qbrl.problems.random_ddn import random_ddn, random_ddn_dict

ALPHA = 0.001  # significance of the distribution tests


def _rows_sum_to_one(d):
    for n in d.topological_order:
        if n in d.states or n in d.actions:
            continue
        t = d.cpt(n)
        assert t.shape == tuple(d.card(p) for p in d.parents(n)) + (d.card(n),), n
        np.testing.assert_allclose(t.sum(axis=-1), 1.0, rtol=0, atol=1e-12, err_msg=n)


def _transition(d, a=0):
    """T[s, s'] over joint indices (the exact kernel summed over observations)."""
    return ex.transition_kernel(d, a).sum(axis=2)


def _hash(d) -> str:
    h = hashlib.sha256()
    for n in d.topological_order:
        if n in d.states or n in d.actions:
            continue
        h.update(n.encode())
        h.update(repr(d.parents(n)).encode())
        h.update(np.ascontiguousarray(d.cpt(n)).tobytes())
    return h.hexdigest()


# ---------------------------------------------------------------------------------------------- search: cube
def test_cube_structure_and_parents():
    d = qbrl.load("search:bits=3,noise=0.1,mix=0.4,actions=4")
    assert d.states == ("x0", "x1", "x2") and d.next_states == ("x0'", "x1'", "x2'")
    assert d.observations == ("o0", "o1", "o2") and d.actions == ("probe",)
    assert d.action_labels == ("probe0", "probe1", "probe2", "probe3")
    assert d.n_states == 8 and d.n_observations == 8 and d.rewards == ("reward",)
    for j in range(3):
        assert d.parents(f"x{j}'") == (f"x{j}",)
        assert d.parents(f"o{j}") == (f"x{j}'",)
        np.testing.assert_array_equal(d.cpt(f"x{j}'"), [[0.8, 0.2], [0.2, 0.8]])  # flips w.p. mix/2
        np.testing.assert_array_equal(d.cpt(f"o{j}"), [[0.9, 0.1], [0.1, 0.9]])
    assert d.parents("reward") == ("x0", "x1", "probe")  # log2(4) = 2 top coordinates
    assert d.variables["reward"].values == (0.0, 1.0) and d.discount == 0.95
    np.testing.assert_array_equal(d.initial_belief(), np.full((2, 2, 2), 1 / 8))
    _rows_sum_to_one(d)
    assert max(d.cpt(n).size for n in d.topological_order if n not in d.states + d.actions) == 2 * 2 * 4 * 2


@pytest.mark.parametrize("k", [3, 8])  # 8: beyond the dense kernel, the factored contraction
@pytest.mark.parametrize("noise, mix", [(0.05, 0.5), (0.3, 0.0), (0.0, 1.0)])
def test_cube_observations_are_uniform_from_a_uniform_belief(k, noise, mix):
    """x' stays uniform (symmetric flips) and the sensor is symmetric: P(o | uniform, a) = 2^-K."""
    d = search_problem(bits=k, noise=noise, mix=mix)
    for a in range(d.n_actions):
        p = ex.observation_probabilities(d, d.initial_belief(), a)
        assert p.shape == (2,) * k
        np.testing.assert_allclose(p, 2.0**-k, rtol=1e-12, atol=0)


def test_cube_transition_is_independent_flips():
    """T(s' | s) = (mix/2)^h (1 - mix/2)^(K - h), h = Hamming distance of the two cells."""
    k, mix = 3, 0.6
    d = search_problem(bits=k, noise=0.1, mix=mix)
    t = _transition(d)
    for s, s1 in itertools.product(range(2**k), repeat=2):
        h = bin(s ^ s1).count("1")
        assert abs(t[s, s1] - (mix / 2) ** h * (1 - mix / 2) ** (k - h)) < 1e-15
    np.testing.assert_allclose(_transition(search_problem(bits=k, noise=0.1, mix=1.0)), 1 / 8, rtol=0, atol=1e-15)
    np.testing.assert_allclose(_transition(search_problem(bits=k, noise=0.1, mix=0.0)), np.eye(8), rtol=0, atol=1e-15)


@pytest.mark.parametrize("mix", [0.0, 0.5, 1.0])
def test_cube_noiseless_sensor_pins_the_cell(mix):
    """noise=0: observing o leaves the point mass on cell o (joint index = cell), from the uniform
    belief and, for mix=1, from any belief."""
    d = search_problem(bits=3, noise=0.0, mix=mix)
    beliefs = [d.initial_belief()] + ([random_belief(d, np.random.default_rng(1))] if mix == 1 else [])
    for b in beliefs:
        for o in range(8):
            post = ex.belief_update(d, b, 1, o).reshape(-1)
            np.testing.assert_allclose(post, np.eye(8)[o], rtol=0, atol=1e-15)


def test_cube_noisy_posterior_by_hand():
    """From uniform with mix=1 the prior on x' is uniform, so b'(x') ∝ Π_j P(o_j | x'_j):
    ε^h (1-ε)^(K-h) normalised (h = Hamming distance to o)."""
    eps = 0.2
    d = search_problem(bits=3, noise=eps, mix=1.0)
    post = ex.belief_update(d, random_belief(d, np.random.default_rng(2)), 0, 5).reshape(-1)
    want = np.array([eps ** bin(c ^ 5).count("1") * (1 - eps) ** (3 - bin(c ^ 5).count("1")) for c in range(8)])
    np.testing.assert_allclose(post, want / want.sum(), rtol=1e-12)


# ---------------------------------------------------------------------------------------------- search: ring
def test_ring_structure_and_transition_rows():
    n, mix = 10, 0.3
    d = qbrl.load(f"search:layout=ring,cells={n},bits=2,noise=0.1,mix={mix}")
    assert d.states == ("target",) and d.n_states == n and d.observations == ("o0", "o1")
    assert d.parents("target'") == ("target",) and d.parents("reward") == ("target", "probe")
    assert all(d.parents(o) == ("target'",) for o in d.observations)
    _rows_sum_to_one(d)
    t = d.cpt("target'")
    for c in range(n):  # jump w.p. mix to a uniform cell, else -1 / 0 / +1 w.p. 1/3 each
        for c1 in range(n):
            near = (c1 - c) % n in (0, 1, n - 1)
            assert abs(t[c, c1] - (mix / n + (1 - mix) / 3 * near)) < 1e-15
    np.testing.assert_allclose(t[0], [0.03 + 0.7 / 3, 0.03 + 0.7 / 3] + [0.03] * 7 + [0.03 + 0.7 / 3], rtol=1e-14)
    two = search_problem(layout="ring", cells=2, bits=1, noise=0.0, mix=0.0).cpt("target'")
    np.testing.assert_allclose(two, [[1 / 3, 2 / 3], [2 / 3, 1 / 3]], rtol=1e-14)  # -1 and +1 coincide
    np.testing.assert_allclose(search_problem(layout="ring", cells=6, bits=1, noise=0.1, mix=1.0).cpt("target'"),
                               1 / 6, rtol=1e-14)
    with pytest.raises(ValueError, match="actions=2 does not divide cells=7"):  # odd rings have no regions
        search_problem(layout="ring", cells=7, bits=1, noise=0.1, mix=1.0)


def test_ring_sensor_reads_the_top_bits():
    """6 cells: 3-bit codes; bits=2 reads the top two (o0 most significant), each flipped w.p. ε."""
    eps = 0.1
    d = search_problem(layout="ring", cells=6, bits=2, noise=eps, mix=0.0)
    for c in range(6):
        top = [(c >> 2) & 1, (c >> 1) & 1]
        for j, bit in enumerate(top):
            assert d.cpt(f"o{j}")[c, bit] == 1 - eps and d.cpt(f"o{j}")[c, 1 - bit] == eps
    d0 = search_problem(layout="ring", cells=8, bits=2, noise=0.0, mix=1.0)
    for o in range(4):  # noiseless top bits: uniform on the two cells whose code starts with o
        post = ex.belief_update(d0, d0.initial_belief(), 0, o)
        np.testing.assert_allclose(post, np.isin(np.arange(8), [2 * o, 2 * o + 1]) / 2, rtol=0, atol=1e-15)
    full = search_problem(layout="ring", cells=8, bits=3, noise=0.0, mix=0.5)
    for o in range(8):
        np.testing.assert_allclose(ex.belief_update(full, full.initial_belief(), 1, o), np.eye(8)[o], atol=1e-15)


# ---------------------------------------------------------------------------------------------- search: reward
@pytest.mark.parametrize("spec, cells", [("search:bits=3,noise=0.1,mix=0.5,actions=4", 8),
                                         ("search:bits=3,noise=0.1,mix=0.5,actions=8", 8),
                                         ("search:bits=2,noise=0.1,mix=0.5", 4),
                                         ("search:layout=ring,cells=12,bits=2,noise=0.1,mix=0.5,actions=4", 12)])
def test_reward_is_one_exactly_in_the_probed_region(spec, cells):
    d = qbrl.load(spec)
    size = cells // d.n_actions
    for c in range(cells):
        point = np.eye(cells)[c].reshape(d.state_shape)
        for a in range(d.n_actions):
            assert ex.expected_reward(d, point, a) == float(c // size == a), (c, a)
            np.testing.assert_array_equal(ex.reward_probabilities(d, point, a), np.eye(2)[int(c // size == a)])
    for a in range(d.n_actions):  # uniform belief: the region's share of the cells
        assert abs(ex.expected_reward(d, d.initial_belief(), a) - 1 / d.n_actions) < 1e-15


# ---------------------------------------------------------------------------------------------- search: circuits
@pytest.mark.parametrize("spec", ["search:bits=2,noise=0.1,mix=0.3", "search:bits=2,noise=0.0,mix=1.0,actions=4",
                                  "search:layout=ring,cells=4,bits=2,noise=0.2,mix=0.5",
                                  "search:layout=ring,cells=6,bits=2,noise=0.1,mix=0.2"])
def test_compiled_b_statevector_equals_exact_joint(spec):
    """The compiler's B for every action and template kind against the exact joint."""
    d = qbrl.load(spec)
    assert_b_matches_exact(d)
    assert_b_matches_exact(d, belief=random_belief(d, np.random.default_rng(3), sparse=True), actions=[1])


@pytest.mark.parametrize("spec, qubits", [("search:bits=3,noise=0.1,mix=0.5", 3 * 3),
                                          ("search:layout=ring,cells=6,bits=2,noise=0.1,mix=0.5", 2 * 3 + 2)])
def test_belief_update_qubits(spec, qubits):
    from qbrl.compile import belief_update_template

    tpl = belief_update_template(qbrl.load(spec), 0, 0)
    assert tpl.layout.num_variable_qubits == qubits
    assert tpl.B.num_qubits == qubits + (tpl.layout.ancilla is not None)


# ---------------------------------------------------------------------------------------------- search: specs
@pytest.mark.parametrize("spec", [
    "search:bits=6,noise=0.05,mix=0.5",
    "search:layout=ring,cells=64,bits=6,noise=0.05,mix=0.5",
    "search:bits=2,noise=0.0,mix=1.0,actions=4,seed=3,discount=0.9",
    "search:layout=ring,cells=10,bits=2,noise=0.5,mix=0.0,actions=2",
])
def test_canonical_spec_round_trips(spec):
    d = qbrl.load(spec)
    canonical = spec.replace(",actions=2", "")
    assert d.name == canonical and qbrl.load(d.name).name == canonical
    assert _hash(qbrl.load(d.name)) == _hash(d)


def test_spec_normalisation_and_seed():
    d = qbrl.load("search: mix=0.5 , noise=0.05,bits=3, layout=cube, cells=8, discount=0.95")
    assert d.name == "search:bits=3,noise=0.05,mix=0.5" == search_spec(bits=3, noise=0.05, mix=0.5)
    s7 = qbrl.load("search:bits=3,noise=0.05,mix=0.5,seed=7")
    assert s7.name.endswith(",seed=7") and _hash(s7) == _hash(d)  # the seed changes nothing but the name
    assert FAMILIES["search"]("search:bits=1,noise=0,mix=0").name == "search:bits=1,noise=0.0,mix=0.0"


@pytest.mark.parametrize("spec, words", [
    ("search:bits=3,noise=0.1", "missing mix"),
    ("search:noise=0.1,mix=0.5", "missing bits"),
    ("search:bits=3,noise=0.1,mix=0.5,colour=red", "unknown key 'colour'"),
    ("search:bits=3,bits=4,noise=0.1,mix=0.5", "'bits' given twice"),
    ("search:bits=three,noise=0.1,mix=0.5", "bits='three' is not an int"),
    ("search:bits=3,noise=low,mix=0.5", "noise='low' is not a float"),
    ("search:bits=3,noise,mix=0.5", "'noise' is not key=value"),
    ("search:bits=0,noise=0.1,mix=0.5", "bits must be an int >= 1"),
    ("search:bits=13,noise=0.1,mix=0.5", "bits=13 is above the limit of 12"),
    ("search:bits=3,noise=0.6,mix=0.5", "noise must be a number in [0.0, 0.5], got 0.6"),
    ("search:bits=3,noise=nan,mix=0.5", "noise must be a number in [0.0, 0.5]"),
    ("search:bits=3,noise=0.1,mix=1.5", "mix must be a number in [0.0, 1.0], got 1.5"),
    ("search:bits=3,noise=0.1,mix=-0.1", "mix must be a number in [0.0, 1.0]"),
    ("search:bits=3,noise=0.1,mix=0.5,layout=torus", "layout must be one of ['cube', 'ring'], got 'torus'"),
    ("search:bits=3,noise=0.1,mix=0.5,cells=9", "the cube layout has cells = 2^bits = 8, got cells=9"),
    ("search:bits=3,noise=0.1,mix=0.5,actions=3", "actions must be a power of two, got 3"),
    ("search:bits=3,noise=0.1,mix=0.5,actions=1", "actions must be an int >= 2"),
    ("search:bits=2,noise=0.1,mix=0.5,actions=8", "actions=8 is above the limit of 4"),
    ("search:bits=3,noise=0.1,mix=0.5,seed=-1", "seed must be an int >= 0"),
    ("search:bits=3,noise=0.1,mix=0.5,discount=0", "discount must be in (0, 1]"),
    ("search:layout=ring,bits=3,noise=0.1,mix=0.5", "layout=ring needs cells=N"),
    ("search:layout=ring,cells=1,bits=1,noise=0.1,mix=0.5", "cells must be an int >= 2"),
    ("search:layout=ring,cells=5000,bits=1,noise=0.1,mix=0.5", "cells=5000 is above the limit of 4096"),
    ("search:layout=ring,cells=6,bits=4,noise=0.1,mix=0.5", "bits=4 is more than the 3 bits of the code of 6 cells"),
    ("search:layout=ring,cells=6,bits=2,noise=0.1,mix=0.5,actions=4", "actions=4 does not divide cells=6"),
    ("search:bits=99999999999999,noise=0.1,mix=0.5", "far too large"),
])
def test_bad_search_specs_name_the_culprit(spec, words):
    with pytest.raises(ValueError) as info:
        qbrl.load(spec)
    assert words in str(info.value) and spec in str(info.value)


def test_bad_keywords_name_the_culprit():
    with pytest.raises(ValueError, match="noise must be a number"):
        search_problem(bits=2, noise="0.1", mix=0.5)
    with pytest.raises(ValueError, match="bits must be an int"):
        search_problem(bits=2.0, noise=0.1, mix=0.5)
    with pytest.raises(TypeError):
        search_problem(2, 0.1, 0.5)  # keyword-only
    with pytest.raises(ValueError, match=r"unknown problem 'search'.*'search:bits=K,noise=E,mix=M'"):
        qbrl.load("search")


# ---------------------------------------------------------------------------------------------- search: files
@pytest.mark.parametrize("spec", ["search:bits=2,noise=0.1,mix=0.3,actions=4",
                                  "search:layout=ring,cells=4,bits=2,noise=0.2,mix=0.5"])
def test_write_pomdp_round_trip(spec, tmp_path):
    """Observations depend on s' only and the reward is deterministic given (s, a): the file says it
    all, flattened to joint indices."""
    d = qbrl.load(spec)
    path = tmp_path / "search.pomdp"
    write_pomdp(d, path)
    again = qbrl.load(path)
    assert again.n_states == d.n_states and again.n_observations == d.n_observations
    assert_same_network(flatten(d), again, labels=False)
    assert_same_updates(d, again)


# ---------------------------------------------------------------------------------------------- random: knobs
# Pinned from main (commit a599cce) before the knobs existed: the same specs must keep these CPTs.
PINNED = {
    "random:states=3,obs=2,max_parents=2,seed=7":
        "8993e93b76ffb3d6e2a0c6b78db7eb3d6f8bfcd49317de47bfb5a00514cab778",
    "random:states=4,obs=2,max_parents=3,seed=11,values=3,obs_values=3,concentration=0.5":
        "ee6daff68df8447b7e6c24ae789b0479ba39787f5b3b5736723c1969d868a61e",
    "random:states=2,obs=1,max_parents=2,seed=1,reward=deterministic,actions=3,parents=uniform":
        "8ca746657b5191e1f9c62c2d8ab9e65fb745ed833272ad90d1c9f519bece432d",
}


@pytest.mark.parametrize("spec", sorted(PINNED))
def test_default_knobs_keep_the_networks_of_main(spec):
    d = qbrl.load(spec)
    assert _hash(d) == PINNED[spec]
    for extra in (",mix=0", ",mix=0.0"):
        same = qbrl.load(spec + extra)
        assert _hash(same) == PINNED[spec] and same.name == d.name
    conc = "0.5" if "concentration=0.5" in spec else "1.0"  # equal to concentration: the same as leaving it out
    assert _hash(qbrl.load(spec + f",obs_concentration={conc}")) == PINNED[spec]


def test_pinned_values_of_main():
    d = qbrl.load("random:states=3,obs=2,max_parents=2,seed=7")
    assert d.parents("s0'") == ("s0", "action") and d.parents("o1") == ("s0'", "s1'")
    assert d.cpt("s0'").reshape(-1)[:3].tolist() == [0.003459997360802403, 0.9965400026391976, 0.6568724568341875]
    assert d.cpt("o1").reshape(-1)[:3].tolist() == [0.6864624623837303, 0.3135375376162697, 0.6846585145026889]
    assert d.cpt("reward").reshape(-1)[:3].tolist() == [0.45953432701703867, 0.4895528175692097, 0.050912855413751845]


BASE = "random:states=4,obs=3,max_parents=3,seed=5,obs_values=3"


def _same_except(a, b, changed):
    for n in a.topological_order:
        if n in a.states or n in a.actions:
            continue
        assert a.parents(n) == b.parents(n), n
        if n in changed:
            assert not np.array_equal(a.cpt(n), b.cpt(n)), n
        else:
            np.testing.assert_array_equal(a.cpt(n), b.cpt(n), err_msg=n)


def test_obs_noise_rows():
    base = qbrl.load(BASE)
    zero, one, mid = (qbrl.load(f"{BASE},obs_noise={e}") for e in (0, 1, 0.3))
    assert zero.name == f"{BASE},obs_noise=0.0" and qbrl.load(mid.name).name == mid.name
    for o in base.observations:
        t0 = zero.cpt(o)
        assert set(np.unique(t0).tolist()) <= {0.0, 1.0} and np.all(t0.sum(axis=-1) == 1)  # one-hot rows
        np.testing.assert_allclose(one.cpt(o), 1 / 3, rtol=0, atol=1e-15)
        np.testing.assert_allclose(mid.cpt(o), 0.7 * t0 + 0.1, rtol=0, atol=1e-15)  # same f for every ε
    _same_except(base, zero, set(base.observations))
    _rows_sum_to_one(mid)


def test_obs_noise_function_is_uniform_over_values():
    """f(parents) ~ uniform over the 3 values: chi-square over all rows of 30 observations."""
    spec = random_ddn_dict(8, 30, 4, 2024, obs_values=3, obs_noise=0.0)
    f = np.concatenate([spec["cpts"][f"o{j}"].argmax(axis=-1).reshape(-1) for j in range(30)])
    assert f.size == 30 * 16
    assert stats.chisquare(np.bincount(f, minlength=3)).pvalue > ALPHA


def test_mix_rows():
    base = qbrl.load(BASE)
    full, half = qbrl.load(f"{BASE},mix=1"), qbrl.load(f"{BASE},mix=0.5")
    assert half.name == f"{BASE},mix=0.5"
    for s in base.next_states:
        np.testing.assert_allclose(full.cpt(s), 0.5, rtol=0, atol=1e-15)
        np.testing.assert_allclose(half.cpt(s), 0.5 * base.cpt(s) + 0.25, rtol=0, atol=1e-15)
    _same_except(base, half, set(base.next_states))
    np.testing.assert_allclose(_transition(full), 1 / 16, rtol=0, atol=1e-15)


@pytest.mark.parametrize("c", [0.1, 4.0])
def test_obs_concentration_changes_only_the_observations(c):
    base = qbrl.load(BASE)
    d = qbrl.load(f"{BASE},obs_concentration={c}")
    assert d.name == f"{BASE},obs_concentration={c}"
    _same_except(base, d, set(base.observations))
    spec = random_ddn_dict(8, 30, 4, 2024, obs_concentration=c, concentration=1.0)
    first = np.concatenate([spec["cpts"][f"o{j}"][..., 0].reshape(-1) for j in range(30)])
    assert stats.kstest(first, stats.beta(c, c).cdf).pvalue > ALPHA  # Dirichlet(c, c) rows
    trans = np.concatenate([spec["cpts"][f"s{i}'"][..., 0].reshape(-1) for i in range(8)])
    assert stats.kstest(trans, stats.beta(1, 1).cdf).pvalue > ALPHA  # the others keep concentration


def test_knobs_compile_and_keep_their_keywords():
    d = random_ddn(2, 2, 2, 4, obs_noise=0.2, mix=0.3)
    assert d.name == "random:states=2,obs=2,max_parents=2,seed=4,obs_noise=0.2,mix=0.3"
    assert_b_matches_exact(d, kinds=("belief_update", "observation"))


@pytest.mark.parametrize("spec, words", [
    (f"{BASE},obs_noise=1.5", "obs_noise must be a number in [0, 1], got 1.5"),
    (f"{BASE},obs_noise=-0.1", "obs_noise must be a number in [0, 1]"),
    (f"{BASE},mix=2", "mix must be a number in [0, 1], got 2.0"),
    (f"{BASE},mix=nan", "mix must be a number in [0, 1]"),
    (f"{BASE},obs_concentration=0", "obs_concentration must be a positive number"),
    (f"{BASE},obs_concentration=inf", "obs_concentration must be a positive number"),
    (f"{BASE},obs_noise=0.1,obs_concentration=0.2", "obs_noise and obs_concentration exclude each other"),
    (f"{BASE},obs_noise=low", "obs_noise='low' is not a float"),
])
def test_bad_knobs_name_the_culprit(spec, words):
    with pytest.raises(ValueError) as info:
        qbrl.load(spec)
    assert words in str(info.value)


def test_families_registry():
    assert set(FAMILIES) == {"random", "search", "sparse", "static", "parity", "needle"}
    assert qbrl.load("random:states=2,obs=1,max_parents=1").name == FAMILIES["random"](
        "random:states=2,obs=1,max_parents=1").name
    assert math.isclose(qbrl.load("search:bits=2,noise=0.1,mix=0.5,discount=0.5").discount, 0.5)
