#!/usr/bin/env python
"""Noisy execution of quantum rejection sampling: what survives per Grover power k (issue 13).

For each backend (the parameterised Aer noise model ``NoiseSpec.device_like(e2)``: depolarising
two-qubit error e2 on cx, e2/10 on sx and x, readout 5·e2; and, when qiskit-ibm-runtime is
installed and the run is not ``--quick``, the fake IBM devices Kingston and Fez), for each query
(the chain S → S' → O with P(e) = p exactly, ``evidence_chain(p)``; tiger: listen, hear-door-1 at
belief (0.02, 0.98); robot: pull-lever-1, treasure at its initial belief) and each fixed k:

- ``acceptance`` (noisy) vs ``acceptance_ideal`` = sin²((2k+1)θ),
- ``tvd``: total-variation distance of the accepted samples' empirical law from the exact
  posterior (its sampling floor at n accepted samples is about 0.4/sqrt(n) for a binary query),
- ``queries_per_sample`` = Σ(2k+1) / accepted, and ``cx_per_sample`` (executed two-qubit gates).

Then the ``noise-aware`` schedule (calibrated from the same noise model: ``qbrl.quantum.calibrate``)
on each query, rows with ``schedule`` = "noise-aware". Classical rejection on a (noiseless)
classical computer costs 1/p queries per accepted sample in expectation.

``--json`` prints ``{"rows": [...], "summary": {...}}``; the summary is taken at e2 = 2e-3 and
P(e) = 0.02: ``gain_vs_classical`` = (1/p) / the noise-aware queries per sample, its ``tvd``, and
``aware_vs_best_fixed`` = its queries per sample / those of the best fixed k whose measured
TVD ≤ 0.05. ``--png F`` draws acceptance, TVD and queries per sample vs k at P(e) = 0.02.
``--quick``: three errors, two queries, fewer shots (under a minute).

Advantage rows ("noise where the advantage lives"; ``advantage_rows`` and ``advantage_summary``
in ``--json``): the chain above has 3 qubits and 12 CX per Grover iteration; the advantage map's
ratio lives on 13–19-qubit circuits with 110–258 CX per iteration. For each problem of
``--problems "spec;spec;..."`` (default :data:`ADVANTAGE_PROBLEMS`; ``--quick``:
:data:`ADVANTAGE_QUICK`), one representative belief update: the initial belief, action 0 and the
*typical* observation, the one whose P(o | b, a) is the probability-weighted median of P(o | b, a)
(sort the observations by P(o | b, a) and take the first whose cumulative probability reaches
1/2: the observation a random step of the agent meets "in the middle"). A row (``"model":
"calibration"``, the calibration *model*, not a simulation) holds

- ``qubits``, ``cx_b``, ``cx_per_iteration`` (CX of one G in the Aer basis as executed: BG^1 − BG^0,
  as ``calibrate`` counts it; ``cx_per_iteration_max``: the largest over the problem's templates,
  which is what ``calibrate``'s conservative F_G is built from), ``p_evidence``;
- the classical costs per effective sample, exact from the dense tables: ``queries_classical`` =
  1/p (rejection), ``queries_weighted`` = E[w²]/E[w]² with w = P(o | s, s', a), s ~ b, s' ~ T
  (likelihood weighting), ``queries_proposal`` = E[w²]/E[w]² with w = P(o | s, a), s ~ b (the
  evidence-aware proposal: s' drawn from P(s' | s, o, a)); ``best_classical`` the least of them;
- per two-qubit error e2 of :data:`ADVANTAGE_GRID` under ``NoiseSpec.device_like(e2)``: the
  calibration's F_B, F_G, the ``noise-aware`` schedule's k (``NoiseAware.choose``), its predicted
  queries per accepted sample (2k+1)/a_k and its TVD bound;
- ``error_budget_2q``: the largest e2 (bisection on log e2 to 5 %) at which the quantum sampler
  beats classical rejection with TVD bound <= 0.05, and ``error_budget_2q_best`` the same against
  the best classical estimator (None with a ``why``). A noisy k = 0 never counts as beating: it is
  rejection on a noisy device, cheaper per accepted sample only because misread rejections pass.

``"model": "aer-noise"`` rows validate the model on the real transpiled circuits of problems of at
most :data:`AER_NOISE_MAX_QUBITS` qubits (``measure_k`` at k = 0, the ideal k* and the noise-aware
k under ``noisy_backend(spec=NoiseSpec.device_like(e2))``); wider ones are skipped with the reason
(``aer_noise_skipped``, with a measured time per shot). ``advantage_summary["devices"]``: the fake
IBM devices' median two-qubit errors (``FakeKingston``, ``FakeFez``, ``FakeTorino``; the ``ibm``
extra) against every row's budget, and for the small rows the CX per G once routed to the device.

Readout mitigation (``mitigation`` rows and ``mitigation_summary``; issue 19; the ``mitigation``
and ``ibm`` extras): the chain at P(e) = 0.02, k = 0..3, on FakeKingston (Heron r2) and the newest
fake devices (:data:`NEWEST_DEVICES`: the newest Heron r3 and Nighthawk in qiskit-ibm-runtime, by
the ``processor_type`` and ``online_date`` of their configurations, ``qbrl.quantum.noise.fake_devices``),
plus the ``device_like(2e-3)`` model. Per k: ``shots`` of B·G^k (``min(cap, accepted/acceptance)``),
the raw posterior of the accepted shots (``tvd_raw``), and the M3-mitigated one
(``qbrl.quantum.mitigation.mitigated_posterior``: mitigate the full measured distribution, then
post-select; ``tvd_mitigated``, calibrated with M3's own circuits on the noisy simulator;
``tvd_mitigated_model``, with the noise model's exact readout matrices; ``tvd_postselect_first``,
the wrong order, for comparison), ``tvd_no_readout_error``, the raw TVD of the same device model
with its readout errors removed (gate noise only: the best any readout mitigation can do, same
shots), and ``tvd_floor``, the expected TVD of an exact sampler with as many accepted samples. ``--mitigation`` computes only these rows (and the newest devices' entries
of ``advantage_summary["devices"]``); ``--merge FILE`` merges them into a committed JSON in place.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time

import numpy as np

import qbrl
from qbrl.compile import belief_update_template
from qbrl.exact import belief_update
from qbrl.io import save_figure
from qbrl.problems.synthetic import evidence_chain
from qbrl.quantum import (
    BeliefQuery,
    NoiseAware,
    NoiseSpec,
    acceptance_probability,
    calibrate,
    noisy_backend,
    rejection_sample,
)
from qbrl.quantum.noise import (
    NoiseCalibration,
    _device_spec,
    _gate_fidelity,
    empirical_distribution,
    fake_device,
    fake_devices,
    measure_k,
    total_variation,
)

ERRORS = (0.0, 5e-4, 1e-3, 2e-3, 4e-3, 8e-3)
CHAIN_P = (0.005, 0.01, 0.02, 0.05, 0.1, 0.2)
SUMMARY_E2, SUMMARY_P, TVD_GOAL = 2e-3, 0.02, 0.05
DEVICES = ("kingston", "fez")


def queries(quick: bool):
    """(name, ddn, belief, action, observation) of every measured belief update."""
    out = [(f"chain-p{p}", evidence_chain(p), [0.5, 0.5], 0, 1) for p in ((0.02,) if quick else CHAIN_P)]
    tiger = qbrl.load("tiger")
    out.append(("tiger", tiger, [0.02, 0.98], "listen", "hear-door-1"))
    if not quick:
        robot = qbrl.load("robot")
        out.append(("robot", robot, robot.initial_belief(), "pull-lever-1", "treasure"))
    return out


def k_range(p: float) -> list[int]:
    """0 … two past the ideal peak of sin²((2k+1)θ)."""
    return list(range(int(math.ceil(math.pi / (4 * math.asin(math.sqrt(p))))) + 2))


def cx_of(ddn, action, observation, target):
    """k -> CX count of the executed B·G^k (transpiled as it runs)."""
    tpl = belief_update_template(ddn, action, observation)
    return lambda k: tpl.resources("BG^k", k=k, target=target).cx


def measure_backend(name, backend, spec_or_device, qs, *, accepted, cap, gen, ks_for=k_range):
    rows = []
    e2 = spec_or_device.error_2q if isinstance(spec_or_device, NoiseSpec) else None
    target = getattr(backend, "qbrl_target", None)
    # a circuit routed to a fake device spans all its qubits (156); Aer simulates only the active ones,
    # which the statevector guard (it counts the circuit's width) does not see
    limit = float("inf") if target is not None else None
    for qname, ddn, belief, a, o in qs:
        cx = cx_of(ddn, a, o, target)
        p = BeliefQuery(ddn, belief, a, o, accepted=1).p_dense
        for k in ks_for(p):
            acc = max(float(acceptance_probability(k, p)), p)
            shots = int(min(cap, math.ceil(accepted / acc)))
            pt = measure_k(ddn, belief, a, o, k=k, shots=shots, backend=backend, rng=gen, memory_limit=limit)
            rows.append({
                "backend": name, "error_2q": e2, "problem": qname, "schedule": "fixed", "p": round(p, 6),
                "k": k, "shots": pt.shots, "accepted": pt.accepted, "queries": pt.queries,
                "acceptance": pt.acceptance, "acceptance_ideal": pt.acceptance_ideal,
                "tvd": None if math.isnan(pt.tvd) else pt.tvd,
                "queries_per_sample": pt.queries_per_sample if pt.accepted else None,
                "cx_per_sample": pt.shots * cx(k) / pt.accepted if pt.accepted else None,
            })
        cal = calibrate(ddn, backend if not isinstance(spec_or_device, NoiseSpec) else spec_or_device)
        sched = NoiseAware(calibration=cal, tvd_bound=TVD_GOAL)
        s, st = rejection_sample(ddn, belief, a, o, accepted=accepted, schedule=sched, backend=backend, rng=gen,
                                 memory_limit=limit)
        post = belief_update(ddn, ddn.validate_belief(belief), ddn.action_index(a), ddn.observation_index(o))
        hist = dict(st.k_histogram)
        k_main = max(hist, key=hist.get)
        rows.append({
            "backend": name, "error_2q": e2, "problem": qname, "schedule": "noise-aware", "p": round(p, 6),
            "k": k_main, "k_histogram": {str(k): v for k, v in sorted(hist.items())},
            "shots": st.shots, "accepted": st.accepted, "queries": st.queries,
            "acceptance": st.accepted / st.shots, "acceptance_ideal": float(acceptance_probability(k_main, p)),
            "tvd": total_variation(empirical_distribution(s, ddn.state_shape), post),
            "queries_per_sample": st.queries / st.accepted,
            "cx_per_sample": sum(c * cx(k) for k, c in hist.items()) / st.accepted,
            "predicted_tvd_bound": float(cal.tvd_bound(k_main, p)),
        })
    return rows


def summarize(rows) -> dict:
    sel = [r for r in rows if r["backend"] == "model" and r["error_2q"] == SUMMARY_E2
           and abs(r["p"] - SUMMARY_P) < 1e-9 and r["problem"].startswith("chain")]
    aware = next(r for r in sel if r["schedule"] == "noise-aware")
    fixed = [r for r in sel if r["schedule"] == "fixed" and r["tvd"] is not None and r["tvd"] <= TVD_GOAL]
    best = min(fixed, key=lambda r: r["queries_per_sample"]) if fixed else None
    classical = 1 / SUMMARY_P
    gain = classical / aware["queries_per_sample"]
    ratio = aware["queries_per_sample"] / best["queries_per_sample"] if best else None
    return {
        "error_2q": SUMMARY_E2, "p": SUMMARY_P, "gain_vs_classical": gain, "tvd": aware["tvd"],
        "aware_vs_best_fixed": ratio,
        "aware_k": aware["k"], "aware_queries_per_sample": aware["queries_per_sample"],
        "classical_queries_per_sample": classical,
        "best_fixed_k": best["k"] if best else None,
        "best_fixed_queries_per_sample": best["queries_per_sample"] if best else None,
        "goal": "tvd <= 0.05, gain_vs_classical >= 3, aware_vs_best_fixed <= 1.2",
        "goal_met": bool(aware["tvd"] <= TVD_GOAL and gain >= 3 and ratio is not None and ratio <= 1.2),
    }


# --- advantage rows: noise where the advantage lives ---------------------------------------------

ADVANTAGE_PROBLEMS = (
    "search:bits=6,noise=0.01,mix=1.0",  # 19 qubits
    "search:bits=6,noise=0.0,mix=0.5",  # 19
    "random:states=5,obs=6,max_parents=2,obs_noise=0.05,mix=0.5,seed=2",  # 17
    "search:bits=4,noise=0.01,mix=1.0",  # 13
)
ADVANTAGE_QUICK = ("search:bits=3,noise=0.01,mix=1.0",)  # 10 qubits
ADVANTAGE_GRID = (0.0, *(float(f"{e:.3g}") for e in np.geomspace(1e-5, 1e-2, 13)))
# the newest fake devices of qiskit-ibm-runtime 0.52 by processor_type and online_date
# (qbrl.quantum.noise.fake_devices): Heron r3 FakeAachen (ibm_aachen, online 2026-02-11; also r3:
# FakeBoston, FakePittsburgh) and Nighthawk r1 FakeBerlin (ibm_berlin, 2026-03-05; also FakeMiami and
# FakeNighthawk, whose properties "are not intended to represent typical nighthawk error values")
NEWEST_DEVICES = {"Heron r3": "aachen", "Nighthawk r1": "berlin"}
ADVANTAGE_DEVICES = ("aachen", "berlin", "kingston", "fez", "torino")  # newest first
AER_NOISE_MAX_QUBITS = 13
AER_NOISE_E2 = (5e-4, 1e-3, 2e-3)  # around the calibrated budgets (~1e-3)
AER_NOISE_E2_QUICK = (1e-3, 2e-3)
GAIN_GOAL, GAIN_GOAL_E2 = 2.0, 1e-3
BUDGET_REL, BUDGET_TOP = 0.05, 0.1


def typical_observation(p_obs) -> int:
    """The observation whose P(o | b, a) is the probability-weighted median of P(o | b, a): sorted
    by P(o | b, a) (ties in index order), the first whose cumulative probability reaches 1/2."""
    p_obs = np.asarray(p_obs, dtype=float)
    order = np.argsort(p_obs, kind="stable")
    cum = np.cumsum(p_obs[order])
    return int(order[min(int(np.searchsorted(cum, 0.5 * cum[-1])), len(order) - 1)])


def per_ess_costs(tables, belief, action: int, observation: int) -> dict:
    """Exact asymptotic queries per effective sample, E[w²]/E[w]², of the classical estimators of
    P(s' | b, a, o) from the dense tables (``qbrl.planning.tables.dense_tables``):

    - ``rejection``: w = 1[o drawn = o], E[w²] = E[w] = p: 1/p;
    - ``weighting`` (likelihood weighting): w = P(o | s, s', a), s ~ b, s' ~ T[a, s];
    - ``proposal`` (evidence-aware): w = P(o | s, a), s ~ b (s' then drawn from P(s' | s, o, a)).

    Rao-Blackwell orders them: proposal <= weighting <= rejection.
    """
    b = np.asarray(belief, dtype=float).reshape(-1)
    a, o = int(action), int(observation)
    trans, z, po = tables.T[a], tables.Z[a, :, :, o], tables.O[a, :, o]
    p = float(b @ po)
    return {"p": p, "rejection": 1.0 / p,
            "weighting": float(np.einsum("s,st,st->", b, trans, z * z)) / p**2,
            "proposal": float(b @ (po * po)) / p**2}


def quantum_point(ddn, e2: float, p: float) -> dict:
    """The noise-aware schedule's plan for P(e) = p under ``NoiseSpec.device_like(e2)``, from the
    calibration model (``calibrate``) and the schedule's own ``choose``."""
    cal = calibrate(ddn, NoiseSpec.device_like(e2))
    k = NoiseAware(calibration=cal, tvd_bound=TVD_GOAL).choose(p)
    acc = float(cal.acceptance(k, p))
    eps = float(cal.contamination(k, p))
    q = (2 * k + 1) / acc
    return {"error_2q": e2, "fidelity_b": cal.fidelity_b, "fidelity_g": cal.fidelity_g, "k": k, "acceptance": acc,
            "queries_per_sample": q, "contamination": eps, "queries_per_clean_sample": q / max(1 - eps, 1e-300),
            "tvd_bound": float(cal.tvd_bound(k, p))}


def beats(pt: dict, cost: float) -> bool:
    """The quantum plan beats a classical cost: amplified (k >= 1; a noisy k = 0 is rejection on a
    noisy device), TVD bound <= 0.05 and fewer queries per accepted sample."""
    return pt["k"] >= 1 and pt["tvd_bound"] <= TVD_GOAL and pt["queries_per_sample"] < cost


def error_budget(point, cost: float, pts: list[dict]) -> tuple[float | None, float | None, bool]:
    """``(lo, hi, monotone)``: ``lo`` the largest e2 found at which ``point(e2)`` beats ``cost``
    (None: not even at e2 = 0), ``hi`` the e2 just above it that does not (``hi/lo <= 1.05``; None:
    still beats at :data:`BUDGET_TOP`); ``monotone``: the grid's verdicts are a run of wins then
    a run of losses."""
    ok = [beats(pt, cost) for pt in pts]
    grid = [pt["error_2q"] for pt in pts]
    monotone = all(ok[i] or not ok[i + 1] for i in range(len(ok) - 1))
    if not ok[0]:
        return None, None, monotone
    fail = next((i for i, v in enumerate(ok) if not v), None)
    if fail is None:
        lo, hi = grid[-1], None
        while lo < BUDGET_TOP:
            e = min(2 * lo, BUDGET_TOP)
            if not beats(point(e), cost):
                hi = e
                break
            lo = e
        if hi is None:
            return lo, None, monotone
    else:
        lo, hi = grid[fail - 1], grid[fail]
    if lo == 0:
        lo = hi * 1e-3
        if not beats(point(lo), cost):
            return 0.0, lo, monotone
    while hi / lo > 1 + BUDGET_REL:
        mid = math.sqrt(lo * hi)
        if beats(point(mid), cost):
            lo = mid
        else:
            hi = mid
    return lo, hi, monotone


def _limit(pt: dict, cost: float, name: str) -> str:
    """Why the plan at ``pt`` does not beat ``cost`` (in numbers)."""
    head = (f"at e2 = {pt['error_2q']:.3g}: F_G = {pt['fidelity_g']:.3f} per iteration, F_B = {pt['fidelity_b']:.3f}; "
            f"the noise-aware schedule picks k = {pt['k']} ({pt['queries_per_sample']:.3g} queries per sample, "
            f"TVD bound {pt['tvd_bound']:.3f})")
    if pt["k"] == 0:
        return head + ": no amplification left (k = 0 is rejection on a noisy device)"
    if pt["tvd_bound"] > TVD_GOAL:
        return head + f": TVD bound above {TVD_GOAL}"
    return head + f" against {name}'s {cost:.3g}"


def advantage_row(spec: str, *, action: int = 0) -> dict:
    """The calibration-model row of one problem (see the module docstring)."""
    t0 = time.perf_counter()
    from qbrl.planning.tables import dense_tables

    ddn = qbrl.load(spec)
    tables = dense_tables(ddn)
    if tables is None:
        raise ValueError(f"{spec}: no dense tables (too large for the exact per-ESS costs)")
    belief = ddn.initial_belief()
    p_obs = np.asarray(belief, dtype=float).reshape(-1) @ tables.O[action]
    o = typical_observation(p_obs)
    costs = per_ess_costs(tables, belief, action, o)
    p = costs["p"]
    p_engine = BeliefQuery(ddn, belief, action, o, accepted=1).p_dense
    if abs(p - p_engine) > 1e-9 * max(1.0, p):
        raise AssertionError(f"{spec}: dense-table P(o|b,a) {p} != the engine's {p_engine}")
    tpl = belief_update_template(ddn, action, o)
    r0, r1 = tpl.resources("BG^k", k=0), tpl.resources("BG^k", k=1)
    cx_g_max = 0
    for a in range(len(ddn.action_labels)):
        for oo in range(len(ddn.observation_labels)):
            t = belief_update_template(ddn, a, oo)
            cx_g_max = max(cx_g_max, t.resources("BG^k", k=1).cx - t.resources("BG^k", k=0).cx)
    classical = {"rejection": costs["rejection"], "weighting": costs["weighting"], "proposal": costs["proposal"]}
    best_name = min(classical, key=classical.get)
    best = classical[best_name]

    def point(e2):
        return quantum_point(ddn, e2, p)

    pts = [point(e) for e in ADVANTAGE_GRID]
    for pt in pts:
        pt["gain_vs_rejection"] = costs["rejection"] / pt["queries_per_sample"]
        pt["gain_vs_best"] = best / pt["queries_per_sample"]
        pt["beats_rejection"] = beats(pt, costs["rejection"])
        pt["beats_best"] = beats(pt, best)
    lo, hi, mono = error_budget(point, costs["rejection"], pts)
    lo_b, hi_b, mono_b = error_budget(point, best, pts)
    lo_2, hi_2, _ = error_budget(point, costs["rejection"] / GAIN_GOAL, pts)
    k_ideal = pts[0]["k"]
    row = {
        "model": "calibration", "problem": spec, "action": ddn.action_labels[action],
        "observation": ddn.observation_labels[o], "observation_rule": "probability-weighted median of P(o|b,a)",
        "belief": "initial", "p_evidence": p, "qubits": int(tpl.amplified(0).num_qubits),
        "cx_b": int(r0.cx), "cx_per_iteration": int(r1.cx - r0.cx), "cx_per_iteration_max": int(cx_g_max),
        "queries_classical": costs["rejection"], "queries_weighted": costs["weighting"],
        "queries_proposal": costs["proposal"], "best_classical": {"name": best_name, "queries": best},
        "k_ideal": k_ideal, "queries_ideal": pts[0]["queries_per_sample"],
        "grid": pts,
        "error_budget_2q": lo, "error_budget_2q_above": hi, "grid_monotone": mono,
        "error_budget_2q_best": lo_b, "error_budget_2q_best_above": hi_b, "grid_monotone_best": mono_b,
        "error_budget_2q_2x": lo_2, "error_budget_2q_2x_above": hi_2,
    }
    if lo is None:
        row["why"] = _limit(pts[0], costs["rejection"], "rejection")
    elif hi is not None:
        row["limit"] = _limit(point(hi), costs["rejection"], "rejection")
    if lo_b is None:
        q0 = pts[0]["queries_per_sample"]
        row["why_best"] = (f"{best_name} needs {best:.3g} {'query' if best < 1.5 else 'queries'} per effective sample; "
                           f"quantum needs >= 1 "
                           f"({q0:.3g} at e2 = 0, k = {k_ideal})")
    elif hi_b is not None:
        row["limit_best"] = _limit(point(hi_b), best, best_name)
    row["wall_s"] = time.perf_counter() - t0
    return row


def _tvd_floor(post: np.ndarray, n: int) -> float:
    """Expected TVD of an n-sample empirical law from ``post`` (normal approximation)."""
    q = np.asarray(post, dtype=float).reshape(-1)
    return float(0.5 * np.sum(np.sqrt(2 * q * (1 - q) / (math.pi * max(n, 1))))) if n else math.nan


def template_calibration(tpl, ddn, spec: NoiseSpec, target=None) -> NoiseCalibration:
    """The calibration of one template alone (``calibrate`` takes the worst over all templates)."""
    r0 = tpl.resources("BG^k", k=0, target=target).ops
    r1 = tpl.resources("BG^k", k=1, target=target).ops
    g_ops = {n: max(0, r1.get(n, 0) - r0.get(n, 0)) for n in set(r0) | set(r1)}
    return NoiseCalibration(fidelity_b=max(_gate_fidelity(r0, spec), 1e-12),
                            fidelity_g=max(_gate_fidelity(g_ops, spec), 1e-12), readout=spec.readout,
                            evidence_bits=max(1, len(tpl.evidence_qubits)),
                            query_bits=max(1, len(tpl.layout.qubits_of(ddn.next_states))), label="template")


def aer_noise_rows(row: dict, errors, *, shots_k0: int, shots_k: int, gen) -> list[dict]:
    """Aer NoiseModel runs on the real transpiled circuits of ``row``'s query, beside the model."""
    ddn = qbrl.load(row["problem"])
    a, o = row["action"], row["observation"]
    belief = ddn.initial_belief()
    p = row["p_evidence"]
    tpl = belief_update_template(ddn, a, o)
    post = belief_update(ddn, ddn.validate_belief(belief), ddn.action_index(a), ddn.observation_index(o))
    out = []
    for e2 in errors:
        spec = NoiseSpec.device_like(e2)
        be = noisy_backend(spec=spec)
        cal, cal_t = calibrate(ddn, spec), template_calibration(tpl, ddn, spec)
        k_aware = NoiseAware(calibration=cal, tvd_bound=TVD_GOAL).choose(p)
        for k in sorted({0, row["k_ideal"], k_aware}):
            t0 = time.perf_counter()
            pt = measure_k(ddn, belief, a, o, k=k, shots=shots_k0 if k == 0 else shots_k, backend=be, rng=gen)
            out.append({
                "model": "aer-noise", "problem": row["problem"], "qubits": row["qubits"], "error_2q": e2, "k": k,
                "k_role": ",".join(n for n, kk in (("rejection", 0), ("ideal", row["k_ideal"]), ("noise-aware", k_aware))
                                   if kk == k),
                "shots": pt.shots, "accepted": pt.accepted, "p": p, "acceptance_ideal": pt.acceptance_ideal,
                "acceptance": pt.acceptance, "acceptance_model": float(cal.acceptance(k, p)),
                "acceptance_model_template": float(cal_t.acceptance(k, p)),
                "tvd": None if math.isnan(pt.tvd) else pt.tvd, "tvd_floor": _tvd_floor(post, pt.accepted),
                "tvd_bound_model": float(cal.tvd_bound(k, p)),
                "tvd_bound_model_template": float(cal_t.tvd_bound(k, p)),
                "queries_per_sample": pt.queries_per_sample if pt.accepted else None,
                "queries_per_sample_model": (2 * k + 1) / float(cal.acceptance(k, p)),
                "queries_per_sample_model_template": (2 * k + 1) / float(cal_t.acceptance(k, p)),
                "queries_classical": row["queries_classical"], "wall_s": time.perf_counter() - t0,
            })
    return out


def aer_noise_probe(row: dict, *, shots: int = 4, e2: float = SUMMARY_E2, gen=None) -> str:
    """Why a wide row's noisy Aer run is skipped: the measured time per shot of B·G^1, scaled."""
    ddn = qbrl.load(row["problem"])
    be = noisy_backend(spec=NoiseSpec.device_like(e2))
    args = (ddn, ddn.initial_belief(), row["action"], row["observation"])
    measure_k(*args, k=1, shots=1, backend=be, rng=gen)  # compile and transpile once, untimed
    t0 = time.perf_counter()
    measure_k(*args, k=1, shots=shots, backend=be, rng=gen)
    per_shot = (time.perf_counter() - t0) / shots
    k = max(1, row["k_ideal"])
    cx0, cx1 = row["cx_b"], row["cx_b"] + row["cx_per_iteration"]
    cxk = row["cx_b"] + k * row["cx_per_iteration"]
    hours = per_shot / cx1 * (cx0 + cxk) * 2000 * len(AER_NOISE_E2) / 3600  # time ~ CX per shot
    return (f"{row['qubits']} qubits: noisy Aer took {per_shot:.2f} s per shot of B·G^1 ({cx1} CX) here "
            f"({shots} shots, e2 = {e2:g}); 2,000 shots at k = 0 and at k* = {k} ({cxk} CX) for "
            f"{len(AER_NOISE_E2)} errors would take about {hours:.1f} h, beyond this bench's ~15 minutes")


def _processor(fake) -> str | None:
    """"Heron r3" from a fake device's configuration ``processor_type``."""
    pt = getattr(fake.configuration(), "processor_type", None) or {}
    return f"{pt['family']} r{pt['revision']}" if pt.get("family") else None


def device_entries(rows: list[dict], *, route_max_qubits: int = AER_NOISE_MAX_QUBITS,
                   route_limit_s: float = 120.0, devices=None) -> tuple[list[dict], str | None]:
    """The fake IBM devices' median errors against every row's budget (and the routed CX per G for
    rows of at most ``route_max_qubits`` qubits); ``(entries, skipped_reason)``."""
    try:
        import qiskit_ibm_runtime  # noqa: F401
    except ImportError as exc:
        return [], f"qiskit-ibm-runtime not installed ({exc}); pip install 'qbrl[ibm]'"
    entries = []
    spent = 0.0
    for name in (ADVANTAGE_DEVICES if devices is None else devices):
        fake = fake_device(name)
        ds = _device_spec(fake)
        e = {"name": type(fake).__name__, "device": fake.name, "num_qubits": int(fake.num_qubits),
             "processor": _processor(fake),
             "median_2q_error": ds.error_2q, "median_1q_error": ds.error_1q, "median_readout_error": ds.readout,
             "within_budget": {r["problem"]: bool(r["error_budget_2q"] is not None and ds.error_2q <= r["error_budget_2q"])
                               for r in rows},
             "within_budget_best": {r["problem"]: (None if r["error_budget_2q_best"] is None
                                                   else bool(ds.error_2q <= r["error_budget_2q_best"])) for r in rows},
             "routed": {}}
        for r in rows:
            if r["qubits"] > route_max_qubits:
                continue
            if spent > route_limit_s:
                e["routed"][r["problem"]] = {"skipped": f"routing budget of {route_limit_s:.0f} s spent"}
                continue
            t0 = time.perf_counter()
            ddn = qbrl.load(r["problem"])
            tpl = belief_update_template(ddn, r["action"], r["observation"])
            c0 = tpl.resources("BG^k", k=0, target=fake).cx
            c1 = tpl.resources("BG^k", k=1, target=fake).cx
            cal = template_calibration(tpl, ddn, ds, target=fake)
            p = r["p_evidence"]
            k = NoiseAware(calibration=cal, tvd_bound=TVD_GOAL).choose(p)
            q = (2 * k + 1) / float(cal.acceptance(k, p))
            dt = time.perf_counter() - t0
            spent += dt
            e["routed"][r["problem"]] = {
                "cx_b": int(c0), "cx_per_iteration": int(c1 - c0), "cx_per_iteration_unrouted": r["cx_per_iteration"],
                "fidelity_g": cal.fidelity_g, "fidelity_b": cal.fidelity_b,
                "noise_aware_k": k, "queries_per_sample": q, "tvd_bound": float(cal.tvd_bound(k, p)),
                "gain_vs_rejection": r["queries_classical"] / q, "transpile_s": dt,
                "beats_rejection": beats({"k": k, "tvd_bound": float(cal.tvd_bound(k, p)), "queries_per_sample": q},
                                         r["queries_classical"]),
                "model": "template calibration on the routed circuit with the device's median errors",
            }
        entries.append(e)
    return entries, None


def advantage_summary(rows: list[dict], devices: list[dict], devices_skipped: str | None,
                      aer_skipped: dict) -> dict:
    """Per problem: the error budgets, and whether a >= 2x gain over rejection survives e2 >= 1e-3
    at TVD bound <= 0.05 (if not, why, in numbers)."""
    probs = {}
    for r in rows:
        good = [pt for pt in r["grid"] if pt["error_2q"] >= GAIN_GOAL_E2 * (1 - 1e-9) and pt["k"] >= 1
                and pt["tvd_bound"] <= TVD_GOAL]
        gains = [pt["gain_vs_rejection"] for pt in good]
        keeps = bool(gains and max(gains) >= GAIN_GOAL)
        at = min((pt for pt in r["grid"] if pt["error_2q"] >= GAIN_GOAL_E2 * (1 - 1e-9)),
                 key=lambda pt: pt["error_2q"])
        ideal = r["grid"][0]
        s = {
            "qubits": r["qubits"], "cx_per_iteration": r["cx_per_iteration"], "p_evidence": r["p_evidence"],
            "queries_classical": r["queries_classical"], "best_classical": r["best_classical"],
            "k_ideal": r["k_ideal"], "gain_ideal": ideal["gain_vs_rejection"],
            "error_budget_2q": r["error_budget_2q"], "error_budget_2q_best": r["error_budget_2q_best"],
            "error_budget_2q_2x": r["error_budget_2q_2x"],
            "keeps_2x_at_1e-3": keeps, "max_gain_at_or_above_1e-3": max(gains) if gains else None,
            "at_1e-3": {key: at[key] for key in ("error_2q", "fidelity_b", "fidelity_g", "k", "queries_per_sample",
                                                   "gain_vs_rejection", "tvd_bound")},
        }
        if not keeps:
            fk = at["fidelity_b"] * at["fidelity_g"] ** r["k_ideal"]
            s["why"] = (f"at e2 = 1e-3 one G ({r['cx_per_iteration_max']} CX) keeps F_G = {at['fidelity_g']:.3f}, "
                        f"so the ideal k* = {r['k_ideal']} would leave F = F_B·F_G^k* = {fk:.3f}; the noise-aware "
                        f"schedule picks k = {at['k']}: {at['queries_per_sample']:.3g} queries per sample "
                        f"({at['gain_vs_rejection']:.2f}x rejection's {r['queries_classical']:.3g}), "
                        f"TVD bound {at['tvd_bound']:.3f}")
        if r.get("why_best"):
            s["why_best"] = r["why_best"]
        if r["problem"] in aer_skipped:
            s["aer_noise_skipped"] = aer_skipped[r["problem"]]
        probs[r["problem"]] = s
    any2 = any(s["keeps_2x_at_1e-3"] for s in probs.values())
    out = {"tvd_goal": TVD_GOAL, "gain_goal": GAIN_GOAL, "gain_goal_error_2q": GAIN_GOAL_E2,
           "problems": probs, "any_keeps_2x_at_1e-3": any2, "devices": devices}
    if devices_skipped:
        out["devices_skipped"] = devices_skipped
    if not any2:
        out["why"] = "; ".join(f"{k}: {v['why']}" for k, v in probs.items() if "why" in v)
    return out


def run_advantage(problems, *, quick: bool, gen) -> tuple[list[dict], dict]:
    """``(advantage_rows, advantage_summary)``."""
    t0 = time.perf_counter()
    cal_rows = [advantage_row(spec) for spec in problems]
    t_model = time.perf_counter() - t0
    aer_rows, aer_skipped = [], {}
    t1 = time.perf_counter()
    probed = None
    for r in cal_rows:
        if r["qubits"] <= AER_NOISE_MAX_QUBITS:
            aer_rows += aer_noise_rows(r, AER_NOISE_E2_QUICK if quick else AER_NOISE_E2,
                                       shots_k0=3000 if quick else 8000, shots_k=600 if quick else 1500, gen=gen)
        elif quick:
            aer_skipped[r["problem"]] = f"{r['qubits']} qubits > {AER_NOISE_MAX_QUBITS} (not probed in --quick)"
        else:
            if probed is None:
                probed = aer_noise_probe(r, gen=gen)
                aer_skipped[r["problem"]] = probed
            else:
                aer_skipped[r["problem"]] = (f"{r['qubits']} qubits > {AER_NOISE_MAX_QUBITS}: as slow as the probe "
                                             f"above ({probed.split(':', 1)[1].strip()})")
    for r in cal_rows:
        if r["problem"] in aer_skipped:
            r["aer_noise_skipped"] = aer_skipped[r["problem"]]
    t_aer = time.perf_counter() - t1
    t2 = time.perf_counter()
    devices, dev_skipped = device_entries(cal_rows)
    summary = advantage_summary(cal_rows, devices, dev_skipped, aer_skipped)
    for name, s in summary["problems"].items():  # the same question, measured on Aer (noisy TVD: see tvd_floor)
        mine = [r for r in aer_rows if r["problem"] == name]
        if not mine:
            continue
        ok = [r for r in mine if r["error_2q"] >= GAIN_GOAL_E2 * (1 - 1e-9) and r["k"] >= 1 and r["tvd"] is not None
              and r["tvd"] <= TVD_GOAL and r["queries_per_sample"]]
        best = max(ok, key=lambda r: r["queries_classical"] / r["queries_per_sample"]) if ok else None
        s["aer_noise"] = {
            "keeps_2x_at_1e-3": bool(best and best["queries_classical"] / best["queries_per_sample"] >= GAIN_GOAL),
            "best_at_or_above_1e-3": None if best is None else {
                "error_2q": best["error_2q"], "k": best["k"], "tvd": best["tvd"], "tvd_floor": best["tvd_floor"],
                "gain_vs_rejection": best["queries_classical"] / best["queries_per_sample"]},
            "note": "measured TVD includes sampling error (tvd_floor); the calibration's bound is conservative here",
        }
    summary["wall_s"] = {"model": t_model, "aer_noise": t_aer, "devices": time.perf_counter() - t2,
                         "total": time.perf_counter() - t0}
    return cal_rows + aer_rows, summary


# --- readout mitigation (issue 19) ------------------------------------------------------------

MITIGATION_DEVICES = ("kingston", *NEWEST_DEVICES.values())
MITIGATION_KS = (0, 1, 2, 3)
MITIGATION_ACCEPTED, MITIGATION_CAP, MITIGATION_CAL_SHOTS = 8000, 1 << 17, 100_000
MITIGATION_MODEL_E2 = (SUMMARY_E2,)


def mitigation_rows(devices=MITIGATION_DEVICES, *, seed: int, accepted: int = MITIGATION_ACCEPTED,
                    cap: int = MITIGATION_CAP, ks=MITIGATION_KS, model_e2=MITIGATION_MODEL_E2) -> list[dict]:
    """Raw vs M3-mitigated posterior TVD on the chain at P(e) = 0.02 (see the module docstring)."""
    from qbrl.quantum.mitigation import (
        measured_physical_qubits,
        mitigated_posterior,
        readout_mitigator,
        run_counts,
    )

    gen = np.random.default_rng(seed)
    ddn = evidence_chain(SUMMARY_P)
    belief, a, o = [0.5, 0.5], 0, 1
    tpl = belief_update_template(ddn, a, o)
    post = belief_update(ddn, ddn.validate_belief(belief), a, o)
    p = BeliefQuery(ddn, belief, a, o, accepted=1).p_dense
    backends = [(f"model e2={e2:g}", noisy_backend(spec=NoiseSpec.device_like(e2)), NoiseSpec.device_like(e2), None)
                for e2 in model_e2]
    for dev in devices:
        be = noisy_backend(device=dev)
        backends.append((type(be.noise).__name__, be, _device_spec(be.noise), _processor(be.noise)))
    rows = []
    for name, be, spec, proc in backends:
        t0 = time.perf_counter()
        clean = _without_readout_error(be)
        target = be.qbrl_target
        circs = {k: tpl.amplified(k, target=target) for k in ks}
        measured = {k: measured_physical_qubits(c) for k, c in circs.items()}
        qubits = sorted({q for m in measured.values() for q in m})
        t_cal = time.perf_counter()
        mit = readout_mitigator(be, qubits, calibration="shots", shots=MITIGATION_CAL_SHOTS, rng=gen)
        mit_model = readout_mitigator(be, qubits, calibration="model")
        t_cal = time.perf_counter() - t_cal
        for k in ks:
            t1 = time.perf_counter()
            acc = max(float(acceptance_probability(k, p)), p)
            shots = int(min(cap, math.ceil(accepted / acc)))
            counts, circ = run_counts(tpl, k, belief, shots=shots, backend=be, rng=gen)
            m = mitigated_posterior(tpl, counts, circuit=circ, mitigator=mit)
            mm = mitigated_posterior(tpl, counts, circuit=circ, mitigator=mit_model)
            mp = mitigated_posterior(tpl, counts, circuit=circ, mitigator=mit, order="accepted")
            counts_clean, _ = run_counts(tpl, k, belief, shots=shots, backend=clean, target=target, rng=gen)
            no_ro = mitigated_posterior(tpl, counts_clean, circuit=circ, mitigator=mit_model)
            ops = circ.count_ops()
            rows.append({
                "device": name, "processor": proc, "backend": be.qbrl_label, "problem": f"chain-p{SUMMARY_P}",
                "p": round(p, 6), "k": k, "median_2q_error": spec.error_2q, "median_readout_error": spec.readout,
                "measured_qubits": list(m.qubits), "two_qubit_gates": int(sum(ops.get(g, 0) for g in ("cx", "cz", "ecr"))),
                "shots": m.shots, "accepted": m.accepted, "seed": seed,
                "acceptance_raw": m.acceptance_raw, "acceptance_mitigated": m.acceptance_mitigated,
                "acceptance_ideal": float(acceptance_probability(k, p)),
                "tvd_raw": total_variation(m.raw, post), "tvd_mitigated": total_variation(m.posterior, post),
                "tvd_mitigated_model": total_variation(mm.posterior, post),
                "tvd_postselect_first": total_variation(mp.posterior, post),
                "tvd_no_readout_error": total_variation(no_ro.raw, post), "accepted_no_readout_error": no_ro.accepted,
                "tvd_floor": _tvd_floor(post, m.accepted), "negative_mass": m.negative_mass,
                "mitigation_overhead": m.mitigation_overhead, "calibration": "M3 independent, "
                f"{MITIGATION_CAL_SHOTS} shots per state on the noisy simulator", "calibration_s": t_cal,
                "wall_s": time.perf_counter() - t1,
            })
        rows[-1]["device_wall_s"] = time.perf_counter() - t0
    return rows


def _without_readout_error(be):
    """The same noisy sampler without its readout errors (gate noise only): what perfect readout
    mitigation could reach at best."""
    from qiskit_aer import AerSimulator
    from qiskit_aer.noise import NoiseModel
    from qiskit_aer.primitives import SamplerV2 as AerSamplerV2

    if isinstance(be.noise, NoiseSpec):
        spec = be.noise
        return noisy_backend(spec=NoiseSpec(spec.error_2q, spec.error_1q, 0.0))
    sim = AerSimulator.from_backend(be.noise, noise_model=NoiseModel.from_backend(be.noise, readout_error=False))
    return AerSamplerV2.from_backend(sim)


def mitigation_summary(rows: list[dict]) -> dict:
    """Per device: raw and mitigated TVD per k, their ratio, and the goal (halved at every k on
    FakeKingston)."""
    out = {}
    for dev in dict.fromkeys(r["device"] for r in rows):
        mine = sorted((r for r in rows if r["device"] == dev), key=lambda r: r["k"])
        ratio = [r["tvd_raw"] / r["tvd_mitigated"] if r["tvd_mitigated"] > 0 else math.inf for r in mine]
        out[dev] = {"processor": mine[0]["processor"], "median_2q_error": mine[0]["median_2q_error"],
                    "median_readout_error": mine[0]["median_readout_error"],
                    "k": [r["k"] for r in mine], "tvd_raw": [r["tvd_raw"] for r in mine],
                    "tvd_mitigated": [r["tvd_mitigated"] for r in mine], "raw_over_mitigated": ratio,
                    "tvd_no_readout_error": [r["tvd_no_readout_error"] for r in mine],
                    "halved_at": [r["k"] for r, q in zip(mine, ratio) if q >= 2],
                    "halved_at_every_k": bool(all(q >= 2 for q in ratio))}
    king = out.get("FakeKingston")
    return {"devices": out, "goal": "tvd_mitigated <= tvd_raw / 2 at every k = 0..3 on FakeKingston",
            "goal_met": None if king is None else king["halved_at_every_k"]}


def run_mitigation(*, seed: int) -> tuple[list[dict], dict, str | None]:
    """``(mitigation rows, mitigation summary, skipped reason)``."""
    try:
        import mthree  # noqa: F401
        import qiskit_ibm_runtime  # noqa: F401
    except ImportError as exc:
        return [], {}, f"{exc}; pip install 'qbrl[mitigation,ibm]'"
    t0 = time.perf_counter()
    rows = mitigation_rows(seed=seed)
    summary = mitigation_summary(rows)
    summary["wall_s"] = time.perf_counter() - t0
    summary["devices_lookup"] = {label: [d["name"] for d in fake_devices(*label.split(" r"))]
                                 for label in NEWEST_DEVICES}
    return rows, summary, None


def mitigation_config(seed: int, wall_s) -> dict:
    import importlib.metadata as md

    def version(name):
        try:
            return md.version(name)
        except md.PackageNotFoundError:
            return None

    return {"seed": seed, "problem": f"chain-p{SUMMARY_P}", "ks": list(MITIGATION_KS),
            "accepted_per_point": MITIGATION_ACCEPTED, "shot_cap": MITIGATION_CAP,
            "calibration_shots": MITIGATION_CAL_SHOTS, "devices": list(MITIGATION_DEVICES),
            "newest_devices": NEWEST_DEVICES, "model_error_2q": list(MITIGATION_MODEL_E2),
            "mthree": version("mthree"), "qiskit_ibm_runtime": version("qiskit-ibm-runtime"),
            "qiskit_aer": version("qiskit-aer"), "python": sys.version.split()[0], "wall_s": wall_s}


def merge_mitigation(path: str, rows: list[dict], summary: dict, config: dict) -> dict:
    """Merge the mitigation rows into the JSON at ``path`` (in place), and add the newest devices'
    entries to its ``advantage_summary["devices"]``, computed from its own calibration rows (the
    model, not a simulation: seconds). Returns the merged object."""
    with open(path) as fh:
        data = json.load(fh)
    data["mitigation"], data["mitigation_summary"] = rows, summary
    adv = [r for r in data.get("advantage_rows", []) if r.get("model") == "calibration"]
    if adv and data.get("advantage_summary"):
        new, _ = device_entries(adv, devices=tuple(NEWEST_DEVICES.values()))
        names = {d["name"] for d in new}
        old = [d for d in data["advantage_summary"].get("devices", []) if d["name"] not in names]
        procs = {d["name"]: f"{d['family']} r{d['revision']}" for d in fake_devices() if d["family"]}
        for d in old:  # entries of an earlier run: add their processor type (from the configuration)
            d.setdefault("processor", procs.get(d["name"]))
        data["advantage_summary"]["devices"] = new + old
    data.setdefault("config", {})["mitigation"] = config
    with open(path, "w") as fh:
        json.dump(data, fh, indent=1)
        fh.write("\n")
    return data


def draw(rows, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    sel = [r for r in rows if r["problem"] == f"chain-p{SUMMARY_P}" and r["schedule"] == "fixed"]
    labels = sorted({(r["backend"], r["error_2q"] if r["error_2q"] is not None else -1) for r in sel},
                    key=lambda t: (t[0] != "model", t[1]))
    cmap = plt.get_cmap("viridis")
    for i, (be, e2) in enumerate(labels):
        rs = sorted((r for r in sel if r["backend"] == be and (r["error_2q"] if r["error_2q"] is not None else -1) == e2),
                    key=lambda r: r["k"])
        ks = [r["k"] for r in rs]
        lab = f"e2={e2:g}" if be == "model" else be
        style = dict(color=cmap(i / max(1, len(labels) - 1)), marker="o", ms=3,
                     ls="-" if be == "model" else "--", label=lab)
        axes[0].plot(ks, [r["acceptance"] for r in rs], **style)
        axes[1].plot(ks, [r["tvd"] for r in rs], **style)
        axes[2].plot(ks, [r["queries_per_sample"] for r in rs], **style)
    ks = np.arange(0, max(r["k"] for r in sel) + 1)
    axes[0].plot(ks, acceptance_probability(ks, SUMMARY_P), "k:", label="ideal sin²((2k+1)θ)")
    axes[1].axhline(TVD_GOAL, color="grey", ls=":", label="TVD 0.05")
    axes[2].axhline(1 / SUMMARY_P, color="red", ls=":", label="classical 1/p")
    aw = [r for r in rows if r["schedule"] == "noise-aware" and r["problem"] == f"chain-p{SUMMARY_P}"
          and r["backend"] == "model"]
    axes[2].scatter([r["k"] for r in aw], [r["queries_per_sample"] for r in aw], marker="*", s=120,
                    color="black", zorder=5, label="noise-aware")
    axes[0].set(xlabel="Grover power k", ylabel="acceptance", title=f"acceptance, P(e) = {SUMMARY_P}")
    axes[1].set(xlabel="Grover power k", ylabel="TVD from exact posterior", title="posterior error of accepted samples")
    axes[2].set(xlabel="Grover power k", ylabel="queries per accepted sample", yscale="log",
                title="cost per accepted sample")
    for ax in axes:
        ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="reduced run (under a minute)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--png", default=None, help="write the three panels to this PNG (plot extra)")
    ap.add_argument("--accepted", type=int, default=None, help="accepted samples wanted per point")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--problems", default=None,
                    help='advantage rows\' problems, "spec;spec;..." (default: the 13-19-qubit advantage-map '
                         'problems; --quick: search:bits=3,noise=0.01,mix=1.0); "" skips them')
    ap.add_argument("--mitigation", action="store_true",
                    help="compute only the readout-mitigation rows (about 5 minutes); with --merge FILE, merge them "
                         "into that JSON in place")
    ap.add_argument("--merge", default=None, help="with --mitigation: the committed JSON to merge the rows into")
    args = ap.parse_args(argv)
    if args.merge and not args.mitigation:
        ap.error("--merge needs --mitigation")
    t0 = time.perf_counter()
    if args.mitigation:
        m_rows, m_summary, skipped = run_mitigation(seed=args.seed)
        if skipped:
            print(f"mitigation skipped: {skipped}", file=sys.stderr)
            return 1
        config = mitigation_config(args.seed, time.perf_counter() - t0)
        if args.merge:
            merge_mitigation(args.merge, m_rows, m_summary, config)
        out = {"mitigation": m_rows, "mitigation_summary": m_summary, "config": {"mitigation": config}}
        print(json.dumps(out if args.json else {"mitigation_summary": m_summary}, indent=1))
        return 0
    gen = np.random.default_rng(args.seed)
    accepted = args.accepted or (1500 if args.quick else 20_000)
    cap = 1 << (15 if args.quick else 19)
    errors = (0.0, SUMMARY_E2, 8e-3) if args.quick else ERRORS
    qs = queries(args.quick)
    rows = []
    for e2 in errors:
        spec = NoiseSpec.device_like(e2)
        rows += measure_backend("model", noisy_backend(spec=spec), spec, qs, accepted=accepted, cap=cap, gen=gen)
    devices = []
    if not args.quick:
        try:
            import qiskit_ibm_runtime  # noqa: F401
        except ImportError:
            pass
        else:
            chain = [q for q in qs if q[0] == f"chain-p{SUMMARY_P}"]
            for dev in DEVICES:
                be = noisy_backend(device=dev)
                devices.append(be.qbrl_label)
                rows += measure_backend(f"fake_{dev}", be, be.noise, chain, accepted=min(accepted, 4000),
                                        cap=1 << 15, gen=gen, ks_for=lambda p: list(range(7)))
    if args.problems is None:
        problems = ADVANTAGE_QUICK if args.quick else ADVANTAGE_PROBLEMS
    else:
        problems = tuple(s.strip() for s in args.problems.split(";") if s.strip())
    adv_rows, adv_summary = run_advantage(problems, quick=args.quick, gen=gen) if problems else ([], {})
    m_rows, m_summary, m_skipped = ([], {}, "not in --quick") if args.quick else run_mitigation(seed=args.seed)
    if m_skipped:
        m_summary = {"skipped": m_skipped}
    out = {
        "rows": rows,
        "summary": summarize(rows),
        "advantage_rows": adv_rows,
        "advantage_summary": adv_summary,
        "mitigation": m_rows,
        "mitigation_summary": m_summary,
        "config": {"quick": args.quick, "accepted_per_point": accepted, "shot_cap": cap, "seed": args.seed,
                   "noise": "NoiseSpec.device_like(e2): e1 = e2/10, readout = 5*e2", "devices": devices,
                   "advantage_problems": list(problems), "advantage_grid": list(ADVANTAGE_GRID),
                   "python": sys.version.split()[0], "platform": platform.platform(),
                   "mitigation": mitigation_config(args.seed, m_summary.get("wall_s")),
                   "wall_s": time.perf_counter() - t0},
    }
    if args.png:
        draw(rows, args.png)
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        print(json.dumps({"summary": out["summary"], "advantage_summary": out["advantage_summary"]}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
