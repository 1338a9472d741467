"""Helpers of the .pomdp and random-network tests: where the shipped files are, network equality."""

from __future__ import annotations

from pathlib import Path

import numpy as np

import qbrl.exact as ex
from qbrl.model import DynamicDecisionNetwork

SHIPPED = Path(__file__).resolve().parents[1] / "qbrl" / "problems" / "data"  # the package's own files
DATA = Path(__file__).resolve().parent / "data" / "pomdp"


def shipped_files() -> list[Path]:
    """The Cassandra files shipped in ``qbrl/problems/data`` (always present in the repository)."""
    files = sorted(p for p in SHIPPED.glob("*") if p.suffix.lower() == ".pomdp")
    assert files, f"no Cassandra files in {SHIPPED}"
    return files


def assert_same_network(a: DynamicDecisionNetwork, b: DynamicDecisionNetwork, *, atol: float = 1e-12,
                        labels: bool = True) -> None:
    """Same variables, roles, parents, CPTs (to ``atol``), initial belief and discount."""
    assert [(v.name, v.role, v.prev) for v in a.variables.values()] == \
        [(v.name, v.role, v.prev) for v in b.variables.values()]
    for n, v in a.variables.items():
        w = b.variables[n]
        if v.role == "reward":
            np.testing.assert_allclose(np.asarray(w.values, float), np.asarray(v.values, float), rtol=0, atol=atol)
        elif labels:
            assert tuple(map(str, v.values)) == tuple(map(str, w.values)), n
        else:
            assert len(v.values) == len(w.values), n
        assert a.parents(n) == b.parents(n), n
        if v.role != "action" and n not in a.states:
            np.testing.assert_allclose(b.cpt(n), a.cpt(n), rtol=0, atol=atol, err_msg=f"CPT of {n!r}")
    np.testing.assert_allclose(b.initial_belief().reshape(-1), a.initial_belief().reshape(-1), rtol=0, atol=atol)
    assert a.discount == b.discount


def assert_same_updates(a: DynamicDecisionNetwork, b: DynamicDecisionNetwork, *, seed: int = 0,
                        atol: float = 1e-12) -> None:
    """Exact belief updates, observation probabilities and expected rewards agree for every (a, o),
    from the initial belief and a random one (joint indices: ``b`` may be ``a`` flattened)."""
    rng = np.random.default_rng(seed)
    for belief in (a.initial_belief().reshape(-1), rng.dirichlet(np.ones(a.n_states))):
        for act in range(a.n_actions):
            pa = ex.observation_probabilities(a, belief, act).reshape(-1)
            pb = ex.observation_probabilities(b, belief, act).reshape(-1)
            np.testing.assert_allclose(pb, pa, rtol=0, atol=atol)
            assert abs(ex.expected_reward(a, belief, act) - ex.expected_reward(b, belief, act)) <= atol * 100
            for o in np.flatnonzero(pa > 1e-6):  # updates divide by P(o): compare where it is not tiny
                np.testing.assert_allclose(ex.belief_update(b, belief, act, int(o)).reshape(-1),
                                           ex.belief_update(a, belief, act, int(o)).reshape(-1),
                                           rtol=0, atol=1e-10)
