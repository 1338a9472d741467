"""POMDPX in and out (qbrl.problems.pomdpx): APPL's files against their Cassandra twins, RockSample
facts and the generator, planning values against a brute-force expectimax, quantum planning on the
small RockSample, round trips, and ParseErrors that name the file and the line."""

from __future__ import annotations

import importlib.util
import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from conftest import random_network
from pomdp_helpers import assert_same_network

import qbrl
from qbrl.compile import belief_update_template
from qbrl.errors import ParseError
from qbrl.planning import LookaheadPlanner
from qbrl.problems.pomdp import load_pomdp
from qbrl.problems.pomdpx import format_pomdpx, load_pomdpx, parse_pomdpx, write_pomdpx

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "qbrl" / "problems" / "data"
TIGER = DATA / "tiger-appl.pomdpx"
HALLWAY = DATA / "hallway-appl.pomdpx"
RS78 = DATA / "rocksample-7-8.pomdpx"
SMALL = DATA / "rocksample-3-2.pomdpx"
SMALL_ARGS = ["3", "2", "--rocks", "1,1", "2,0"]  # how SMALL was made (docs/pomdpx.md)


def _script():
    spec = importlib.util.spec_from_file_location("make_rocksample", ROOT / "scripts" / "make_rocksample.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


MAKE = _script()


# ---------------------------------------------------------------------- independent flat tables
def flat(ddn):
    """By einsum over the network's own CPTs: J[a, s, s', o] = P(s', o | s, a), R[a, s] = E[r | s, a]."""
    S, S1, Ob = list(ddn.states), list(ddn.next_states), list(ddn.observations)
    label = {n: i for i, n in enumerate(S + S1 + Ob)}
    out = [label[n] for n in S + S1 + Ob]
    J, R = [], []
    for a in range(ddn.n_actions):
        acts = ddn.action_values(a)

        def sliced(n, table, acts=acts):
            ps = ddn.parents(n)
            return table[tuple(acts.get(p, slice(None)) for p in ps)], [label[p] for p in ps if p not in acts]

        ops = []
        for n in S1 + Ob:
            t, axes = sliced(n, ddn.cpt(n))
            ops += [t, axes + [label[n]]]
        J.append(np.einsum(*ops, out).reshape(ddn.n_states, ddn.n_states, ddn.n_observations))
        r = np.zeros(ddn.n_states)
        for rv in ddn.rewards:
            t, axes = sliced(rv, ddn.cpt(rv) @ np.asarray(ddn.variables[rv].values, dtype=float))
            r += np.einsum(*ops, t, axes, out).reshape(ddn.n_states, -1).sum(axis=1)
        R.append(r)
    return np.array(J), np.array(R), ddn.initial_belief().reshape(-1)


def expectimax(J, R, b, gamma, h):
    """Q_h(b, ·): R·b at the leaves, R·b + γ Σ_o P(o | b, a) max Q_{h-1}(b'_o) above (paper §3.3)."""
    q = R @ b
    if h > 1:
        for a in range(len(R)):
            for o in range(J.shape[3]):
                joint = b @ J[a, :, :, o]  # P(s', o | b, a)
                p = joint.sum()
                if p > 0:
                    q[a] += gamma * p * expectimax(J, R, joint / p, gamma, h - 1).max()
    return q


def test_tiger_is_the_cassandra_tiger_95():
    x, c = load_pomdpx(TIGER), load_pomdp(DATA / "tiger.95.POMDP")
    for u, v in zip(flat(x), flat(c)):
        np.testing.assert_allclose(u, v, rtol=0, atol=1e-12)
    assert x.discount == c.discount == 0.95
    assert x.variables["state_0"].values == c.variables["state"].values == ("tiger-left", "tiger-right")
    assert x.action_labels == c.action_labels


def test_hallway_is_the_cassandra_hallway():
    """APPL's two encodings of Littman's hallway: R(s, a, s') in .pomdp, E[r | s, a] in POMDPX."""
    x, c = load_pomdpx(HALLWAY), load_pomdp(DATA / "hallway.POMDP")
    (Jx, Rx, bx), (Jc, Rc, bc) = flat(x), flat(c)
    assert Jx.shape == (5, 60, 60, 21)
    for u, v in ((Jx, Jc), (Rx, Rc), (bx, bc)):
        np.testing.assert_allclose(u, v, rtol=0, atol=1e-12)
    assert x.discount == c.discount
    assert (x.variables["state_0"].values, x.action_labels, x.observation_labels) == \
        (c.variables["state"].values, c.action_labels, c.observation_labels)


# ---------------------------------------------------------------------- RockSample
def test_rocksample_7_8_follows_the_definition():
    d = load_pomdpx(RS78)
    act, cell = d.variables["action_robot"].values, d.variables["robot_0"].values
    a, c = act.index, cell.index
    T, Z, rv = d.cpt("robot_1"), d.cpt("obs_sensor"), np.array(d.variables["reward_robot"].values)
    assert d.state_shape == (50,) + (2,) * 8 and len(act) == 13 and rv.tolist() == [-100.0, -10.0, 0.0, 10.0]

    def reward(action, where, rocks=(0,) * 8):
        row = d.cpt("reward_robot")[(a(action), c(where), *rocks)]
        assert row.max() == 1.0  # deterministic
        return rv[row.argmax()]

    rock0_good = (1,) + (0,) * 7
    assert reward("as", "s20", rock0_good) == 10 and reward("as", "s20") == -10  # rock 0 is at (2, 0)
    assert d.cpt("rock0_1")[a("as"), c("s20"), 1].tolist() == [1.0, 0.0]  # sampled: now bad
    assert d.cpt("rock0_1")[a("ame"), c("s20"), 1].tolist() == [0.0, 1.0]
    for y in range(7):  # east off the grid: +10 and the exit state; west off it: -100
        assert T[a("ame"), c(f"s6{y}"), c("st")] == 1.0 and reward("ame", f"s6{y}") == 10
        assert T[a("amw"), c(f"s0{y}"), c("st")] == 1.0 and reward("amw", f"s0{y}") == -100
    assert T[a("ame"), c("s03"), c("s13")] == 1.0 and reward("ame", "s03") == 0
    assert T[a("as"), c("s33"), c("st")] == 1.0 and reward("as", "s33") == -100  # no rock there
    assert np.all(T[:, c("st"), c("st")] == 1.0) and all(reward(x, "st") == 0 for x in act)
    for rock, (x, y), where in ((3, (6, 3), "s03"), (2, (3, 1), "s12"), (0, (2, 0), "s20")):
        d_ = math.dist((x, y), (int(where[1]), int(where[2])))
        p = round((1 + 2 ** (-d_ / 20)) / 2, 6)  # Smith & Simmons' efficiency, half-distance 20
        good = [0] * 8
        good[rock] = 1
        assert Z[(a(f"ac{rock}"), c(where), *good)].tolist() == pytest.approx([p, 1 - p], abs=1e-12)
        assert Z[(a(f"ac{rock}"), c(where), *[0] * 8)].tolist() == pytest.approx([1 - p, p], abs=1e-12)
    assert Z[a("ac3"), c("s03"), 0, 0, 0, 1, 0, 0, 0, 0, 0] == pytest.approx(0.906126, abs=1e-12)  # d = 6
    assert Z[a("ac0"), c("s20"), 1].reshape(-1, 2)[:, 0].tolist() == [1.0] * 128  # d = 0: exact


def _texts(text: bytes) -> list[tuple[str, str]]:
    tags = {"Var", "Parent", "ValueEnum", "Instance", "ProbTable", "ValueTable", "Discount"}
    return [(el.tag, " ".join(el.text.split())) for el in ET.fromstring(text).iter() if el.tag in tags]


def test_the_generator_reproduces_appl_rocksample_7_8():
    raw = RS78.read_bytes()
    desc = ET.fromstring(raw).find("Description").text
    rocks = [(int(x), int(y)) for x, y in re.findall(r"Rock\d+ is at \((\d+),(\d+)\)", desc)]
    start = tuple(int(t) for t in re.search(r"initial position is at \((\d+) (\d+)\)", desc).groups())
    assert len(rocks) == 8 and start == (0, 3)
    generated = MAKE.rocksample_pomdpx(7, rocks, start)
    assert_same_network(load_pomdpx(RS78), parse_pomdpx(generated), atol=1e-12)
    assert _texts(generated.encode()) == _texts(raw)  # entry by entry, in the same order


def test_the_small_rocksample_is_the_generator_output_and_fits_aer(tmp_path):
    out = tmp_path / "rs.pomdpx"
    assert MAKE.main([*SMALL_ARGS, "--out", str(out)]) == 0
    assert out.read_bytes() == SMALL.read_bytes()
    d = load_pomdpx(SMALL)
    assert d.state_shape == (10, 2, 2) and d.n_actions == 7
    qubits = {belief_update_template(d, a, o).layout.num_qubits for a in d.action_labels for o in d.observation_labels}
    assert qubits == {14}  # robot 4 + rocks 2, twice, + obs 1 + ancilla


# ---------------------------------------------------------------------- planning values
@pytest.mark.parametrize(("path", "horizon"), [(TIGER, 3), (SMALL, 2), (SMALL, 3)], ids=["tiger-3", "rs32-2", "rs32-3"])
def test_exact_lookahead_equals_brute_force_expectimax(path, horizon):
    d = load_pomdpx(path)
    J, R, b = flat(d)
    rec = LookaheadPlanner.from_names(d, horizon, belief="exact", reward="exact", observation="exact").plan(b)
    q = expectimax(J, R, b, d.discount, horizon)
    np.testing.assert_allclose(rec.q_values, q, rtol=0, atol=1e-9)
    assert rec.value == pytest.approx(q.max(), abs=1e-9)
    if path == SMALL and horizon == 3:
        assert d.action_labels[rec.action] == "ame" and rec.value == pytest.approx(0.95**2 * 10, abs=1e-9)


@pytest.mark.parametrize("backend", ["ideal", "aer"])
def test_the_small_rocksample_plans_with_quantum_belief_updates(backend):
    d = load_pomdpx(SMALL)
    planner = LookaheadPlanner.from_names(d, 2, belief="quantum", backend=backend, samples={"belief": 2})
    rec = planner.plan(d.initial_belief(), rng=2024)
    assert 0 <= rec.action < d.n_actions and rec.stats["belief"].queries > 0
    q = dict(zip(d.action_labels, rec.q_values))
    # west off the grid and sampling where no rock lies: -100, then the exit state (every reward 0)
    assert q["amw"] == pytest.approx(-100, abs=1e-9) and q["as"] == pytest.approx(-100, abs=1e-9)
    assert rec.value >= 0 and d.action_labels[rec.action] not in ("amw", "as")  # a check is worth >= 0


# ---------------------------------------------------------------------- round trips
@pytest.mark.parametrize("path", sorted(DATA.glob("*.pomdpx")), ids=lambda p: p.name)
def test_bundled_files_round_trip(path):
    d = load_pomdpx(path)
    assert_same_network(d, parse_pomdpx(format_pomdpx(d)), atol=1e-12)


def _expected_rewards(d):
    return {r: d.cpt(r) @ np.asarray(d.variables[r].values, dtype=float) for r in d.rewards}


def assert_same_but_rewards(a, b):
    """Same network except that each reward variable may hold other values: same E[r | parents]."""
    assert [(v.name, v.role, v.prev) for v in a.variables.values()] == [(v.name, v.role, v.prev) for v in b.variables.values()]
    for n, v in a.variables.items():
        assert a.parents(n) == b.parents(n), n
        if v.role not in ("action", "reward") and n not in a.states:
            assert tuple(map(str, v.values)) == b.variables[n].values, n
            np.testing.assert_allclose(b.cpt(n), a.cpt(n), rtol=0, atol=1e-12, err_msg=n)
    for r, e in _expected_rewards(a).items():
        np.testing.assert_allclose(_expected_rewards(b)[r], e, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.initial_belief(), a.initial_belief(), rtol=0, atol=1e-12)
    assert a.discount == b.discount


@pytest.mark.parametrize("spec", ["random:states=6,obs=3,max_parents=2,seed=1,reward=deterministic",
                                  "random:states=4,obs=2,max_parents=3,seed=5,values=3,actions=3,reward=deterministic"])
def test_random_networks_round_trip(spec):
    d = qbrl.load(spec)
    back = parse_pomdpx(format_pomdpx(d))
    assert_same_but_rewards(d, back)
    for r in d.rewards:  # the same value in every row; the values are those taken, sorted
        vals = np.asarray(d.variables[r].values)
        taken = vals[d.cpt(r).argmax(axis=-1)]
        assert back.variables[r].values == tuple(sorted(set(taken.reshape(-1).tolist())))
        np.testing.assert_array_equal(np.asarray(back.variables[r].values)[back.cpt(r).argmax(axis=-1)], taken)


def test_stochastic_rewards_are_refused_or_written_as_expectations():
    d = qbrl.load("random:states=6,obs=3,max_parents=2,seed=1")  # Dirichlet reward rows
    with pytest.raises(ValueError, match=r"reward variable 'reward' is stochastic.*reward='expected'"):
        format_pomdpx(d)
    back = parse_pomdpx(format_pomdpx(d, reward="expected"))
    assert_same_but_rewards(d, back)
    b = d.initial_belief()
    np.testing.assert_allclose(LookaheadPlanner(back, 2).plan(b).q_values, LookaheadPlanner(d, 2).plan(b).q_values,
                               rtol=0, atol=1e-9)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_factored_actions_intra_slice_edges_and_a_correlated_belief_round_trip(seed):
    d = random_network(seed, n_states=3, n_obs=2, n_actions=2, max_card=3, max_parents=3)
    text = format_pomdpx(d, reward="expected")
    assert text.count("<ActionVar") == 2 and "<Parent>s0</Parent>" in text  # the chain rule b(s1 | s0)
    assert_same_but_rewards(d, parse_pomdpx(text))


def test_write_load_and_qbrl_load(tmp_path):
    d = load_pomdpx(TIGER)
    path = tmp_path / "tiger.pomdpx"
    write_pomdpx(d, path)
    assert not [p for p in tmp_path.iterdir() if p.name != "tiger.pomdpx"]  # no temporary file left
    assert_same_network(d, load_pomdpx(path))
    assert_same_network(d, qbrl.load(str(path)))  # read by its content
    assert_same_network(d, qbrl.load("tiger-appl"))  # a bundled name
    assert qbrl.load("rocksample-3-2").name == "rocksample-3-2"


# ---------------------------------------------------------------------- errors: file and line
BASE = TIGER.read_text(encoding="latin-1")


def _edit(old: str, new: str, nth: int = 0) -> tuple[str, int]:
    """BASE with the nth ``old`` replaced by ``new``, and the line where the replacement starts."""
    i = -1
    for _ in range(nth + 1):
        i = BASE.index(old, i + 1)
    return BASE[:i] + new + BASE[i + len(old):], BASE.count("\n", 0, i) + 1


def _line(text: str, needle: str) -> int:
    return text.count("\n", 0, text.index(needle)) + 1


OBS_VAR = '<ObsVar vname="obs_sensor">\n<ValueEnum>obs-left obs-right</ValueEnum>\n</ObsVar>\n'
TRUNCATED = BASE[: BASE.index("<RewardFunction>") + 40]
NO_TRANSITION = BASE[: BASE.index("<StateTransitionFunction>")] + BASE[BASE.index("</StateTransitionFunction>") + 26:]
DUPLICATE = BASE.replace(OBS_VAR, OBS_VAR + "\n" + OBS_VAR)
NO_OPEN_RIGHT = BASE.replace("<Entry>\n<Instance>open-right * *</Instance>\n<ProbTable>0.5</ProbTable></Entry>", "", 1)
DOCTYPE = BASE.replace("<pomdpx ", '<!DOCTYPE pomdpx [<!ENTITY a "aaaa">]>\n<pomdpx ', 1)

CASES = {
    "truncated XML": (TRUNCATED, TRUNCATED.count("\n") + 1, "malformed XML"),
    "unknown parent": (*_edit("<Parent>action_agent state_1</Parent>", "<Parent>action_agent state_9</Parent>"),
                       r"unknown parent 'state_9' of 'obs_sensor'"),
    "bad Instance value": (*_edit("<Instance>open-left * *</Instance>", "<Instance>open-lft * *</Instance>"),
                           r"unknown value 'open-lft' of 'action_agent'"),
    "wrong table length": (*_edit("<ProbTable>0.85 0.15 0.15 0.85</ProbTable>", "<ProbTable>0.85 0.15 0.15</ProbTable>"),
                           r"wrong number of entries in <ProbTable>: 3 given; expected 4"),
    "non-normalised row": (*_edit("<ProbTable>0.85 0.15 0.15 0.85</ProbTable>", "<ProbTable>0.85 0.25 0.15 0.85</ProbTable>"),
                           r"row action_agent=listen, state_1=tiger-left of 'obs_sensor' sums to 1\.1"),
    "duplicate variable": (DUPLICATE, DUPLICATE.count("\n", 0, DUPLICATE.rindex(OBS_VAR)) + 1, r"duplicate variable name 'obs_sensor' \(first declared on line 16\)"),
    "missing StateTransitionFunction": (NO_TRANSITION, _line(BASE, "<pomdpx"), r"missing <StateTransitionFunction>"),
    "ADD parameter": (*_edit('<Parameter type = "TBL">', '<Parameter type = "ADD">', nth=3), r"Parameter type 'ADD' is not supported"),
    "missing Entry coverage": (NO_OPEN_RIGHT, _line(BASE, "<CondProb>\n<Var>state_1</Var>"),
                               r"no <Entry> gives the row action_agent=open-right, state_0=tiger-left of 'state_1' \(2 rows"),
    "negative probability": (*_edit("<ProbTable>0.5 0.5</ProbTable>", "<ProbTable>-0.5 1.5</ProbTable>"),
                             r"negative probability in <ProbTable> \(found '-0.5'\)"),
    "bad number on a later line": (_edit("<ProbTable>0.85 0.15 0.15 0.85</ProbTable>", "<ProbTable>0.85 0.15\n0.15 x</ProbTable>")[0],
                                   _line(BASE, "<ProbTable>0.85 0.15 0.15 0.85") + 1, r"not a number in <ProbTable> \(found 'x'\)"),
    "unknown Var": (*_edit("<Var>obs_sensor</Var>", "<Var>obs_sensr</Var>"), r"unknown variable in <Var> of ObsFunction"),
    "DOCTYPE": (DOCTYPE, _line(BASE, "<pomdpx "), r"DOCTYPE declarations are not allowed"),
    "discount": (*_edit("<Discount>0.95</Discount>", "<Discount>1.5</Discount>"), r"discount is not a number in \(0, 1\]"),
    "identity misuse": (_edit("<Instance>listen - -</Instance>\n<ProbTable>identity", "<Instance>listen * -</Instance>\n<ProbTable>identity")[0],
                        _line(BASE, "<ProbTable>identity"), r"'identity' needs one free \(-\) parent and the free child"),
    "Instance length": (*_edit("<Instance>listen - -</Instance>", "<Instance>listen -</Instance>", nth=1),
                        r"<Instance> has 2 tokens.*expected 3"),
    "unknown element": (*_edit("<Discount>", "<Discont>x</Discont>\n<Discount>"), r"unknown element <Discont>"),
    "fullyObs": (*_edit('fullyObs="false"', 'fullyObs="maybe"'), r"fullyObs is not a boolean"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_bad_files_raise_parse_errors_naming_file_and_line(case):
    text, line, match = CASES[case]
    with pytest.raises(ParseError, match=match) as info:
        parse_pomdpx(text, path="bad.pomdpx")
    err = info.value
    assert (err.path, err.line) == ("bad.pomdpx", line), str(err)
    assert str(err).startswith(f"bad.pomdpx:line {line}: ")


def test_a_bad_file_on_disk_is_named_by_its_path(tmp_path):
    text, line, _ = CASES["non-normalised row"]
    path = tmp_path / "tiger-bad.pomdpx"
    path.write_text(text, encoding="latin-1")
    with pytest.raises(ParseError, match=re.escape(f"{path}:line {line}: the row")):
        load_pomdpx(path)
    with pytest.raises(ParseError, match=re.escape(f"{path}:line {line}:")):
        qbrl.load(str(path))


def test_rows_within_the_renormalisation_tolerance_warn_and_are_renormalised():
    text, _ = _edit("<ProbTable>0.85 0.15 0.15 0.85</ProbTable>", "<ProbTable>0.85 0.1500001 0.15 0.85</ProbTable>")
    with pytest.warns(UserWarning, match="renormalised"):
        d = parse_pomdpx(text)
    assert d.cpt("obs_sensor")[0, 0].sum() == pytest.approx(1.0, abs=1e-15)


def test_several_funcs_of_one_reward_variable_add_up():
    """Tiger's reward as two Funcs: -1 for listening (other actions worth 0, unlisted) + the doors."""
    start, end = BASE.index("<RewardFunction>"), BASE.index("</RewardFunction>")
    entry = "<Entry><Instance>{}</Instance><ValueTable>{}</ValueTable></Entry>"
    doors = "".join(entry.format(f"open-{a} tiger-{s}", v) for a, s, v in
                    (("left", "left", -100), ("left", "right", 10), ("right", "left", 10), ("right", "right", -100)))
    funcs = ("<RewardFunction><Func><Var>reward_agent</Var><Parent>action_agent</Parent><Parameter>"
             + entry.format("listen", -1) + "</Parameter></Func>"
             "<Func><Var>reward_agent</Var><Parent>action_agent state_0</Parent><Parameter>" + doors
             + "</Parameter></Func>")
    d = parse_pomdpx(BASE[:start] + funcs + BASE[end:])
    assert d.parents("reward_agent") == ("action_agent", "state_0")
    assert d.variables["reward_agent"].values == (-100.0, -1.0, 10.0)
    np.testing.assert_array_equal(flat(d)[1], flat(load_pomdpx(TIGER))[1])


def test_observations_with_observation_parents_and_rewards_on_next_states_round_trip():
    d = qbrl.DynamicDecisionNetwork.from_dict({
        "states": {"s": ["a", "b"]}, "actions": {"act": ["x", "y"]},
        "observations": {"o1": ["p", "q"], "o2": ["u", "v", "w"]}, "rewards": {"r": [0.0, 2.0]},
        "parents": {"s'": ["s", "act"], "o1": ["s'"], "o2": ["o1", "act"], "r": ["s'"]},
        "cpts": {"s'": np.full((2, 2, 2), 0.5), "o1": [[0.3, 0.7], [0.9, 0.1]], "o2": np.full((2, 2, 3), 1 / 3),
                 "r": [[1, 0], [0, 1]]},
        "initial_belief": [0.25, 0.75], "discount": 1.0,
    })
    assert_same_network(d, parse_pomdpx(format_pomdpx(d)), atol=0)
