"""The Cassandra files shipped in qbrl/problems/data: every one loads, matches its preamble, round-trips;
tiger.95 is the textbook tiger (CPTs to 1e-12)."""

from __future__ import annotations

import re
import shutil

import numpy as np
import pytest
from pomdp_helpers import assert_same_network, assert_same_updates, shipped_files

import qbrl
import qbrl.exact as ex
from qbrl.problems.pomdp import format_pomdp, load_pomdp, parse_pomdp


def _preamble_counts(text: str) -> dict[str, int]:
    """Counts read independently of the parser: 'states: 3' or 'states: a b c' (one line each)."""
    out = {}
    for line in text.splitlines():
        m = re.match(r"\s*(states|actions|observations)\s*:(.*)", line.split("#")[0])
        if m:
            items = m.group(2).split()
            out[m.group(1)] = int(items[0]) if len(items) == 1 and items[0].isdigit() else len(items)
    return out


def test_every_shipped_file_loads_with_its_preamble_counts():
    for path in shipped_files():
        ddn = qbrl.load(path)
        counts = _preamble_counts(path.read_text())
        assert (ddn.n_states, ddn.n_actions, ddn.n_observations) == \
            (counts["states"], counts["actions"], counts["observations"]), path.name
        assert ddn.states == ("state",) and ddn.next_states == ("state'",)
        assert ddn.parents("state'") == ("state", "action")
        assert ddn.parents("observation") == ("action", "state'")
        assert ddn.parents("reward") == ("state", "action")
        assert ddn.name == path.name[: -len(".pomdp")]


def test_extension_in_any_case(tmp_path):
    src = next(p for p in shipped_files() if p.name == "tiger.95.POMDP")
    for name in ("t.pomdp", "t.POMDP", "t.Pomdp"):
        shutil.copy(src, tmp_path / name)
        assert qbrl.load(tmp_path / name).n_states == 2
        assert qbrl.load(str(tmp_path / name)).name == "t"


def test_tiger95_is_the_textbook_tiger():
    path = next(p for p in shipped_files() if p.name == "tiger.95.POMDP")
    d = load_pomdp(path)
    assert d.discount == 0.95
    assert d.variables["state"].values == ("tiger-left", "tiger-right")
    assert d.action_labels == ("listen", "open-left", "open-right")
    assert d.observation_labels == ("tiger-left", "tiger-right")
    np.testing.assert_array_equal(d.initial_belief(), [0.5, 0.5])
    t = d.cpt("state'")  # (s, a, s')
    np.testing.assert_allclose(t[:, 0], np.eye(2), rtol=0, atol=1e-12)  # listening keeps the tiger
    np.testing.assert_allclose(t[:, 1:], 0.5, rtol=0, atol=1e-12)  # opening resets uniformly
    z = d.cpt("observation")  # (a, s', o)
    np.testing.assert_allclose(z[0], [[0.85, 0.15], [0.15, 0.85]], rtol=0, atol=1e-12)
    np.testing.assert_allclose(z[1:], 0.5, rtol=0, atol=1e-12)
    assert d.variables["reward"].values == (-100.0, -1.0, 10.0)
    r = d.cpt("reward")  # (s, a, r): deterministic given (s, a)
    np.testing.assert_array_equal(r.max(axis=2), 1.0)
    er = r @ np.array(d.variables["reward"].values)
    np.testing.assert_allclose(er, [[-1, -100, 10], [-1, 10, -100]], rtol=0, atol=1e-12)
    # ANCHORS.md: after 1, 2, 3 listens hearing "left" from (0.5, 0.5)
    b = d.initial_belief()
    for want in (0.85, 0.9698, 0.9945):
        b = ex.belief_update(d, b, "listen", "tiger-left")
        assert abs(b[0] - want) < 5e-5


def test_tiger_aaai_differs_only_in_discount():
    files = {p.name: p for p in shipped_files()}
    a, b = load_pomdp(files["tiger.95.POMDP"]), load_pomdp(files["tiger.aaai.POMDP"])
    assert (a.discount, b.discount) == (0.95, 0.75)
    for n in ("state'", "observation", "reward"):
        np.testing.assert_array_equal(a.cpt(n), b.cpt(n))


def test_renormalised_rows_and_rewards_of_1d_4x3_network():
    files = {p.name: p for p in shipped_files()}
    d = load_pomdp(files["1d.POMDP"])  # rows of 0.333333 are renormalised to exactly 1
    np.testing.assert_allclose(d.cpt("state'")[3, 0], [1 / 3, 1 / 3, 1 / 3, 0], rtol=0, atol=1e-15)
    assert d.variables["reward"].values == (0.0, 1.0)  # R: * : * : goal : goal 1.0
    er = d.cpt("reward") @ np.array([0.0, 1.0])  # (s, a): reward 1 only by stepping into the goal
    np.testing.assert_allclose(er, [[0, 0], [0, 1], [1, 0], [0, 0]], rtol=0, atol=1e-12)
    g = load_pomdp(files["4x3.95.POMDP"])
    assert g.variables["reward"].values == (-1.0, -0.04, 1.0)
    assert abs(g.initial_belief().sum() - 1) < 1e-15 and g.initial_belief()[3] == 0
    n = load_pomdp(files["network.POMDP"])
    np.testing.assert_array_equal(n.initial_belief(), np.full(7, 1 / 7))  # start is commented out
    assert n.variables["reward"].values == (-40.0, -20.0, 0.0, 20.0, 40.000004, 60.0, 80.0)


@pytest.mark.parametrize("path", shipped_files(), ids=lambda p: p.name)
def test_each_file_writes_and_reloads_to_the_same_network(path, tmp_path):
    d = load_pomdp(path)
    out = tmp_path / "again.pomdp"
    qbrl.problems.write_pomdp(d, out)
    again = qbrl.load(out)
    assert_same_network(d, again)
    assert_same_updates(d, again)
    # the written form is a fixed point: writing the re-read network gives it back bit for bit (the
    # first pass may move a reward probability by one ulp: hallway's rewards on s' are re-summed)
    assert parse_pomdp(format_pomdp(again), name=d.name).cpt("reward").tobytes() == again.cpt("reward").tobytes()
    np.testing.assert_allclose(again.cpt("reward"), d.cpt("reward"), rtol=0, atol=1e-15)
