"""The problem suites of the advantage map (:mod:`qbrl.experiments.advantage`): :data:`SUITES` by
name, the CI suite :data:`QUICK_SUITE`, and :func:`suite_problems` (names to problems)."""

from __future__ import annotations

from collections.abc import Iterable

__all__ = ["SUITES", "QUICK_SUITE", "suite_problems"]


def _cube(bits: int, noise: float, mix: float) -> str:
    return f"search:bits={bits},noise={noise},mix={mix}"


SUITES: dict[str, tuple[str, ...]] = {
    "bundled": ("tiger", "robot", "gridworld"),
    # the √ law: more sensor bits at full mixing (diffuse beliefs, 2^K nearly equiprobable observations)
    "size": tuple(_cube(k, 0.01, 1.0) for k in range(2, 12)),
    # the same with a noisy sensor: where likelihood weighting is strong
    "size-noisy": tuple(_cube(k, 0.1, 1.0) for k in (2, 4, 6, 8, 10)),
    # the 6-bit sensor, beliefs more or less diffuse (mix=1.0 is in "size")
    "mixing": tuple(_cube(6, 0.01, m) for m in (0.05, 0.2, 0.5, 0.8)),
    # informativeness: a noisier sensor at partial mixing (noise=0.01 is in "mixing")
    "noise": tuple(_cube(6, e, 0.5) for e in (0.0, 0.05, 0.15, 0.3)),
    "ring": ("search:layout=ring,cells=16,bits=4,noise=0.05,mix=0.5",
             "search:layout=ring,cells=64,bits=6,noise=0.05,mix=0.5"),
    "random": ("random:states=4,obs=4,max_parents=2,obs_noise=0.05,mix=0.5,seed=1",
               "random:states=5,obs=6,max_parents=2,obs_noise=0.05,mix=0.5,seed=2",
               "random:states=5,obs=6,max_parents=2,obs_noise=0.4,mix=0.5,seed=2",
               "random:states=6,obs=3,max_parents=2,obs_values=4,obs_concentration=0.1,seed=3"),
    # built to be hard for the classical baselines (qbrl.problems.hard): static bits read by a noisy
    # sensor, noisy parities of many bits, a needle with a rare hit; the last two of each are the largest
    "hard": ("static:bits=6,read=3,noise=0.05", "static:bits=7,read=4,noise=0.02,actions=7",
             "static:bits=6,read=5,noise=0.0,actions=6", "static:bits=7,read=5,noise=0.03,mix=0.01,actions=7",
             "static:bits=8,read=6,noise=0.0,actions=4", "static:bits=8,read=6,noise=0.01,actions=4",
             "parity:bits=6,obs=3,order=4,noise=0.05", "parity:bits=7,obs=4,order=5,noise=0.02,actions=3",
             "parity:bits=7,obs=5,order=4,noise=0.0,seed=1", "parity:bits=8,obs=6,order=4,noise=0.0,seed=1",
             "needle:bits=6,actions=8,detect=0.9,false_alarm=0.01,extra=2",
             "needle:bits=7,actions=16,detect=0.9,false_alarm=0.01,extra=3",
             "needle:bits=8,actions=32,detect=0.95,false_alarm=0.002"),
    # flat Cassandra POMDPs with many states and observations (the file format of the benchmarks)
    "sparse": ("sparse:states=30,observations=17,actions=3,seed=1",
               "sparse:states=60,observations=21,actions=3,seed=2",
               "sparse:states=100,observations=40,actions=3,successors=8,seed=3"),
}
QUICK_SUITE = ("tiger", _cube(3, 0.05, 1.0), _cube(5, 0.05, 1.0), _cube(4, 0.05, 0.3),
               "random:states=4,obs=4,max_parents=2,obs_noise=0.05,mix=0.5,seed=1", "static:bits=4,read=3,noise=0.0,actions=4")


def _every_suite() -> list[str]:
    return [p for s in SUITES.values() for p in s]


def _problems_of(name: str) -> list[str]:
    """The problems one name stands for: ``all``, ``quick``, a suite, else the problem itself."""
    if name == "all":
        return _every_suite()
    if name == "quick":
        return list(QUICK_SUITE)
    return list(SUITES.get(name, (name,)))


def suite_problems(names: Iterable[str], *, quick: bool = False) -> tuple[str, ...]:
    """The problems of the named suites (``all``: every suite; ``quick``: the CI suite); any other
    name is a problem itself (a bundled name, a ``.pomdp`` path or a family spec), each once."""
    out: list[str] = []
    for n in names:
        n = n.strip()
        if n:
            out.extend(p for p in _problems_of(n) if p not in out)
    if not out:
        out = list(QUICK_SUITE) if quick else _every_suite()
    return tuple(out)
