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
from dataclasses import dataclass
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


def _positive(name: str, x: Any) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)) \
            or not (math.isfinite(float(x)) and float(x) > 0):
        raise ValueError(f"random DDN: {name} must be a positive number, got {x!r}")
    return float(x)


# option -> the words it accepts (the first is the default)
_CHOICES = {"reward": ("dirichlet", "deterministic"), "parents": ("max", "uniform")}


def _choice(name: str, x: Any) -> str:
    if x not in _CHOICES[name]:
        raise ValueError(f"random DDN: {name} must be {' or '.join(map(repr, _CHOICES[name]))}, got {x!r}")
    return x


def spec_string(**params: Any) -> str:
    """The canonical ``random:`` spec of these parameters (defaults left out)."""
    parts = []
    for k, (_, default) in SPEC_KEYS.items():
        v = params.get(k, default)
        if k in ("states", "obs", "max_parents", "seed") or (v != default and v is not None):
            parts.append(f"{k}={v}".replace(" ", ""))
    return "random:" + ",".join(parts)


@dataclass(frozen=True)
class _Params:
    """The parameters of :func:`random_ddn_dict`, checked and normalised."""

    n: int  # state variables
    k: int  # observations
    m: int  # max_parents
    n_act: int
    cards: list[int]
    ocards: list[int]
    c: float  # concentration
    eps: float | None  # obs_noise
    c_obs: float | None  # obs_concentration (None when equal to c)
    mu: float  # mix
    reward: str
    parents: str
    nr: int  # reward parents
    rvals: tuple[float, ...]


def _checked(states: Any, obs: Any, max_parents: Any, actions: Any, values: Any, obs_values: Any,
             concentration: Any, obs_noise: Any, obs_concentration: Any, mix: Any, reward: Any, parents: Any,
             reward_parents: Any, reward_values: Any) -> _Params:
    """The parameters checked in this order (the first bad one is named), as :class:`_Params`."""
    n, k = _count("states", states, 1, MAX_VARIABLES), _count("obs", obs, 1, MAX_VARIABLES)
    m = _count("max_parents", max_parents, 1, MAX_VARIABLES + 1)
    n_act = _count("actions", actions, 1, MAX_VALUES)
    cards, ocards = _cards("values", values, n), _cards("obs_values", obs_values, k)
    c = _positive("concentration", concentration)
    eps = None if obs_noise is None else _fraction("obs_noise", obs_noise)
    c_obs = None if obs_concentration is None else _positive("obs_concentration", obs_concentration)
    if c_obs == c:
        c_obs = None  # the same as leaving it out
    if eps is not None and c_obs is not None:
        raise ValueError("random DDN: obs_noise and obs_concentration exclude each other (obs_noise replaces "
                         "the Dirichlet rows of the observations)")
    mu = _fraction("mix", mix)
    reward, parents = _choice("reward", reward), _choice("parents", parents)
    nr = _reward_parents(reward_parents, m, n)
    return _Params(n=n, k=k, m=m, n_act=n_act, cards=cards, ocards=ocards, c=c, eps=eps, c_obs=c_obs, mu=mu,
                   reward=reward, parents=parents, nr=nr, rvals=_reward_values(reward_values))


def _reward_parents(x: Any, m: int, n: int) -> int:
    nr = min(2, m, n) if x is None else _count("reward_parents", x, 0)
    if nr > min(m, n):
        raise ValueError(f"random DDN: reward_parents must be at most min(max_parents, states) = {min(m, n)}, got {nr}")
    return nr


def _reward_values(x: Any) -> tuple[float, ...]:
    rvals = tuple(float(v) for v in x)
    if not rvals or len(set(rvals)) != len(rvals):
        raise ValueError(f"random DDN: reward_values must be distinct numbers, got {x!r}")
    return rvals


def _names(p: _Params) -> tuple[list[str], list[str], dict[str, int]]:
    """The slice-t states, the observations and every variable's number of values."""
    S = [f"s{i}" for i in range(p.n)]
    card = dict(zip(S, p.cards))
    card.update({f"{s}'": p.cards[i] for i, s in enumerate(S)})
    card["action"] = p.n_act
    obs_names = [f"o{j}" for j in range(p.k)]
    card.update(zip(obs_names, p.ocards))
    return S, obs_names, card


def _how_many(gen: np.random.Generator, p: _Params, top: int, least: int) -> int:
    return top if p.parents == "max" else int(gen.integers(least, top + 1))


def _draw_parents(gen: np.random.Generator, p: _Params, S: list[str], obs_names: list[str]) -> dict[str, list[str]]:
    """The parents of every next state, observation and the reward, drawn in that order."""
    par: dict[str, list[str]] = {}
    for s in S:
        pool = [x for x in S if x != s] + ["action"]
        extra = _how_many(gen, p, min(p.m - 1, len(pool)), 0)
        pick = sorted(gen.choice(len(pool), size=extra, replace=False).tolist())
        chosen = {s} | {pool[j] for j in pick}
        par[f"{s}'"] = [x for x in S if x in chosen] + (["action"] if "action" in chosen else [])
    for o in obs_names:
        cnt = _how_many(gen, p, min(p.m, p.n), 1)
        pick = sorted(gen.choice(p.n, size=cnt, replace=False).tolist())
        par[o] = [f"{S[j]}'" for j in pick]
    pick = sorted(gen.choice(p.n, size=p.nr, replace=False).tolist())
    par["reward"] = [S[j] for j in pick] + ["action"]
    return par


def _check_sizes(par: dict[str, list[str]], card: dict[str, int], n_rewards: int) -> None:
    """Bound every CPT before drawing any."""
    for v, ps in par.items():
        size = math.prod(card[x] for x in ps) * (n_rewards if v == "reward" else card[v])
        if size > MAX_CPT_ENTRIES:
            raise ValueError(
                f"random DDN: the CPT of {v!r} (parents {ps}) would have {size:.3g} entries, above the limit of "
                f"{MAX_CPT_ENTRIES} ({8 * size / 2**30:.3g} GiB of floats); use fewer values or max_parents")


def _draw_cpts(gen: np.random.Generator, p: _Params, par: dict[str, list[str]],
               card: dict[str, int]) -> dict[str, np.ndarray]:
    """The default CPTs: Dirichlet(c) rows, or one-hot rewards with ``reward="deterministic"``."""
    cpts: dict[str, np.ndarray] = {}
    d_reward = len(p.rvals)
    for v, ps in par.items():
        shape = tuple(card[x] for x in ps)
        if v == "reward" and p.reward == "deterministic":
            cpts[v] = np.eye(d_reward)[gen.integers(0, d_reward, size=shape)]
        else:
            d = d_reward if v == "reward" else card[v]
            cpts[v] = gen.dirichlet(np.full(d, p.c), size=shape)
    return cpts


def _apply_knobs(gen: np.random.Generator, p: _Params, par: dict[str, list[str]], card: dict[str, int],
                 cpts: dict[str, np.ndarray], S: list[str], obs_names: list[str]) -> None:
    """The knobs: drawn after every default draw, so that the other CPTs are those without the knob."""
    for o in obs_names if p.eps is not None or p.c_obs is not None else ():
        shape, d = tuple(card[x] for x in par[o]), card[o]
        if p.eps is not None:
            cpts[o] = (1.0 - p.eps) * np.eye(d)[gen.integers(0, d, size=shape)] + p.eps / d
        else:
            cpts[o] = gen.dirichlet(np.full(d, p.c_obs), size=shape)
    if p.mu > 0:
        for s in S:
            cpts[f"{s}'"] = (1.0 - p.mu) * cpts[f"{s}'"] + p.mu / card[s]


def _label(p: _Params, seed: RngLike, values: Any, obs_values: Any, reward_parents: Any, discount: Any) -> str:
    """The canonical spec of the network (``reward_values`` appended when not the default)."""
    spec = spec_string(
        states=p.n, obs=p.k, max_parents=p.m, seed=int(seed) if isinstance(seed, (int, np.integer)) else "rng",
        values=values if isinstance(values, int) else p.cards,
        obs_values=obs_values if isinstance(obs_values, int) else p.ocards, actions=p.n_act, concentration=p.c,
        reward_parents=reward_parents, reward=p.reward, parents=p.parents, discount=discount, obs_noise=p.eps,
        obs_concentration=p.c_obs, mix=p.mu)
    return spec + ("" if p.rvals == _REWARD_VALUES else f",reward_values={list(p.rvals)}".replace(" ", ""))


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
    p = _checked(states, obs, max_parents, actions, values, obs_values, concentration, obs_noise,
                 obs_concentration, mix, reward, parents, reward_parents, reward_values)
    gen = as_generator(seed)
    S, obs_names, card = _names(p)
    par = _draw_parents(gen, p, S, obs_names)
    _check_sizes(par, card, len(p.rvals))
    cpts = _draw_cpts(gen, p, par, card)
    _apply_knobs(gen, p, par, card, cpts, S, obs_names)
    return {
        "name": name if name is not None else _label(p, seed, values, obs_values, reward_parents, discount),
        "states": {s: list(range(card[s])) for s in S},
        "actions": {"action": [f"a{i}" for i in range(p.n_act)]},
        "observations": {o: list(range(card[o])) for o in obs_names},
        "rewards": {"reward": list(p.rvals)},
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
