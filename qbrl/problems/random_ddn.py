"""Random sparse factored DDNs: N state variables, K observations, at most M parents each.

Structure (``max_parents`` = M counts every parent, the action included):

- state variables ``s0 … s{N-1}`` (t+1 copies ``s0' …``), ``values`` values each (default 2);
- one action variable ``action`` with ``actions`` values ``a0, a1, …``;
- each ``si'`` has its own ``si`` as a parent and up to M − 1 more, drawn without replacement
  from the other slice-t states and the action (``parents="max"``: exactly min(M, N + 1) in all;
  ``parents="uniform"``: a count drawn uniformly from 1..M);
- observations ``o0 … o{K-1}`` with ``obs_values`` values, each with 1..M parents among the
  next-state variables (M, capped at N, with ``parents="max"``);
- one reward variable ``reward`` with values ``reward_values`` whose parents are
  ``reward_parents`` slice-t states (default min(2, M, N)) and the action;
- every CPT row drawn from a symmetric Dirichlet with the given ``concentration`` (default 1.0,
  i.e. uniform on the simplex; small values give nearly deterministic rows), except the reward
  with ``reward="deterministic"``: one value per parent row, drawn uniformly;
- initial belief uniform, given as a product of marginals.

Three knobs shape how informative the observations and how mixing the dynamics are (all off by
default; off, the network is bit-for-bit the one drawn without them):

- ``obs_noise`` = ε in [0, 1]: every observation CPT becomes (1 − ε)·one-hot(f(parents)) +
  ε·uniform, with f a deterministic function of the parents' values drawn uniformly (each parent
  row's value independently); ε = 0 is a noiseless sensor, ε = 1 an uninformative one;
- ``obs_concentration`` = c > 0: observation CPT rows ~ Dirichlet(c) instead of
  ``concentration`` (small c: informative observations); it cannot be combined with
  ``obs_noise``, and a value equal to ``concentration`` is the same as leaving it out;
- ``mix`` = μ in [0, 1]: every next-state CPT row becomes (1 − μ)·row + μ·uniform (μ = 1: the
  next state is uniform whatever the past).

The knobs' random numbers (f, or the observation rows of ``obs_concentration``) are drawn from the
same generator *after* every default draw, observation by observation, so the transition and
reward CPTs stay those of the network without the knob; ``mix`` draws nothing.

All randomness comes from ``seed`` through :func:`qbrl.rng.as_generator`: the same arguments
give the same network. CPTs are built per variable, so the cost is O(N · 2^M), never a joint table.
:func:`random_ddn_dict` returns the plain data (usable at any N); :func:`random_ddn` builds the
network, whose belief :mod:`qbrl.model` stores densely over the joint of the states
(``prod(values)`` entries), so it refuses networks beyond :data:`MAX_JOINT_STATES` joint states.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..model import DynamicDecisionNetwork
from ..rng import RngLike, as_generator
from .specs import parse_spec

__all__ = ["random_ddn", "random_ddn_dict", "from_spec", "spec_string", "MAX_JOINT_STATES", "SPEC_KEYS",
           "MAX_VARIABLES", "MAX_VALUES", "MAX_CPT_ENTRIES"]

MAX_JOINT_STATES = 1 << 24  # the model's dense initial belief: 2^24 floats = 128 MiB
MAX_VARIABLES = 256  # state variables, observations
MAX_VALUES = 1 << 16  # values of one variable, actions
MAX_CPT_ENTRIES = 1 << 24  # entries of one CPT (128 MiB of floats); checked before any is drawn

# spec key -> (type, default); the first three are required
SPEC_KEYS: dict[str, tuple[type, Any]] = {
    "states": (int, None), "obs": (int, None), "max_parents": (int, None), "seed": (int, 0),
    "values": (int, 2), "obs_values": (int, 2), "actions": (int, 2), "concentration": (float, 1.0),
    "reward_parents": (int, None), "reward": (str, "dirichlet"), "parents": (str, "max"),
    "discount": (float, 0.95), "obs_noise": (float, None), "obs_concentration": (float, None),
    "mix": (float, 0.0),
}
_REWARD_VALUES = (-1.0, 0.0, 1.0)


def _count(name: str, x: Any, least: int, most: int | None = None) -> int:
    if isinstance(x, bool) or not isinstance(x, (int, np.integer)) or int(x) < least:
        raise ValueError(f"random DDN: {name} must be an int >= {least}, got {x!r}")
    if most is not None and int(x) > most:
        raise ValueError(f"random DDN: {name}={int(x)} is above the limit of {most}")
    return int(x)


def _cards(name: str, x: Any, n: int) -> list[int]:
    if isinstance(x, (int, np.integer)) and not isinstance(x, bool):
        return [_count(name, x, 2, MAX_VALUES)] * n
    if isinstance(x, (str, bytes)) or not hasattr(x, "__iter__"):
        raise ValueError(f"random DDN: {name} must be an int or {n} ints, got {x!r}")
    xs = list(x)
    if len(xs) != n:
        raise ValueError(f"random DDN: {name} must be an int or {n} ints, got {len(xs)}")
    return [_count(name, v, 2, MAX_VALUES) for v in xs]


def _fraction(name: str, x: Any) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)) or not 0 <= float(x) <= 1:
        raise ValueError(f"random DDN: {name} must be a number in [0, 1], got {x!r}")
    return float(x)


def spec_string(**params: Any) -> str:
    """The canonical ``random:`` spec of these parameters (defaults left out)."""
    parts = []
    for k, (_, default) in SPEC_KEYS.items():
        v = params.get(k, default)
        if k in ("states", "obs", "max_parents", "seed") or (v != default and v is not None):
            parts.append(f"{k}={v}".replace(" ", ""))
    return "random:" + ",".join(parts)


def random_ddn_dict(
    states: int,
    obs: int,
    max_parents: int,
    seed: RngLike = 0,
    *,
    values: int | list[int] = 2,
    obs_values: int | list[int] = 2,
    actions: int = 2,
    concentration: float = 1.0,
    reward_parents: int | None = None,
    reward_values: tuple[float, ...] = _REWARD_VALUES,
    reward: str = "dirichlet",
    parents: str = "max",
    discount: float = 0.95,
    obs_noise: float | None = None,
    obs_concentration: float | None = None,
    mix: float = 0.0,
    name: str | None = None,
) -> dict[str, Any]:
    """The plain data of :func:`random_ddn` (input of ``DynamicDecisionNetwork.from_dict``)."""
    n, k = _count("states", states, 1, MAX_VARIABLES), _count("obs", obs, 1, MAX_VARIABLES)
    m = _count("max_parents", max_parents, 1, MAX_VARIABLES + 1)
    n_act = _count("actions", actions, 1, MAX_VALUES)
    cards, ocards = _cards("values", values, n), _cards("obs_values", obs_values, k)
    if isinstance(concentration, bool) or not isinstance(concentration, (int, float, np.integer, np.floating)):
        raise ValueError(f"random DDN: concentration must be a positive number, got {concentration!r}")
    c = float(concentration)
    if not (math.isfinite(c) and c > 0):
        raise ValueError(f"random DDN: concentration must be a positive number, got {concentration!r}")
    eps = None if obs_noise is None else _fraction("obs_noise", obs_noise)
    c_obs = None
    if obs_concentration is not None:
        if isinstance(obs_concentration, bool) or not isinstance(obs_concentration, (int, float, np.integer, np.floating)) \
                or not (math.isfinite(float(obs_concentration)) and float(obs_concentration) > 0):
            raise ValueError(f"random DDN: obs_concentration must be a positive number, got {obs_concentration!r}")
        c_obs = None if float(obs_concentration) == c else float(obs_concentration)
    if eps is not None and c_obs is not None:
        raise ValueError("random DDN: obs_noise and obs_concentration exclude each other (obs_noise replaces "
                         "the Dirichlet rows of the observations)")
    mu = _fraction("mix", mix)
    if reward not in ("dirichlet", "deterministic"):
        raise ValueError(f"random DDN: reward must be 'dirichlet' or 'deterministic', got {reward!r}")
    if parents not in ("max", "uniform"):
        raise ValueError(f"random DDN: parents must be 'max' or 'uniform', got {parents!r}")
    nr = min(2, m, n) if reward_parents is None else _count("reward_parents", reward_parents, 0)
    if nr > min(m, n):
        raise ValueError(f"random DDN: reward_parents must be at most min(max_parents, states) = {min(m, n)}, got {nr}")
    rvals = tuple(float(v) for v in reward_values)
    if not rvals or len(set(rvals)) != len(rvals):
        raise ValueError(f"random DDN: reward_values must be distinct numbers, got {reward_values!r}")
    gen = as_generator(seed)
    S = [f"s{i}" for i in range(n)]
    card = dict(zip(S, cards))
    card.update({f"{s}'": cards[i] for i, s in enumerate(S)})
    card["action"] = n_act
    obs_names = [f"o{j}" for j in range(k)]
    card.update(zip(obs_names, ocards))

    def how_many(top: int, least: int) -> int:
        return top if parents == "max" else int(gen.integers(least, top + 1))

    par: dict[str, list[str]] = {}
    for s in S:
        pool = [x for x in S if x != s] + ["action"]
        extra = how_many(min(m - 1, len(pool)), 0)
        pick = sorted(gen.choice(len(pool), size=extra, replace=False).tolist())
        chosen = {s} | {pool[j] for j in pick}
        par[f"{s}'"] = [x for x in S if x in chosen] + (["action"] if "action" in chosen else [])
    for o in obs_names:
        cnt = how_many(min(m, n), 1)
        pick = sorted(gen.choice(n, size=cnt, replace=False).tolist())
        par[o] = [f"{S[j]}'" for j in pick]
    pick = sorted(gen.choice(n, size=nr, replace=False).tolist())
    par["reward"] = [S[j] for j in pick] + ["action"]

    for v, ps in par.items():  # bound every CPT before drawing any
        size = math.prod(card[p] for p in ps) * (len(rvals) if v == "reward" else card[v])
        if size > MAX_CPT_ENTRIES:
            raise ValueError(
                f"random DDN: the CPT of {v!r} (parents {ps}) would have {size:.3g} entries, above the limit of "
                f"{MAX_CPT_ENTRIES} ({8 * size / 2**30:.3g} GiB of floats); use fewer values or max_parents")
    cpts: dict[str, np.ndarray] = {}
    alpha = lambda d: np.full(d, c)  # noqa: E731
    for v, ps in par.items():
        shape = tuple(card[p] for p in ps)
        if v == "reward" and reward == "deterministic":
            cpts[v] = np.eye(len(rvals))[gen.integers(0, len(rvals), size=shape)]
        else:
            d = len(rvals) if v == "reward" else card[v]
            cpts[v] = gen.dirichlet(alpha(d), size=shape)
    # knobs: drawn after every default draw, so that the other CPTs are those without the knob
    for o in obs_names if eps is not None or c_obs is not None else ():
        shape, d = tuple(card[p] for p in par[o]), card[o]
        if eps is not None:
            cpts[o] = (1.0 - eps) * np.eye(d)[gen.integers(0, d, size=shape)] + eps / d
        else:
            cpts[o] = gen.dirichlet(np.full(d, c_obs), size=shape)
    if mu > 0:
        for s in S:
            cpts[f"{s}'"] = (1.0 - mu) * cpts[f"{s}'"] + mu / card[s]
    label = name if name is not None else spec_string(
        states=n, obs=k, max_parents=m, seed=int(seed) if isinstance(seed, (int, np.integer)) else "rng",
        values=values if isinstance(values, int) else cards, obs_values=obs_values if isinstance(obs_values, int)
        else ocards, actions=n_act, concentration=c, reward_parents=reward_parents, reward=reward,
        parents=parents, discount=discount, obs_noise=eps, obs_concentration=c_obs, mix=mu) + ("" if rvals == _REWARD_VALUES else f",reward_values={list(rvals)}".replace(" ", ""))
    return {
        "name": label,
        "states": {s: list(range(card[s])) for s in S},
        "actions": {"action": [f"a{i}" for i in range(n_act)]},
        "observations": {o: list(range(card[o])) for o in obs_names},
        "rewards": {"reward": list(rvals)},
        "parents": par,
        "cpts": cpts,
        "initial_belief": {s: np.full(card[s], 1.0 / card[s]) for s in S},
        "discount": discount,
    }


def random_ddn(states: int, obs: int, max_parents: int, seed: RngLike = 0, **options: Any) -> DynamicDecisionNetwork:
    """A random sparse factored DDN (see the module docstring for the structure and ``options``).

    >>> ddn = random_ddn(states=3, obs=2, max_parents=2, seed=7)
    >>> ddn.states, ddn.observations, ddn.parents("s0'")
    (('s0', 's1', 's2'), ('o0', 'o1'), ('s0', 'action'))
    >>> ddn.name
    'random:states=3,obs=2,max_parents=2,seed=7'
    """
    n = _count("states", states, 1, MAX_VARIABLES)
    cards = _cards("values", options.get("values", 2), n)
    joint = math.prod(cards)  # checked before any table is drawn
    if joint > MAX_JOINT_STATES:
        raise ValueError(
            f"random DDN with {states} state variables has {joint:.3g} joint states: qbrl.model stores the "
            f"belief densely over them, which allows at most {MAX_JOINT_STATES}; use random_ddn_dict "
            "for the structure and CPTs alone")
    spec = random_ddn_dict(states, obs, max_parents, seed, **options)
    return DynamicDecisionNetwork.from_dict(spec)


def from_spec(spec: str) -> DynamicDecisionNetwork:
    """``random:states=N,obs=K,max_parents=M,seed=S[,key=value...]`` -> :func:`random_ddn`.

    Keys: those of :data:`SPEC_KEYS` (``values``, ``obs_values``, ``actions``, ``concentration``,
    ``reward_parents``, ``reward``, ``parents``, ``discount``, ``obs_noise``, ``obs_concentration``,
    ``mix``); ``seed`` defaults to 0.
    """
    params = parse_spec(spec, "random", SPEC_KEYS)
    missing = [k for k in ("states", "obs", "max_parents") if k not in params]
    if missing:
        raise ValueError(f"random spec {spec!r} is missing {', '.join(missing)} "
                         "(format: random:states=N,obs=K,max_parents=M,seed=S)")
    args = [params.pop(k) for k in ("states", "obs", "max_parents")]
    seed = params.pop("seed", 0)
    if seed < 0:
        raise ValueError(f"random spec {spec!r}: seed must be >= 0, got {seed}")
    return random_ddn(*args, seed, **params)
