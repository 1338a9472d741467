"""What a newcomer and bad input hit (issue 20, item 6): each answers with a clear error naming
the culprit, or the right result."""

from __future__ import annotations

import pytest

import qbrl
from qbrl.cli import main
from qbrl.model import DynamicDecisionNetwork
from qbrl.planning import LookaheadPlanner
from qbrl.problems.pomdp import parse_pomdp
from qbrl.quantum import make_executor
from qbrl.quantum.noise import parse_noise

HEAD = "discount: 0.9\nvalues: reward\nstates: 2\nactions: 1\nobservations: 2\n"


def _one_line_error(capsys, argv, *needles):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    for n in needles:
        assert n in err, err
    return err


def test_qbrl_alone_lists_the_commands(capsys):
    assert main([]) == 2
    err = capsys.readouterr().err
    for cmd in ("run", "compare", "problems", "inspect"):
        assert f"\n    {cmd} " in err
    assert err.rstrip().endswith("`qbrl run tiger --steps 5`)")


def test_run_help_names_every_backend(capsys):
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    for b in ("aer-mps", "ideal", "statevector"):
        assert b in out


def test_a_bare_number_is_an_error_rate_never_a_device(capsys):
    with pytest.raises(ValueError, match=r"--noise '2': a bare number is a two-qubit error rate"):
        parse_noise("2")
    assert parse_noise("2e-3").error_2q == pytest.approx(2e-3)
    _one_line_error(capsys, ["run", "tiger", "--noise", "2", "--steps", "1"], "two-qubit error rate")


def test_a_malformed_number_in_a_pomdp_file_is_named():
    text = HEAD + "T: *\n0.85 0.1x5\n0.5 0.5\nO: * uniform\n"
    with pytest.raises(qbrl.ParseError, match=r"line 7: not a number \(found '0\.1x5'\)"):
        parse_pomdp(text)
    with pytest.raises(qbrl.ParseError, match=r"not a number \(found '-\.5e'\)"):
        parse_pomdp(HEAD + "T: * identity\nO: * uniform\nR: * : * : * : * -.5e\n")


def test_a_bad_budget_names_budget_not_samples():
    tiger = qbrl.load("tiger")
    with pytest.raises(ValueError, match=r"budget must be a positive int .* or 'auto', got 'lots'"):
        LookaheadPlanner.from_names(tiger, 2, belief="quantum", budget="lots")
    with pytest.raises(ValueError, match="budget must be"):
        LookaheadPlanner.from_names(tiger, 2, belief="quantum", budget=0)
    assert LookaheadPlanner.from_names(tiger, 2, belief="quantum", budget=12, backend="ideal").budget == 12


@pytest.mark.parametrize("threads", [0, -1, 1.5, True, "2"])
def test_threads_must_be_a_positive_int_in_the_api_too(threads):
    with pytest.raises(ValueError, match="threads must be a positive int"):
        make_executor("aer", threads=threads)


def test_unknown_basis_gates_are_all_named(capsys):
    err = _one_line_error(capsys, ["inspect", "tiger", "--action", "listen", "--observation", "hear-door-1",
                                   "--basis", "foo,bar"], "'foo'", "'bar'")
    assert "target" not in err  # not Qiskit's advice about Target objects


def test_track_with_empty_actions_is_refused(capsys):
    _one_line_error(capsys, ["track", "tiger", "--actions", "", "--steps", "1"], "--actions '' names no action")


def test_joint_labels_that_collide_are_refused_not_resolved_to_the_first():
    d = DynamicDecisionNetwork.from_dict({
        "states": {"s": ["a", "b"]}, "actions": {"act": ["go"]},
        "observations": {"o1": ["a,b", "a"], "o2": ["c", "b,c"]}, "rewards": {"r": [0.0]},
        "parents": {"s'": ["s"], "o1": ["s'"], "o2": ["s'"], "r": ["s"]},
        "cpts": {"s'": [[0.9, 0.1], [0.2, 0.8]], "o1": [[1, 0], [0, 1]], "o2": [[1, 0], [0, 1]], "r": [[1], [1]]},
    })
    assert d.observation_labels[0] == d.observation_labels[3] == "a,b,c"
    with pytest.raises(ValueError, match=r"'a,b,c' is ambiguous: joint observations 0 and 3"):
        d.observation_index("a,b,c")
    assert d.observation_index(("a", "b,c")) == 3 and d.observation_index(("a,b", "c")) == 0
    assert d.observation_index("a,c") == 2
