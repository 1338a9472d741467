"""A seeded plan's records are identical before and after the quantum path's redesign.

``tests/data/golden_plans.json`` was written by ``tests/golden_plans.py`` with the code as it was
before (commit cf7188a). Compared: the action, Q values, c_l/q_l, P̂(o | b, a), every update's
log, every estimator's queries, shots, accepted samples, Grover iterations and k histogram, and
one real belief update. Not compared: wall and simulation times, and the sampler-job and PUB counts, which count
how shots were grouped into jobs (leaner rounds change them on purpose, not what is sampled).
"""

from __future__ import annotations

import json

import pytest
from golden_plans import CASES, DATA, record

STRUCTURE = ("sampler_jobs", "circuits", "simulation_s")  # job grouping; a timing
LATER = ("effective", "evaluations", "cx", "k_accepted", "weighted_draws")  # k_accepted: issue 19; weighted_draws: 17
GOLDEN = json.loads(DATA.read_text())


def _strip(d):
    if isinstance(d, dict):  # "ess" came later: 0 for every sampler the golden file pins; so did the
        # cost units "evaluations" and "cx" and the explicit "effective" (the samples are what is pinned)
        return {k: _strip(v) for k, v in d.items() if k not in STRUCTURE and k not in LATER
                and not (k == "ess" and v == 0)}
    return d


@pytest.mark.parametrize("name", sorted(CASES))
def test_seeded_plan_records_unchanged(name):
    assert _strip(record(*CASES[name])) == _strip(GOLDEN[name])
