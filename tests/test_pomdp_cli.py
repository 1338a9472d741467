"""`qbrl track`, `qbrl inspect` and `qbrl run` accept .pomdp paths and random: specs."""

from __future__ import annotations

import json

import numpy as np
import pytest
from pomdp_helpers import DATA, shipped_files

import qbrl
import qbrl.exact as ex
from qbrl.cli import main


def _tiger95():
    return next(p for p in shipped_files() if p.name == "tiger.95.POMDP")


@pytest.mark.parametrize("problem", ["tiger95", str(DATA / "names_and_wildcards.pomdp"),
                                     "random:states=3,obs=2,max_parents=2,seed=1"])
def test_track(problem, capsys):
    problem = str(_tiger95()) if problem == "tiger95" else problem
    assert main(["track", problem, "--steps", "4", "--seed", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    ddn = qbrl.load(problem)
    b = ddn.initial_belief()
    for row in out["steps"]:
        b = ex.belief_update(ddn, b, row["action"], row["observation"])
        np.testing.assert_allclose(row["belief"], b.reshape(-1), atol=1e-6)


def test_inspect(capsys):
    assert main(["inspect", str(_tiger95()), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["problem"] == "tiger.95" and rep["action"] == "listen"
    assert abs(rep["p_evidence"] - 0.5) < 1e-12  # P(hear left | listen, uniform belief)


def test_run(capsys):
    assert main(["run", str(_tiger95()), "--agent", "exact", "--steps", "3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["problem"] == "tiger.95" and out["steps"] == 3
