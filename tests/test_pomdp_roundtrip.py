"""write_pomdp: loading what was written gives the same network (CPTs to 1e-12) and the same exact
belief updates; factored networks are flattened into joint indices; what a file cannot say is refused."""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pomdp_helpers import DATA, assert_same_network, assert_same_updates

import qbrl
import qbrl.exact as ex
from qbrl import DynamicDecisionNetwork
from qbrl.problems.pomdp import flatten, format_pomdp, parse_pomdp, write_pomdp
from qbrl.problems.random_ddn import random_ddn


def _reload(ddn: DynamicDecisionNetwork, tmp_path=None, **kw) -> DynamicDecisionNetwork:
    if tmp_path is None:
        return parse_pomdp(format_pomdp(ddn, **kw), name=ddn.name)
    path = tmp_path / "out.pomdp"
    write_pomdp(ddn, path, **kw)
    return qbrl.load(path)


@pytest.mark.parametrize("name", ["tiger", "gridworld"])
def test_paper_problems_round_trip(name, tmp_path):
    d = qbrl.load(name)
    again = _reload(d, tmp_path)
    assert again.name == "out"  # a loaded file is named after its file
    # one variable per role: the CPTs are the original ones, under the file's variable names
    (s,), (o,), (r,) = d.states, d.observations, d.rewards
    np.testing.assert_array_equal(again.cpt("state'"), d.cpt(d.next_states[0]))
    np.testing.assert_array_equal(again.cpt("observation"),
                                  np.broadcast_to(d.cpt(o), again.cpt("observation").shape)
                                  if d.parents(o) == ("action", d.next_states[0])
                                  else np.broadcast_to(d.cpt(o)[None], again.cpt("observation").shape))
    np.testing.assert_array_equal(again.cpt("reward"), d.cpt(r))
    assert again.variables["reward"].values == d.variables[r].values
    assert again.variables["state"].values == d.variables[s].values
    assert again.action_labels == d.action_labels and again.discount == d.discount
    assert_same_updates(d, again)
    assert_same_network(flatten(d), parse_pomdp(format_pomdp(d), name=d.name))


def test_robot_stochastic_reward_is_refused_exactly_and_written_in_expectation():
    robot = qbrl.load("robot")
    with pytest.raises(ValueError, match=r"'pull-lever-1' in state 'room-1' is stochastic.*reward='expected'"):
        format_pomdp(robot)
    again = _reload(robot, reward="expected")
    np.testing.assert_array_equal(again.cpt("state'"), robot.cpt("room'"))
    for b in (robot.initial_belief(), np.full(4, 0.25)):
        for a in range(4):
            assert abs(ex.expected_reward(again, b, a) - ex.expected_reward(robot, b, a)) < 1e-12
    assert 0.7 * 10 + 0.3 * -5 in again.variables["reward"].values  # E[r | room-1, lever 1] = 5.5
    assert_same_updates(robot, again)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10**6), n=st.integers(1, 3), k=st.integers(1, 2), m=st.integers(1, 3),
       values=st.integers(2, 3), actions=st.integers(2, 3), parents=st.sampled_from(["max", "uniform"]))
def test_random_factored_networks_round_trip(seed, n, k, m, values, actions, parents):
    d = random_ddn(n, k, m, seed, values=values, actions=actions, parents=parents, reward="deterministic",
                   concentration=0.5)
    again = _reload(d)
    assert again.n_states == d.n_states and again.n_observations == d.n_observations
    assert_same_network(flatten(d), again)
    assert_same_updates(d, again, seed=seed)


def test_reward_on_the_next_state_is_written_per_pair():
    door = DynamicDecisionNetwork.from_dict({  # docs/model.md's door: the reward depends on open'
        "name": "door",
        "states": {"open": ["no", "yes"]}, "actions": {"push": ["wait", "push"]},
        "observations": {"see": ["closed", "open"]}, "rewards": {"r": [0.0, 1.0]},
        "parents": {"open'": ["open", "push"], "see": ["open'"], "r": ["open'"]},
        "cpts": {"open'": [[[1.0, 0.0], [0.2, 0.8]], [[0.0, 1.0], [0.0, 1.0]]],
                 "see": [[0.9, 0.1], [0.2, 0.8]], "r": [[1.0, 0.0], [0.0, 1.0]]},
        "initial_belief": [1.0, 0.0], "discount": 0.9,
    })
    text = format_pomdp(door)
    assert "R: push : no : * : * 1.0\nR: push : no : no : * 0.0\n" in text  # one line per end state
    again = parse_pomdp(text, name="door")
    np.testing.assert_allclose(again.cpt("reward")[0, 1], [0.2, 0.8], rtol=0, atol=1e-12)  # P(r | no, push)
    assert_same_updates(door, again)
    assert_same_network(flatten(door), again)


def test_observation_dependent_reward_round_trips_through_the_search():
    d = qbrl.load(DATA / "observation_reward.pomdp")
    text = format_pomdp(d)
    assert re.search(r"R: listen : tiger-left : tiger-left : tiger-right -2\.0", text), text
    assert_same_network(d, parse_pomdp(text, name=d.name))


def test_cost_files_round_trip_as_rewards():
    d = qbrl.load(DATA / "names_and_wildcards.pomdp")
    text = format_pomdp(d)
    assert "values: reward" in text
    assert_same_network(d, parse_pomdp(text, name=d.name))
    for f in ("counts_and_entries", "matrices_and_signs"):
        d = qbrl.load(DATA / f"{f}.pomdp")
        assert_same_network(d, parse_pomdp(format_pomdp(d), name=d.name))


def test_observation_depending_on_the_slice_t_state_is_refused():
    spec = {
        "states": {"s": [0, 1]}, "actions": {"a": ["x", "y"]}, "observations": {"o": [0, 1]},
        "rewards": {"r": [0.0]},
        "parents": {"s'": ["s", "a"], "o": ["s", "s'"], "r": ["s"]},
        "cpts": {"s'": np.full((2, 2, 2), 0.5), "o": [[[0.9, 0.1], [0.5, 0.5]], [[0.3, 0.7], [0.5, 0.5]]],
                 "r": [[1.0], [1.0]]},
    }
    with pytest.raises(ValueError, match="observations depend on the slice-t state"):
        format_pomdp(DynamicDecisionNetwork.from_dict(spec))
    spec["cpts"]["o"] = [[[0.9, 0.1], [0.5, 0.5]], [[0.9, 0.1], [0.5, 0.5]]]  # the edge is there, unused
    d = DynamicDecisionNetwork.from_dict(spec)
    assert_same_updates(d, _reload(d))


def test_several_reward_variables_are_summed_and_labels_sanitised():
    d = DynamicDecisionNetwork.from_dict({
        "states": {"x": ["a b", "c"], "y": [0, 1]}, "actions": {"go": ["left", "right"]},
        "observations": {"o": ["0", "1"]}, "rewards": {"r1": [0.0, 1.0], "r2": [-0.5, 0.5]},
        "parents": {"x'": ["x", "go"], "y'": ["y", "x'"], "o": ["y'"], "r1": ["x", "go"], "r2": ["y"]},
        "cpts": {"x'": np.full((2, 2, 2), 0.5), "y'": [[[0.2, 0.8], [0.6, 0.4]], [[1.0, 0.0], [0.0, 1.0]]],
                 "o": [[0.7, 0.3], [0.1, 0.9]], "r1": [[[1, 0], [0, 1]], [[0, 1], [0, 1]]],
                 "r2": [[1.0, 0.0], [0.0, 1.0]]},
    })
    text = format_pomdp(d)
    assert "states: a_b_0 a_b_1 c_0 c_1" in text and "observations: o_0 o_1" in text
    assert "# states: joint of ['x', 'y']" in text
    assert all("." in tok for tok in re.findall(r"(?<![\w-])[-+]?\d[\d.e+-]*", text)), "every number has a '.'"
    again = parse_pomdp(text)
    assert again.variables["reward"].values == (-0.5, 0.5, 1.5)
    assert_same_updates(d, again)


def test_writer_refusals():
    with pytest.raises(ValueError, match="reward must be 'exact' or 'expected'"):
        format_pomdp(qbrl.load("tiger"), reward="mean")
    no_obs = DynamicDecisionNetwork.from_dict({
        "states": {"s": [0, 1]}, "actions": {"a": [0, 1]}, "rewards": {"r": [0.0]},
        "parents": {"s'": ["s"], "r": ["s"]}, "cpts": {"s'": np.eye(2), "r": [[1.0], [1.0]]},
    })
    with pytest.raises(ValueError, match="at least one action and one observation"):
        format_pomdp(no_obs)
