"""Search problems: a target moves over N cells, the agent probes regions, a sensor reads noisy bits.

A family made to map where quantum rejection sampling pays: its belief stays diffuse when the
target mixes fast (``mix``), and its observations are many-valued (2^``bits`` joint values) and
informative (``noise`` small), so P(o | b, a) is small and the number of observations large.

``search:bits=K,noise=E,mix=M[,layout=cube|ring,cells=N,actions=A,seed=S,discount=G]``, or
:func:`search_problem` with the same keywords:

- ``layout=cube`` (default; factored, cheap circuits): N = 2^K cells, the vertices of the K-cube,
  as K binary state variables ``x0 … x{K-1}`` (t+1 copies ``x0' …``); the cell's index is the
  joint index, x0 the most significant bit. Each step every coordinate is resampled uniformly with
  probability ``mix`` (so it flips w.p. mix/2): ``xj'`` has the single parent ``xj``. Observations
  ``o0 … o{K-1}`` (binary), ``oj`` = ``xj'`` flipped w.p. ``noise``, single parent ``xj'``.
  ``cells`` may be given only as 2^K.
- ``layout=ring``: one state variable ``target`` with ``cells`` = N values (N >= 2, required) on a
  ring; each step w.p. ``mix`` it jumps to a uniform cell, else it moves −1, 0 or +1 (mod N) w.p.
  1/3 each (for N = 2, −1 and +1 are the same cell). Observations ``o0 … o{K-1}`` (binary), each
  with the single parent ``target'``: ``oj`` is bit L − 1 − j of the cell's L = ceil(log2 N)-bit
  binary code (``o0`` the most significant), flipped w.p. ``noise``; K <= L.
- Actions: the action variable ``probe`` with A = ``actions`` values ``probe0 …`` (A a power of
  two, 2 <= A <= N, default 2). The cells split into A equal regions of consecutive cell indices
  (cube: the top log2 A coordinates ``x0 …``; ring: arcs of N/A cells, N divisible by A); region
  r = cell // (N/A). The reward ``reward`` (values 0, 1) is 1 exactly when the target is in the
  probed region at time t; its parents are the slice-t state variables that decide the region
  (cube: ``x0 … x{log2 A - 1}``; ring: ``target``) and ``probe``. Dynamics and sensor ignore the
  action.
- ``noise`` in [0, 0.5] (0: a noiseless sensor), ``mix`` in [0, 1] (0: a static target, 1: a
  uniform next cell), ``discount`` in (0, 1] (default 0.95), ``bits`` <= 12, ``cells`` <= 4096.
- ``seed`` (default 0, >= 0) changes nothing: the family is deterministic. It is accepted so that
  sweeps can pass every family a seed, and kept in the name when not 0.

The initial belief is uniform. The network's name is its canonical spec (:func:`search_spec`),
so ``qbrl.load(ddn.name)`` rebuilds it. Qubits of a belief-update circuit: 3K in the cube layout
(state, next state, observation), 2·L + K in the ring layout; every CPT is factored as above
(the cube never has a table over several coordinates but the reward's).

>>> ddn = search_problem(bits=3, noise=0.1, mix=0.5)
>>> ddn.name, ddn.states, ddn.observations, ddn.parents("o1"), ddn.action_labels
('search:bits=3,noise=0.1,mix=0.5', ('x0', 'x1', 'x2'), ('o0', 'o1', 'o2'), ("x1'",), ('probe0', 'probe1'))
>>> ring = search_problem(layout="ring", cells=6, bits=2, noise=0.0, mix=0.0)
>>> ring.name, ring.n_states, ring.observation_shape
('search:layout=ring,cells=6,bits=2,noise=0.0,mix=0.0', 6, (2, 2))
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..model import DynamicDecisionNetwork
from .specs import parse_spec

__all__ = ["search_problem", "search_dict", "search_spec", "from_spec", "SPEC_KEYS", "LAYOUTS", "MAX_BITS",
           "MAX_CELLS"]

MAX_BITS = 12  # sensor bits (cube: 2^12 cells, 36 qubits per belief update)
MAX_CELLS = 4096  # ring cells: the ring's transition table has N^2 entries
LAYOUTS = ("cube", "ring")

# spec key -> (type, default), in canonical order; bits, noise and mix are required
SPEC_KEYS: dict[str, tuple[type, Any]] = {
    "layout": (str, "cube"), "cells": (int, None), "bits": (int, None), "noise": (float, None),
    "mix": (float, None), "actions": (int, 2), "seed": (int, 0), "discount": (float, 0.95),
}
_REQUIRED = ("bits", "noise", "mix")
_FORMAT = "search:bits=K,noise=E,mix=M[,layout=cube|ring,cells=N,actions=A,seed=S,discount=G]"


def _int(name: str, x: Any, least: int, most: int) -> int:
    if isinstance(x, bool) or not isinstance(x, (int, np.integer)) or int(x) < least:
        raise ValueError(f"search problem: {name} must be an int >= {least}, got {x!r}")
    if int(x) > most:
        raise ValueError(f"search problem: {name}={int(x)} is above the limit of {most}")
    return int(x)


def _number(name: str, x: Any, lo: float, hi: float) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)) or not lo <= float(x) <= hi:
        raise ValueError(f"search problem: {name} must be a number in [{lo}, {hi}], got {x!r}")
    return float(x)


def _checked(*, bits: Any, noise: Any, mix: Any, layout: Any = "cube", cells: Any = None, actions: Any = 2,
             seed: Any = 0, discount: Any = 0.95) -> dict[str, Any]:
    """The parameters, validated and normalised (``cells`` filled in for the cube)."""
    if layout not in LAYOUTS:
        raise ValueError(f"search problem: layout must be one of {list(LAYOUTS)}, got {layout!r}")
    k = _int("bits", bits, 1, MAX_BITS)
    n = _cube_cells(k, cells) if layout == "cube" else _ring_cells(k, cells)
    a = _actions(actions, n)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"search problem: seed must be an int >= 0, got {seed!r}")
    if isinstance(discount, bool) or not isinstance(discount, (int, float, np.integer, np.floating)) \
            or not 0 < float(discount) <= 1:
        raise ValueError(f"search problem: discount must be in (0, 1], got {discount!r}")
    return {"layout": layout, "cells": n, "bits": k, "noise": _number("noise", noise, 0.0, 0.5),
            "mix": _number("mix", mix, 0.0, 1.0), "actions": a, "seed": int(seed), "discount": float(discount)}


def _cube_cells(k: int, cells: Any) -> int:
    """The cube's 2^k cells (``cells``, if given, must say so)."""
    if cells is not None and (isinstance(cells, bool) or cells != 2**k):
        raise ValueError(f"search problem: the cube layout has cells = 2^bits = {2**k}, got cells={cells!r} "
                         "(leave cells out, or use layout=ring)")
    return 2**k


def _ring_cells(k: int, cells: Any) -> int:
    """The ring's ``cells``, required, with a code of at least ``k`` bits."""
    if cells is None:
        raise ValueError("search problem: layout=ring needs cells=N (the ring's number of cells)")
    n = _int("cells", cells, 2, MAX_CELLS)
    if k > math.ceil(math.log2(n)):
        raise ValueError(f"search problem: bits={k} is more than the {math.ceil(math.log2(n))} bits of the "
                         f"code of {n} cells")
    return n


def _actions(actions: Any, n: int) -> int:
    """The number of probes: a power of two dividing the ``n`` cells into equal regions."""
    a = _int("actions", actions, 2, n)
    if a & (a - 1):
        raise ValueError(f"search problem: actions must be a power of two, got {a}")
    if n % a:
        raise ValueError(f"search problem: actions={a} does not divide cells={n} into equal regions")
    return a


def search_spec(**params: Any) -> str:
    """The canonical ``search:`` spec of these keyword parameters (defaults left out).

    >>> search_spec(bits=6, noise=0.05, mix=0.5, actions=2)
    'search:bits=6,noise=0.05,mix=0.5'
    """
    p = _checked(**params)
    parts = []
    for key, (_, default) in SPEC_KEYS.items():
        v = p[key]
        if key in _REQUIRED or (key == "cells" and p["layout"] == "ring") or (key != "cells" and v != default):
            parts.append(f"{key}={v}")
    return "search:" + ",".join(parts)


def _flip(eps: float) -> np.ndarray:
    """(2, 2) rows: a bit kept w.p. 1 − eps, flipped w.p. eps."""
    return np.array([[1.0 - eps, eps], [eps, 1.0 - eps]])


def _reward(region: np.ndarray, n_actions: int) -> np.ndarray:
    """(*region.shape, A, 2): reward 1 exactly when the probed action is the region."""
    hit = region[..., None] == np.arange(n_actions)  # (*shape, A)
    return np.stack([~hit, hit], axis=-1).astype(float)


def search_dict(**params: Any) -> dict[str, Any]:
    """The plain data of :func:`search_problem` (input of ``DynamicDecisionNetwork.from_dict``)."""
    p = _checked(**params)
    k, a = p["bits"], p["actions"]
    out: dict[str, Any] = {
        "name": search_spec(**params),
        "actions": {"probe": [f"probe{i}" for i in range(a)]},
        "observations": {f"o{j}": [0, 1] for j in range(k)},
        "rewards": {"reward": [0.0, 1.0]},
        "discount": p["discount"],
    }
    out.update(_cube(p) if p["layout"] == "cube" else _ring(p))
    return out


def _cube(p: dict[str, Any]) -> dict[str, Any]:
    """States, parents, CPTs and initial belief of the cube layout."""
    k, a, eps, mu = p["bits"], p["actions"], p["noise"], p["mix"]
    m = a.bit_length() - 1  # log2 A
    xs = [f"x{j}" for j in range(k)]
    region = np.arange(a).reshape((2,) * m)  # (2,)*m: the top m coordinates, x0 most significant
    return {
        "states": {x: [0, 1] for x in xs},
        "parents": {**{f"{x}'": [x] for x in xs}, **{f"o{j}": [f"{x}'"] for j, x in enumerate(xs)},
                    "reward": xs[:m] + ["probe"]},
        "cpts": {**{f"{x}'": _flip(mu / 2) for x in xs}, **{f"o{j}": _flip(eps) for j in range(k)},
                 "reward": _reward(region, a)},
        "initial_belief": {x: [0.5, 0.5] for x in xs},
    }


def _ring(p: dict[str, Any]) -> dict[str, Any]:
    """States, parents and CPTs of the ring layout (the initial belief is uniform by default)."""
    k, n, a, eps, mu = p["bits"], p["cells"], p["actions"], p["noise"], p["mix"]
    cells = np.arange(n)
    trans = np.full((n, n), mu / n)  # (target, target')
    for step in (-1, 0, 1):
        trans[cells, (cells + step) % n] += (1.0 - mu) / 3
    width = math.ceil(math.log2(n))
    obs = {}
    for j in range(k):
        bit = (cells >> (width - 1 - j)) & 1  # (N,)
        obs[f"o{j}"] = _flip(eps)[bit]  # (target', o_j)
    return {
        "states": {"target": list(range(n))},
        "parents": {"target'": ["target"], **{o: ["target'"] for o in obs}, "reward": ["target", "probe"]},
        "cpts": {"target'": trans, **obs, "reward": _reward(cells // (n // a), a)},
    }


def search_problem(*, bits: int, noise: float, mix: float, layout: str = "cube", cells: int | None = None,
                   actions: int = 2, seed: int = 0, discount: float = 0.95) -> DynamicDecisionNetwork:
    """The search network of these parameters (see the module docstring); a ``ValueError`` names a
    bad one."""
    return DynamicDecisionNetwork.from_dict(search_dict(
        bits=bits, noise=noise, mix=mix, layout=layout, cells=cells, actions=actions, seed=seed, discount=discount))


def from_spec(spec: str) -> DynamicDecisionNetwork:
    """``search:bits=K,noise=E,mix=M[,key=value...]`` -> :func:`search_problem` (keys: :data:`SPEC_KEYS`)."""
    params = parse_spec(spec, "search", SPEC_KEYS)
    missing = [k for k in _REQUIRED if k not in params]
    if missing:
        raise ValueError(f"search spec {spec!r} is missing {', '.join(missing)} (format: {_FORMAT})")
    try:
        _checked(**params)
    except ValueError as exc:
        raise ValueError(f"search spec {spec!r}: {str(exc).removeprefix('search problem: ')}") from None
    return search_problem(**params)
