"""Families built to be hard for the best classical belief updates: ``static:``, ``parity:``, ``needle:``.

Classical rejection sampling pays 1/P(o | b, a) joint samples per accepted sample, quantum
rejection sampling about 1/sqrt(P(o | b, a)) queries. Likelihood weighting and the evidence-aware
"optimal proposal" (draw s ~ b, weight by w(s) = P(o | s, a) = Σ_s' P(s' | s, a) P(o | s', a),
draw s' ~ P(s' | s, a, o)) escape the 1/P when the dynamics forget s: w is then nearly flat and
the effective-sample rate (E_b w)² / E_b w² is near 1. These families keep that rate near P:

- ``static:`` a static (``mix=0``) or slowly mixing hidden state read by an informative many-valued
  sensor. With s' = s the proposal's weight *is* the likelihood, so its ESS rate is P(o | b, a)
  exactly for a noiseless sensor (w is 0 or 1), and close to it for a sharp one; from the uniform
  belief P(o | b, a) = 2^-K for the K bits an action reads.
- ``parity:`` observation bits that are each a noisy function (parity, majority, threshold) of M
  state bits jointly: P(o | s, a) and the exact filter cost 2^M per observation bit, a parity is
  independent of every M − 1 of its bits (no factored or local filter sees it), and at mix=0 the
  proposal's weights are again the likelihood.
- ``needle:`` a static target among 2^N cells; a probe of one of A regions answers hit/miss
  (``detect``, ``false_alarm``) and K more bits of the target's place, informative only when the
  target is in the probed region. The rare hit branch has P ≈ detect · 2^-(log2 A + K), and for
  it the proposal pays 1/P as rejection does (static state: weight = likelihood).

At these sizes (<= 2^12 states) the exact filter is cheap too: the families compare samplers at
equal queries. Specs (``qbrl.load``; the network's name is its canonical spec):

- ``static:bits=N,read=K,noise=E[,mix=M,actions=A,seed=S,discount=G]``
- ``parity:bits=N,obs=K,order=M,noise=E[,fn=parity|majority|threshold,t=T,mix=M,actions=A,seed=S,discount=G]``
- ``needle:bits=N,actions=A,detect=D,false_alarm=F[,extra=K,noise=E,mix=M,seed=S,discount=G]``

Common to all: binary state bits ``x0 … x{N-1}`` (x0 the most significant bit of the joint
index), uniform initial belief, each ``xi'`` the single parent ``xi`` and flips w.p. ``mix`` in
[0, 0.5]; ``noise`` in [0, 0.5] flips a sensor bit; the action variable ``probe`` with values
``probe0 …``; one reward ``reward`` (values 0, 1) on slice-t states and ``probe``; ``bits`` <= 12;
``discount`` in (0, 1] (default 0.95); ``seed`` >= 0 (only ``parity:`` draws anything).
A belief-update circuit has 2N + |observation bits| qubits (plus the compiler's ancilla), which is
also log2 of the dense kernel |S|²|O|: ``qbrl.planning.tables.dense_tables`` exists iff it is <= 20.

Suggested instances: q = variable qubits of B (B itself has one ancilla more), P = P(o | b0, a)
over o at the uniform initial belief (action 0), ESS/P = the proposal's ESS rate over P at the
rarest o (1: the proposal pays what rejection pays); also :data:`SUGGESTED`:

=================================================================  ==  =====================  =====
spec                                                               q   P(o | b0, a)           ESS/P
=================================================================  ==  =====================  =====
``static:bits=6,read=3,noise=0.05``                                15  1/8 every o            1.35
``static:bits=7,read=4,noise=0.02,actions=7``                      18  1/16 every o           1.17
``static:bits=6,read=5,noise=0.0,actions=6``                       17  1/32 every o           1.00
``static:bits=7,read=5,noise=0.03,mix=0.01,actions=7``             19  1/32 every o           1.48
``parity:bits=6,obs=3,order=4,noise=0.05``                         15  1/8 every o            1.35
``parity:bits=7,obs=4,order=5,noise=0.02,actions=3``               18  1/16 every o           1.17
``parity:bits=7,obs=5,order=4,noise=0.0,seed=1``                   19  1/32 every o           1.00
``needle:bits=6,actions=8,detect=0.9,false_alarm=0.01,extra=2``    15  0.0303 (hit) … 0.220   1.20
``needle:bits=7,actions=16,detect=0.9,false_alarm=0.01,extra=3``   18  0.0082 (hit) … 0.117   1.30
``needle:bits=8,actions=32,detect=0.95,false_alarm=0.002``         17  0.0316 (hit), 0.968    1.12
=================================================================  ==  =====================  =====

>>> ddn = static_problem(bits=4, read=2, noise=0.1)  # 2 actions: probe0 reads x0 x1, probe1 x2 x3
>>> ddn.name, ddn.observations, ddn.parents("o1"), ddn.parents("reward")
('static:bits=4,read=2,noise=0.1', ('o0', 'o1'), ("x1'", "x3'", 'probe'), ('x0', 'x1', 'x2', 'x3', 'probe'))
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..model import DynamicDecisionNetwork
from .specs import parse_spec

__all__ = ["static_problem", "static_spec", "static_dict", "parity_problem", "parity_spec", "parity_dict",
           "needle_problem", "needle_spec", "needle_dict", "parity_subsets", "static_from_spec", "parity_from_spec",
           "needle_from_spec", "SPEC_KEYS", "FORMATS", "SUGGESTED", "FUNCTIONS", "MAX_BITS", "MAX_ORDER", "MAX_ACTIONS"]

MAX_BITS = 12  # state bits: 2^12 joint states
MAX_ORDER = 8  # parity: bits per observation function (CPT rows 2^M per action)
MAX_ACTIONS = 64
FUNCTIONS = ("parity", "majority", "threshold")
# the docstring's suggested instances (spec, variable qubits of a belief-update circuit)
SUGGESTED: tuple[tuple[str, int], ...] = (
    ("static:bits=6,read=3,noise=0.05", 15), ("static:bits=7,read=4,noise=0.02,actions=7", 18),
    ("static:bits=6,read=5,noise=0.0,actions=6", 17), ("static:bits=7,read=5,noise=0.03,mix=0.01,actions=7", 19),
    ("parity:bits=6,obs=3,order=4,noise=0.05", 15), ("parity:bits=7,obs=4,order=5,noise=0.02,actions=3", 18),
    ("parity:bits=7,obs=5,order=4,noise=0.0,seed=1", 19),
    ("needle:bits=6,actions=8,detect=0.9,false_alarm=0.01,extra=2", 15),
    ("needle:bits=7,actions=16,detect=0.9,false_alarm=0.01,extra=3", 18),
    ("needle:bits=8,actions=32,detect=0.95,false_alarm=0.002", 17),
)
_COMMON = {"mix": (float, 0.0), "actions": (int, 2), "seed": (int, 0), "discount": (float, 0.95)}
# family -> spec key -> (type, default), in canonical order; keys with default None are required
SPEC_KEYS: dict[str, dict[str, tuple[type, Any]]] = {
    "static": {"bits": (int, None), "read": (int, None), "noise": (float, None), **_COMMON},
    "parity": {"bits": (int, None), "obs": (int, None), "order": (int, None), "noise": (float, None),
               "fn": (str, "parity"), "t": (int, None), **_COMMON},
    "needle": {"bits": (int, None), "actions": (int, None), "detect": (float, None), "false_alarm": (float, None),
               "extra": (int, 0), "noise": (float, 0.0), "mix": (float, 0.0), "seed": (int, 0),
               "discount": (float, 0.95)},
}
_OPTIONAL_NONE = {("parity", "t")}  # default None but not required
FORMATS = {
    "static": "static:bits=N,read=K,noise=E[,mix=M,actions=A,seed=S,discount=G]",
    "parity": "parity:bits=N,obs=K,order=M,noise=E[,fn=parity|majority|threshold,t=T,mix=M,actions=A,seed=S,"
              "discount=G]",
    "needle": "needle:bits=N,actions=A,detect=D,false_alarm=F[,extra=K,noise=E,mix=M,seed=S,discount=G]",
}


def _int(fam: str, name: str, x: Any, least: int, most: int) -> int:
    if isinstance(x, bool) or not isinstance(x, (int, np.integer)) or int(x) < least:
        raise ValueError(f"{fam} problem: {name} must be an int >= {least}, got {x!r}")
    if int(x) > most:
        raise ValueError(f"{fam} problem: {name}={int(x)} is above the limit of {most}")
    return int(x)


def _num(fam: str, name: str, x: Any, lo: float, hi: float) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)) or not lo <= float(x) <= hi:
        raise ValueError(f"{fam} problem: {name} must be a number in [{lo}, {hi}], got {x!r}")
    return float(x)


def _common(fam: str, p: dict[str, Any], *, mix: Any, seed: Any, discount: Any) -> dict[str, Any]:
    """``p`` with mix, seed and discount checked and added."""
    _int(fam, "seed", seed, 0, 10**12)
    if isinstance(discount, bool) or not isinstance(discount, (int, float, np.integer, np.floating)) \
            or not 0 < float(discount) <= 1:
        raise ValueError(f"{fam} problem: discount must be in (0, 1], got {discount!r}")
    return {**p, "mix": _num(fam, "mix", mix, 0.0, 0.5), "seed": int(seed), "discount": float(discount)}


def _static_checked(*, bits: Any, read: Any, noise: Any, mix: Any = 0.0, actions: Any = 2, seed: Any = 0,
                    discount: Any = 0.95) -> dict[str, Any]:
    n = _int("static", "bits", bits, 1, MAX_BITS)
    k = _int("static", "read", read, 1, n)
    distinct = n // np.gcd(n, k)  # the distinct cyclic offsets j*K mod N
    a = _int("static", "actions", actions, 2, MAX_ACTIONS)
    if a > distinct:
        raise ValueError(f"static problem: actions={a} is more than the {distinct} distinct readings of read={k} "
                         f"of bits={n} (action j reads bits j*K … j*K+K-1 mod N)")
    p = {"bits": n, "read": k, "noise": _num("static", "noise", noise, 0.0, 0.5), "actions": a}
    return _common("static", p, mix=mix, seed=seed, discount=discount)


def _parity_checked(*, bits: Any, obs: Any, order: Any, noise: Any, fn: Any = "parity", t: Any = None,
                    mix: Any = 0.0, actions: Any = 2, seed: Any = 0, discount: Any = 0.95) -> dict[str, Any]:
    n = _int("parity", "bits", bits, 1, MAX_BITS)
    p = {"bits": n, "obs": _int("parity", "obs", obs, 1, MAX_BITS),
         "order": _int("parity", "order", order, 1, min(n, MAX_ORDER)), "noise": _num("parity", "noise", noise, 0.0, 0.5)}
    if fn not in FUNCTIONS:
        raise ValueError(f"parity problem: fn must be one of {list(FUNCTIONS)}, got {fn!r}")
    if (fn == "threshold") != (t is not None):
        raise ValueError(f"parity problem: t (the threshold) is needed with fn=threshold and only there, got "
                         f"fn={fn}, t={t!r}")
    p.update(fn=fn, t=None if t is None else _int("parity", "t", t, 1, p["order"]),
             actions=_int("parity", "actions", actions, 2, MAX_ACTIONS))
    return _common("parity", p, mix=mix, seed=seed, discount=discount)


def _needle_checked(*, bits: Any, actions: Any, detect: Any, false_alarm: Any, extra: Any = 0, noise: Any = 0.0,
                    mix: Any = 0.0, seed: Any = 0, discount: Any = 0.95) -> dict[str, Any]:
    n = _int("needle", "bits", bits, 1, MAX_BITS)
    a = _int("needle", "actions", actions, 2, min(2**n, MAX_ACTIONS))
    if a & (a - 1):
        raise ValueError(f"needle problem: actions must be a power of two, got {a}")
    r = a.bit_length() - 1
    p = {"bits": n, "actions": a, "detect": _num("needle", "detect", detect, 0.0, 1.0),
         "false_alarm": _num("needle", "false_alarm", false_alarm, 0.0, 1.0),
         "extra": _int("needle", "extra", extra, 0, n - r), "noise": _num("needle", "noise", noise, 0.0, 0.5)}
    return _common("needle", p, mix=mix, seed=seed, discount=discount)


_CHECKED: dict[str, Callable[..., dict[str, Any]]] = {
    "static": _static_checked, "parity": _parity_checked, "needle": _needle_checked}


def _spec(fam: str, params: dict[str, Any]) -> str:
    p = _CHECKED[fam](**params)
    keys = SPEC_KEYS[fam]
    return f"{fam}:" + ",".join(f"{k}={p[k]}" for k, (_, default) in keys.items()
                                if p[k] != default or (default is None and (fam, k) not in _OPTIONAL_NONE))


def _flip(eps: float) -> np.ndarray:
    """(2, 2) rows: a bit kept w.p. 1 − eps, flipped w.p. eps."""
    return np.array([[1.0 - eps, eps], [eps, 1.0 - eps]])


def _per_action(bits: list[int], n_actions: int, fn: Callable[[int, dict[int, np.ndarray]], np.ndarray]) -> np.ndarray:
    """Int array ``(2,) * len(bits) + (A,)``: ``fn(a, {bit: its value over the grid of the bits})``."""
    grid = np.indices((2,) * len(bits), dtype=np.int64)
    cols = dict(zip(bits, grid))
    return np.stack([np.asarray(fn(a, cols), dtype=np.int64) for a in range(n_actions)], axis=-1)


def _base(fam: str, p: dict[str, Any], params: dict[str, Any], observations: list[str]) -> dict[str, Any]:
    """The parts every family shares: states and their flips, action, reward, belief, name."""
    xs = [f"x{i}" for i in range(p["bits"])]
    return {"name": _spec(fam, params), "states": {x: [0, 1] for x in xs},
            "actions": {"probe": [f"probe{i}" for i in range(p["actions"])]},
            "observations": {o: [0, 1] for o in observations}, "rewards": {"reward": [0.0, 1.0]},
            "parents": {f"{x}'": [x] for x in xs}, "cpts": {f"{x}'": _flip(p["mix"]) for x in xs},
            "initial_belief": {x: [0.5, 0.5] for x in xs}, "discount": p["discount"]}


def _add(out: dict[str, Any], name: str, bits: list[int], cpt: np.ndarray, *, primed: bool = True) -> None:
    out["parents"][name] = [f"x{b}'" if primed else f"x{b}" for b in bits] + ["probe"]
    out["cpts"][name] = cpt


def static_dict(**params: Any) -> dict[str, Any]:
    """The plain data of :func:`static_problem` (input of ``DynamicDecisionNetwork.from_dict``)."""
    p = _static_checked(**params)
    n, k, a = p["bits"], p["read"], p["actions"]
    reads = (np.arange(a)[:, None] * k + np.arange(k)) % n  # (A, K): the bit o_i reads under action j
    out = _base("static", p, params, [f"o{i}" for i in range(k)])
    for i in range(k):
        bits = sorted({int(b) for b in reads[:, i]})
        _add(out, f"o{i}", bits, _flip(p["noise"])[_per_action(bits, a, lambda j, c, i=i: c[int(reads[j, i])])])
    union = sorted({int(b) for b in reads.ravel()})
    clear = _per_action(union, a, lambda j, c: ~np.any([c[int(b)] for b in reads[j]], axis=0))
    _add(out, "reward", union, np.eye(2)[clear], primed=False)
    return out


def parity_subsets(**params: Any) -> np.ndarray:
    """``(A, K, M)``: the sorted state bits that observation bit j reads under action a (drawn from
    ``np.random.default_rng(seed)``, each subset uniform among the M-subsets of the N bits)."""
    p = _parity_checked(**params)
    rng = np.random.default_rng(p["seed"])
    return np.array([[np.sort(rng.choice(p["bits"], p["order"], replace=False)) for _ in range(p["obs"])]
                     for _ in range(p["actions"])], dtype=np.int64)


def _feature(p: dict[str, Any]) -> Callable[[np.ndarray], np.ndarray]:
    """The noiseless observation function of the number of ones among its M bits."""
    m = p["order"]
    if p["fn"] == "parity":
        return lambda ones: ones % 2
    return (lambda ones: 2 * ones > m) if p["fn"] == "majority" else (lambda ones: ones >= p["t"])


def parity_dict(**params: Any) -> dict[str, Any]:
    """The plain data of :func:`parity_problem` (input of ``DynamicDecisionNetwork.from_dict``)."""
    p = _parity_checked(**params)
    k, a, f = p["obs"], p["actions"], _feature(p)
    subsets = parity_subsets(**params)
    out = _base("parity", p, params, [f"o{j}" for j in range(k)])

    def feature(a_: int, j: int, c: dict[int, np.ndarray]) -> np.ndarray:
        return f(sum(c[int(b)] for b in subsets[a_, j]))

    for j in range(k):
        bits = sorted({int(b) for b in subsets[:, j].ravel()})
        _add(out, f"o{j}", bits, _flip(p["noise"])[_per_action(bits, a, lambda a_, c, j=j: feature(a_, j, c))])
    union = sorted({int(b) for b in subsets.ravel()})
    clear = _per_action(union, a, lambda a_, c: ~np.any([feature(a_, j, c) for j in range(k)], axis=0))
    _add(out, "reward", union, np.eye(2)[clear], primed=False)
    return out


def needle_dict(**params: Any) -> dict[str, Any]:
    """The plain data of :func:`needle_problem` (input of ``DynamicDecisionNetwork.from_dict``)."""
    p = _needle_checked(**params)
    a, r, extra = p["actions"], p["actions"].bit_length() - 1, p["extra"]
    region = list(range(r))  # x0 … x{R-1}: the region's number, x0 the most significant bit

    def inside(j: int, c: dict[int, np.ndarray]) -> np.ndarray:
        return sum(c[b] << (r - 1 - b) for b in region) == j

    out = _base("needle", p, params, ["hit"] + [f"e{i}" for i in range(extra)])
    hit = np.array([[1.0 - p["false_alarm"], p["false_alarm"]], [1.0 - p["detect"], p["detect"]]])
    _add(out, "hit", region, hit[_per_action(region, a, inside)])
    rows = np.vstack([np.full((2, 2), 0.5), _flip(p["noise"])])  # (inside, bit) -> row: uniform outside
    for i in range(extra):
        bits = region + [r + i]
        _add(out, f"e{i}", bits, rows[_per_action(bits, a, lambda j, c, i=i: 2 * inside(j, c) + c[r + i])])
    _add(out, "reward", region, np.eye(2)[_per_action(region, a, inside)], primed=False)
    return out


def static_spec(**params: Any) -> str:
    """The canonical ``static:`` spec of these keywords (defaults left out)."""
    return _spec("static", params)


def parity_spec(**params: Any) -> str:
    """The canonical ``parity:`` spec of these keywords (defaults left out)."""
    return _spec("parity", params)


def needle_spec(**params: Any) -> str:
    """The canonical ``needle:`` spec of these keywords (defaults left out)."""
    return _spec("needle", params)


def static_problem(**params: Any) -> DynamicDecisionNetwork:
    """N static (or slowly flipping) bits; action j reads bits j·K … j·K + K − 1 (mod N), each
    flipped w.p. ``noise``, as ``o0 … o{K-1}`` (``oi``'s parents: the bits it reads under some
    action, and ``probe``); ``reward`` is 1 when the bits the action reads are all 0 at time t.
    ``actions`` <= N / gcd(N, K) (distinct readings). Keywords: :data:`SPEC_KEYS` ``["static"]``.

    >>> d = static_problem(bits=6, read=3, noise=0.0)
    >>> d.parents("o0"), d.cpt("o0")[:, :, 1].tolist()  # probe1: o0 reads x3' (probe0: x0')
    (("x0'", "x3'", 'probe'), [[[1.0, 0.0], [0.0, 1.0]], [[1.0, 0.0], [0.0, 1.0]]])
    """
    return DynamicDecisionNetwork.from_dict(static_dict(**params))


def parity_problem(**params: Any) -> DynamicDecisionNetwork:
    """N bits; observation bit ``oj`` under action a is ``fn`` of the M next-state bits
    ``parity_subsets(...)[a, j]``, flipped w.p. ``noise``: ``parity`` (their XOR), ``majority``
    (1 when more than M/2 are 1; a tie is 0) or ``threshold`` (1 when at least ``t`` are 1).
    ``oj``'s parents: the union of its subsets over the actions, and ``probe``. ``reward`` is 1 when
    the action's K noiseless features of the slice-t state are all 0. Keywords: :data:`SPEC_KEYS`
    ``["parity"]``.

    >>> d = parity_problem(bits=5, obs=2, order=3, noise=0.1, seed=4)
    >>> d.name, parity_subsets(bits=5, obs=2, order=3, noise=0.1, seed=4)[0].tolist()
    ('parity:bits=5,obs=2,order=3,noise=0.1,seed=4', [[2, 3, 4], [0, 2, 3]])
    """
    return DynamicDecisionNetwork.from_dict(parity_dict(**params))


def needle_problem(**params: Any) -> DynamicDecisionNetwork:
    """A target among 2^N cells (static unless ``mix``); action r probes region r (A = ``actions``
    regions, a power of two, the top log2 A bits); ``hit`` is 1 w.p. ``detect`` when the target is
    in the probed region, w.p. ``false_alarm`` otherwise; ``e0 … e{K-1}`` (K = ``extra``) read the
    bits x_{R} … x_{R+K-1} after the region's R bits, flipped w.p. ``noise``, when the target is in
    the probed region, and are fair coins otherwise. ``reward`` is 1 when the target is in the
    probed region at time t. Keywords: :data:`SPEC_KEYS` ``["needle"]``.

    >>> d = needle_problem(bits=4, actions=4, detect=0.75, false_alarm=0.125, extra=1)
    >>> d.parents("hit"), d.parents("e0"), d.cpt("hit")[1, 0].tolist()  # target in region 2: probe2 detects it
    (("x0'", "x1'", 'probe'), ("x0'", "x1'", "x2'", 'probe'), [[0.875, 0.125], [0.875, 0.125], [0.25, 0.75], [0.875, 0.125]])
    """
    return DynamicDecisionNetwork.from_dict(needle_dict(**params))


def _from_spec(fam: str, spec: str, build: Callable[..., DynamicDecisionNetwork]) -> DynamicDecisionNetwork:
    params = parse_spec(spec, fam, SPEC_KEYS[fam])
    missing = [k for k, (_, d) in SPEC_KEYS[fam].items()
               if d is None and (fam, k) not in _OPTIONAL_NONE and k not in params]
    if missing:
        raise ValueError(f"{fam} spec {spec!r} is missing {', '.join(missing)} (format: {FORMATS[fam]})")
    try:
        _CHECKED[fam](**params)
    except ValueError as exc:
        raise ValueError(f"{fam} spec {spec!r}: {str(exc).removeprefix(f'{fam} problem: ')}") from None
    return build(**params)


def static_from_spec(spec: str) -> DynamicDecisionNetwork:
    """``static:bits=N,read=K,noise=E[,...]`` -> :func:`static_problem`."""
    return _from_spec("static", spec, static_problem)


def parity_from_spec(spec: str) -> DynamicDecisionNetwork:
    """``parity:bits=N,obs=K,order=M,noise=E[,...]`` -> :func:`parity_problem`."""
    return _from_spec("parity", spec, parity_problem)


def needle_from_spec(spec: str) -> DynamicDecisionNetwork:
    """``needle:bits=N,actions=A,detect=D,false_alarm=F[,...]`` -> :func:`needle_problem`."""
    return _from_spec("needle", spec, needle_problem)
