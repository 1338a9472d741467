"""qbrl.bn: static Bayesian networks read, converted, solved exactly and sampled on the one-slice DDN.

References: pgmpy's VariableElimination (an independent exact solver) for posteriors; the product
of the CPTs enumerated assignment by assignment for the statevector of B; pyAgrum's own BIF parser
(which reads numbers as float32, hence 1e-7) for the axis order of real tables. Sampling is tested
by Pearson's chi-square goodness of fit against the exact posterior at significance 1e-3 with
fixed seeds (bins with expected count < 5 pooled; df = bins - 1).
"""

from __future__ import annotations

import itertools
import re
import warnings

import numpy as np
import pytest
from qiskit.quantum_info import Statevector
from scipy import stats as sps

import qbrl
from qbrl.bn import (
    MAX_JOINT_STATES,
    StaticNetwork,
    exact_posterior,
    from_pgmpy,
    from_pyagrum,
    one_slice,
    query,
    read,
    to_pgmpy,
    to_pyagrum,
)
from qbrl.bn.readers import bundled_networks
from qbrl.compile import belief_update_template
from qbrl.errors import LimitExceeded, ModelError, ParseError

pgmpy = pytest.importorskip("pgmpy")  # the bn extra
gum = pytest.importorskip("pyagrum")
from pgmpy.inference import VariableElimination  # noqa: E402
from pgmpy.readwrite import BIFReader, XMLBIFWriter  # noqa: E402

NAMES = ("asia", "cancer", "earthquake", "survey", "sachs", "child", "insurance", "alarm")
ALPHA = 1e-3


def net_of(name: str) -> StaticNetwork:
    with warnings.catch_warnings():  # bnlearn's tables are rounded: rows off by up to 1e-7
        warnings.simplefilter("ignore", UserWarning)
        return read(name)  # cached by path: each file is parsed once per session


def rain() -> StaticNetwork:
    return StaticNetwork("rain", ["wet", "rain"], {"rain": ["yes", "no"], "wet": ["yes", "no"]},
                         {"wet": ["rain"]}, {"rain": [0.2, 0.8], "wet": [[0.9, 0.1], [0.1, 0.9]]})


def chi2_p(posterior: dict, exact: dict, n: int) -> float:
    """Pearson chi-square p-value of n samples with frequencies ``posterior`` against ``exact``."""
    obs = np.array([posterior[k] * n for k in exact])
    exp = np.array([exact[k] * n for k in exact])
    assert np.all(obs[exp == 0] == 0), "a sample has exact probability 0"
    obs, exp = obs[exp > 0], exp[exp > 0]
    small = exp < 5
    if small.any():
        obs = np.append(obs[~small], obs[small].sum())
        exp = np.append(exp[~small], exp[small].sum())
    if len(exp) < 2:
        return 1.0
    return float(sps.chisquare(obs, exp).pvalue)


def random_queries(net: StaticNetwork, seed: int, n: int = 3):
    """Fixed rule: evidence is the values of a forward sample (so P(e) > 0); 1-2 targets, 1-4
    evidence variables, drawn with ``default_rng(seed)``."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        x = {}
        for v in net.variables:
            row = net.cpts[v][tuple(x[p] for p in net.parents[v])]
            x[v] = int(rng.choice(len(row), p=row))
        names = list(rng.permutation(net.variables))
        k = 1 + i % 2
        ev = {v: net.values[v][x[v]] for v in names[k:k + 1 + int(rng.integers(0, 4))]}
        out.append((names[:k], ev))
    return out


# ---------------------------------------------------------------------- the value
def test_static_network_is_a_checked_topological_value():
    net = rain()
    assert net.variables == ("rain", "wet")  # stored parents first
    assert not net.cpt("wet").flags.writeable
    assert net.index("wet", 1) == net.index("wet", "no") == net.index("wet", "1") == 1
    with pytest.raises(ModelError, match="CPT of 'wet'.*sums to 1.2"):
        StaticNetwork("x", ["rain", "wet"], {"rain": ["y", "n"], "wet": ["y", "n"]}, {"wet": ["rain"]},
                      {"rain": [0.5, 0.5], "wet": [[0.5, 0.7], [0.5, 0.5]]})
    with pytest.raises(ModelError, match="CPT of 'wet' has shape"):
        StaticNetwork("x", ["rain", "wet"], {"rain": ["y", "n"], "wet": ["y", "n"]}, {"wet": ["rain"]},
                      {"rain": [0.5, 0.5], "wet": [0.5, 0.5]})
    with pytest.raises(ModelError, match="'a' lies on a cycle"):
        StaticNetwork("x", ["a", "b"], {"a": ["0", "1"], "b": ["0", "1"]}, {"a": ["b"], "b": ["a"]},
                      {"a": np.full((2, 2), 0.5), "b": np.full((2, 2), 0.5)})
    with pytest.raises(ModelError, match="'b' has unknown parent 'c'"):
        StaticNetwork("x", ["b"], {"b": ["0", "1"]}, {"b": ["c"]}, {"b": [0.5, 0.5]})
    with pytest.raises(ModelError, match="'b' lists the value 'u' twice"):
        StaticNetwork("x", ["b"], {"b": ["u", "u"]}, {}, {"b": [0.5, 0.5]})
    with pytest.raises(ModelError, match="missing CPT for variable 'b'"):
        StaticNetwork("x", ["b"], {"b": ["u", "v"]}, {}, {})


# ---------------------------------------------------------------------- reading and converting
@pytest.mark.parametrize("name", NAMES)
def test_round_trips_pgmpy_and_pyagrum_are_exact(name):
    net = net_of(name)
    for back in (from_pgmpy(to_pgmpy(net)), from_pyagrum(to_pyagrum(net)),
                 from_pyagrum(to_pyagrum(from_pgmpy(to_pgmpy(net))))):
        assert back.variables == net.variables
        for v in net.variables:
            assert back.values[v] == net.values[v] and back.parents[v] == net.parents[v]
            np.testing.assert_allclose(back.cpts[v], net.cpts[v], rtol=0, atol=1e-12)
    model = to_pgmpy(net)
    assert model.check_model()
    cpd = model.get_cpds(net.variables[-1])  # pgmpy's (card, *evidence) layout
    assert list(cpd.variables[1:]) == list(net.parents[net.variables[-1]])


@pytest.mark.parametrize("name", ["asia", "sachs", "insurance"])
def test_file_tables_match_pgmpy_and_pyagrum_parsers(name):
    path = bundled_networks()[name]
    net = net_of(name)
    raw = BIFReader(path=str(path)).get_model()  # exact numbers, before our renormalisation
    theirs = from_pyagrum(gum.loadBN(str(path)))  # an independent parser and axis order
    for v in net.variables:
        cpd = raw.get_cpds(v)
        np.testing.assert_allclose(np.moveaxis(cpd.values, 0, -1), net.cpts[v], atol=2e-7)
        assert theirs.parents[v] == net.parents[v]
        np.testing.assert_allclose(theirs.cpts[v], net.cpts[v], atol=2e-7)


def test_xmlbif_is_read_by_content(tmp_path):
    # pgmpy's XMLBIF writer rewrites non-word characters of labels ('<7.5' -> '_7_5', so child's two
    # CO2Report labels collide); insurance's labels are plain words
    net = net_of("insurance")
    XMLBIFWriter(to_pgmpy(net)).write(str(tmp_path / "insurance.xml"))
    (tmp_path / "insurance.txt").write_bytes((tmp_path / "insurance.xml").read_bytes())
    for file in ("insurance.xml", "insurance.txt"):
        back = read(tmp_path / file)
        assert set(back.variables) == set(net.variables)  # the writer lists variables in its own order
        for v in net.variables:
            assert back.values[v] == net.values[v] and back.parents[v] == net.parents[v]
            np.testing.assert_allclose(back.cpts[v], net.cpts[v], atol=1e-12)
    assert read(to_pgmpy(net)).variables == net.variables and read(net) is net
    assert read(to_pyagrum(net)).values["Age"] == net.values["Age"]


ODD_XML = """<?xml version="1.0" encoding="utf-8"?>
<BIF VERSION="0.3"><NETWORK><NAME>odd</NAME>
<VARIABLE TYPE="nature"><NAME>a</NAME><OUTCOME>p,q</OUTCOME><OUTCOME>r=s</OUTCOME><OUTCOME>&lt;5</OUTCOME></VARIABLE>
<VARIABLE TYPE="nature"><NAME>b</NAME><OUTCOME>x</OUTCOME><OUTCOME>y</OUTCOME></VARIABLE>
<DEFINITION><FOR>a</FOR><TABLE>0.2 0.3 0.5</TABLE></DEFINITION>
<DEFINITION><FOR>b</FOR><GIVEN>a</GIVEN><TABLE>0.9 0.1 0.5 0.5 0.1 0.9</TABLE></DEFINITION>
</NETWORK></BIF>
"""


def test_labels_with_commas_and_equals_survive(tmp_path):
    (tmp_path / "odd.xml").write_text(ODD_XML)
    net = read(tmp_path / "odd.xml")
    assert net.values["a"] == ("p,q", "r=s", "<5")
    back = from_pyagrum(to_pyagrum(from_pgmpy(to_pgmpy(net))))
    assert back.values == net.values and np.array_equal(back.cpts["b"], net.cpts["b"])
    assert exact_posterior(net, "b", {"a": "p,q"}) == pytest.approx({"x": 0.9, "y": 0.1})
    assert exact_posterior(net, "b", {"a": 1}) == exact_posterior(net, "b", {"a": "r=s"})


BAD_BIF = {
    "garbage.bif": ("garbage here\n", r"garbage\.bif:line 1: .*network"),
    "parent.bif": ("network x {\n}\nvariable a {\n  type discrete [ 2 ] { yes, no };\n}\n"
                   "probability ( a | b ) {\n  (yes) 0.5, 0.5;\n}\n", r"parent\.bif:line 6: .*not found"),
    "sums.bif": ("network x {\n}\nvariable a {\n  type discrete [ 2 ] { yes, no };\n}\n"
                 "probability ( a ) {\n  table 0.5, 0.7;\n}\n", r"sums\.bif:line 6: CPT of 'a'.*sums to 1\.2"),
    "empty.bif": ("", r"empty\.bif"),
    "bad.xml": ('<?xml version="1.0"?>\n<BIF VERSION="0.3"><NETWORK>\n', r"bad\.xml:line 3: .*XMLBIF"),
}


@pytest.mark.parametrize("file", sorted(BAD_BIF))
def test_bad_files_raise_parse_errors_naming_file_and_line(tmp_path, file):
    text, pattern = BAD_BIF[file]
    (tmp_path / file).write_text(text)
    with pytest.raises(ParseError, match=pattern):
        read(tmp_path / file)


def test_missing_sources_are_named():
    with pytest.raises(FileNotFoundError, match="no bundled network of that name.*asia"):
        read("asiaa")
    with pytest.raises(TypeError, match="bundled name"):
        read(3.5)


# ---------------------------------------------------------------------- exact inference
@pytest.mark.parametrize("name", NAMES)
def test_exact_posteriors_equal_pgmpy_variable_elimination(name):
    net = net_of(name)
    ve = VariableElimination(to_pgmpy(net))
    for targets, ev in random_queries(net, seed=NAMES.index(name)):
        ours = exact_posterior(net, targets, ev)
        factor = ve.query(targets, evidence=ev, joint=True, show_progress=False)
        for key, combo in zip(ours, itertools.product(*(net.values[t] for t in targets))):
            assert ours[key] == pytest.approx(factor.get_value(**dict(zip(targets, combo))), abs=1e-9)
        assert sum(ours.values()) == pytest.approx(1.0, abs=1e-12)


def test_exact_posterior_on_a_hand_calculation_and_impossible_evidence():
    post = exact_posterior(rain(), "rain", {"wet": "yes"})  # Bayes: 0.18 / (0.18 + 0.08)
    assert post == pytest.approx({"yes": 0.18 / 0.26, "no": 0.08 / 0.26}, abs=1e-15)
    sure = StaticNetwork("sure", ["a", "b"], {"a": ["x", "y"], "b": ["x", "y"]}, {"b": ["a"]},
                         {"a": [1.0, 0.0], "b": [[1.0, 0.0], [0.5, 0.5]]})
    with pytest.raises(qbrl.ImpossibleEvidence, match="b=y has probability 0"):
        exact_posterior(sure, "a", {"b": "y"})
    with pytest.raises(qbrl.ImpossibleEvidence):
        query(sure, "a", {"b": "y"}, backend="ideal", samples=10)


# ---------------------------------------------------------------------- the one-slice network
def brute_joint(net: StaticNetwork, names: tuple[str, ...], fixed: dict[str, int]) -> np.ndarray:
    """P(names | root evidence fixed) by the product of CPTs over every assignment (names must be
    ancestral together with the fixed roots)."""
    out = np.zeros(tuple(net.card(n) for n in names))
    for combo in itertools.product(*(range(net.card(n)) for n in names)):
        x = {**fixed, **dict(zip(names, combo))}
        out[combo] = np.prod([net.cpts[n][tuple(x[p] for p in net.parents[n]) + (x[n],)] for n in names])
    return out


@pytest.mark.parametrize("name, target, evidence", [
    ("asia", "lung", {"asia": "yes", "xray": "yes", "dysp": "no"}),  # root evidence -> action
    ("sachs", "Akt", {"Erk": "HIGH", "PKA": "LOW"}),  # 3-valued
    ("child", "Disease", {"BirthAsphyxia": "no", "LVHreport": "yes"}),  # 6-valued target
])
def test_state_preparation_is_the_pruned_joint_and_qubits_add_up(name, target, evidence):
    net = net_of(name)
    fixed = {k: net.index(k, v) for k, v in evidence.items()}
    sl = one_slice(net, (target,), fixed)
    keep = net.ancestral([target, *fixed])
    assert set(sl.actions) == {n for n in fixed if not net.parents[n]}
    assert set(sl.observations) == set(fixed) - set(sl.actions)
    assert set(sl.compiled) == set(keep) - set(sl.actions)
    tpl = belief_update_template(sl.ddn, sl.action_index(fixed), sl.observation_index(fixed))
    lay = tpl.layout
    assert lay.variables == sl.compiled  # the slice-t twins are pruned away: no qubit
    assert lay.num_variable_qubits == sl.qubits == sum(max(1, (net.card(n) - 1).bit_length()) for n in sl.compiled)
    assert tpl.B.num_parameters == 0
    probs = Statevector(tpl.B).probabilities()
    joint, invalid = lay.distribution(probs)
    assert invalid == pytest.approx(0.0, abs=1e-12)
    roots = {k: v for k, v in fixed.items() if k in sl.actions}
    np.testing.assert_allclose(joint, brute_joint(net, sl.compiled, roots), atol=1e-10)


def test_one_slice_is_cached_per_pattern_and_templates_are_reused():
    from qbrl.compile.cache import DEFAULT_CACHE  # the executors' default compile cache

    net = net_of("asia")
    a = one_slice(net, ("lung",), {"xray": 0, "dysp": 1})
    assert one_slice(net, ("lung",), ["dysp", "xray"]) is a
    assert one_slice(net, ("bronc",), ["xray"]) is not a
    r1 = query(net, "lung", {"xray": "yes", "dysp": "no"}, backend="aer", samples=20, rng=1)
    tpl = belief_update_template(a.ddn, 0, a.observation_index({"xray": 0, "dysp": 1}))
    cached = DEFAULT_CACHE.entries(a.ddn)
    r2 = query(net, "lung", {"xray": 0, "dysp": "1"}, backend="aer", samples=20, rng=2)
    assert DEFAULT_CACHE.entries(a.ddn).keys() == cached.keys() and r1.compiled == r2.compiled
    assert r1.qubits == r2.qubits == tpl.layout.num_variable_qubits == 8


def test_pruning_on_alarm_compiles_only_the_relevant_ancestors():
    net = net_of("alarm")
    ans = query(net, "HYPOVOLEMIA", {"CVP": "HIGH", "PCWP": "HIGH"}, backend="aer", samples=200, rng=3)
    assert set(ans.compiled) == {"HYPOVOLEMIA", "LVFAILURE", "LVEDVOLUME", "CVP", "PCWP"}  # of 37
    assert ans.qubits == 1 + 1 + 2 + 2 + 2
    assert ans.circuit_qubits in (ans.qubits, ans.qubits + 1)  # + the optional clean ancilla
    assert chi2_p(ans.posterior, ans.exact, ans.accepted) > ALPHA


def test_too_large_a_query_is_refused_before_building():
    with pytest.raises(LimitExceeded, match=re.escape(f"above the limit of {MAX_JOINT_STATES:.3g}")):
        query(net_of("alarm"), "HR", {"HRBP": "HIGH"}, backend="ideal", samples=10)


# ---------------------------------------------------------------------- sampling
def check_costs(ans, samples):
    hist = ans.stats.k_histogram
    assert ans.accepted == samples and ans.shots == sum(c for _, c in hist) >= samples
    assert ans.queries == sum((2 * k + 1) * c for k, c in hist)
    assert ans.iterations == sum(k * c for k, c in hist)
    assert ans.calls == ans.stats.sampler_jobs >= 1
    assert ans.tvd == pytest.approx(0.5 * sum(abs(ans.posterior[k] - ans.exact[k]) for k in ans.exact))
    assert sum(ans.posterior.values()) == pytest.approx(1.0)


CASES = [
    ("asia", "lung", {"xray": "yes", "dysp": "yes"}, 11),
    ("sachs", "Raf", {"Mek": "HIGH"}, 12),  # 3-valued target and evidence
    ("child", "Disease", {"LVHreport": "yes"}, 13),  # 6-valued target
    ("asia", ["lung", "bronc"], {"xray": "yes", "smoke": "no"}, 14),  # joint target, root evidence
    ("asia", "tub", {"either": "yes", "dysp": "yes"}, 15),  # an observed parent (either -> dysp)
]
IDEAL_ONLY = [  # 16 qubits: tens of seconds on Aer; its 6912 joint states take the factored exact path
    ("alarm", "PVSAT", {"FIO2": "LOW", "VENTALV": "LOW"}, 16),  # observed intermediate VENTALV
]


@pytest.mark.parametrize("backend, name, targets, evidence, seed",
                         [(b, *c) for b in ("ideal", "aer") for c in CASES] + [("ideal", *c) for c in IDEAL_ONLY])
def test_quantum_samples_fit_the_exact_posterior(backend, name, targets, evidence, seed):
    n = 1000
    ans = query(net_of(name), targets, evidence, backend=backend, samples=n, rng=seed)
    assert chi2_p(ans.posterior, ans.exact, n) > ALPHA
    check_costs(ans, n)
    assert ans.exact == pytest.approx(exact_posterior(net_of(name), targets, evidence), abs=1e-15)
    assert ans.evidence == evidence
    if backend == "ideal":
        assert ans.circuit_qubits is None
    else:
        assert ans.circuit_qubits in (ans.qubits, ans.qubits + 1) and ans.stats.cx > 0


def test_exact_belief_update_handles_observed_parents():
    """qbrl.exact on a one-slice DDN whose observation VENTALV is a parent of the state PVSAT
    (factored path: 6912 joint states) equals variable elimination on the network."""
    import qbrl.exact as ex

    net = net_of("alarm")
    fixed = {"FIO2": 0, "VENTALV": 1}
    sl = one_slice(net, ("PVSAT",), fixed)
    assert ex.transition_kernel(sl.ddn, 0) is None  # too large for the dense kernel
    post = ex.belief_update(sl.ddn, sl.belief(), sl.action_index(fixed), sl.observation_index(fixed))
    col = sl.target_columns[0]
    marginal = post.sum(axis=tuple(i for i in range(post.ndim) if i != col))
    assert marginal.tolist() == pytest.approx(list(exact_posterior(net, "PVSAT", fixed).values()), abs=1e-12)


def test_no_observed_evidence_accepts_every_shot_at_k0():
    net = net_of("asia")
    for ev in ({}, {"smoke": "yes", "asia": "no"}):  # nothing, or roots only: a constant observation
        ans = query(net, "either", ev, backend="aer", samples=300, rng=5)
        assert ans.queries == ans.shots == ans.accepted == 300 and ans.iterations == 0
        assert ans.p_accept == pytest.approx(1.0)
        assert chi2_p(ans.posterior, ans.exact, 300) > ALPHA
        assert "@evidence" in ans.compiled


def test_answer_to_dict_is_json_ready():
    import json

    ans = query(net_of("sachs"), "PIP2", {"Plcg": "HIGH"}, backend="ideal", samples=50, rng=0)
    d = json.loads(json.dumps(ans.to_dict()))
    for key in ("targets", "evidence", "posterior", "exact", "tvd", "queries", "shots", "accepted", "iterations",
                "calls", "qubits", "stats", "wall_s"):
        assert key in d
    assert d["stats"]["queries"] == d["queries"] and set(d["posterior"]) == set(net_of("sachs").values["PIP2"])


# ---------------------------------------------------------------------- bad input
@pytest.mark.parametrize("kwargs, error, pattern", [
    ({"targets": "nope"}, ValueError, "unknown target variable 'nope'"),
    ({"targets": []}, ValueError, "no target variable"),
    ({"targets": ["lung", "lung"]}, ValueError, "'lung' is listed twice"),
    ({"evidence": {"xray": "maybe"}}, ValueError, "unknown value 'maybe' of 'xray'"),
    ({"evidence": {"xray": 2}}, ValueError, "index 2 of 'xray' out of range"),
    ({"evidence": {"ghost": "yes"}}, ValueError, "unknown evidence variable 'ghost'"),
    ({"evidence": {"lung": "yes"}}, ValueError, "'lung' is both a target and evidence"),
    ({"samples": 0}, ValueError, "samples must be a positive int"),
    ({"samples": 2.5}, ValueError, "samples must be a positive int"),
    ({"backend": "qpu"}, ValueError, "unknown backend 'qpu'"),
    ({"schedule": "fast"}, ValueError, "unknown schedule 'fast'"),
    ({"rng": -1}, ValueError, "seed must be non-negative"),
])
def test_bad_queries_name_the_culprit(kwargs, error, pattern):
    args = {"targets": "lung", "evidence": {"xray": "yes"}, "backend": "ideal", "samples": 10, **kwargs}
    with pytest.raises(error, match=pattern):
        query(net_of("asia"), args.pop("targets"), args.pop("evidence"), **args)


def test_query_cap_raises_budget_exhausted():
    with pytest.raises(qbrl.BudgetExhausted):
        query(net_of("asia"), "lung", {"xray": "yes", "dysp": "yes"}, backend="ideal", samples=100,
              max_queries=50, rng=0)


def test_the_fixed_point_schedule_counts_its_own_circuits_cx():
    """A BN query run with the fixed-point schedule reports the CX of the fixed-point circuits it
    ran (the schedule reaches executed_resources), not those of B·G^l at the same k."""
    from qbrl.bn.inference import check_query
    from qbrl.bn.slicing import one_slice
    from qbrl.quantum import BeliefQuery, executed_resources, make_executor, make_schedule

    net = qbrl.bn.read("asia")
    evidence = {"xray": "yes", "dysp": "yes"}
    sched = make_schedule("fixed-point", lower_bound=0.05)
    ans = qbrl.bn.query(net, "lung", evidence, backend="aer", samples=30, rng=3, schedule=sched)
    targets, fixed = check_query(net, "lung", evidence)
    sl = one_slice(net, targets, fixed)
    q = BeliefQuery(sl.ddn, sl.belief(), sl.action_index(fixed), sl.observation_index(fixed), accepted=30)
    ex = make_executor("aer")
    with_fp = executed_resources(q, ans.stats, target=ex.target, opt=ex.opt, schedule=sched).cx
    as_grover = executed_resources(q, ans.stats, target=ex.target, opt=ex.opt).cx
    assert with_fp != as_grover  # the check has teeth: the phased iterates are other circuits
    assert ans.stats.cx == with_fp
