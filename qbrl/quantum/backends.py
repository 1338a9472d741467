"""Executors run one round of grouped attempts: each group is (template key, k, belief, shots).

- :class:`IdealExecutor` (``backend="ideal"``): no circuits. Acceptance per shot is
  Bernoulli(sin²((2k+1)θ)) with sin²θ the exact P(e); accepted values come from the exact
  conditional. The same distribution as executing the circuits; always labelled "ideal".
- :class:`CircuitExecutor`: binds each group's belief into the transpiled B·G^k template, sends
  all groups of a round as PUBs of ONE Sampler job, and decodes the register ``meas``.
  ``backend="aer"`` uses ``qiskit_aer.primitives.SamplerV2`` with a fresh ``seed_simulator`` per
  job drawn from the caller's rng, circuits transpiled to Aer's ``u, cx`` unless a target is given; ``"statevector"`` uses ``qiskit.primitives.StatevectorSampler``
  seeded with a spawned Generator; any other ``BaseSamplerV2`` is used as given.
"""

from __future__ import annotations

import numpy as np

from ..compile import belief_update_template
from ..compile.template import bitarray_ints
from ..exact import belief_update, evidence_probability
from ..rng import seed_int
from .costs import acceptance_probability

__all__ = ["Group", "IdealExecutor", "CircuitExecutor", "make_executor", "AER_BASIS"]

# Aer executes the circuits transpiled to its native u + cx (the same unitaries as the cx, rz, sx,
# x circuits that resources are reported in, with about half the instructions to simulate)
AER_BASIS = ("cx", "u")
SMALL_QUBITS = 16  # below this width Aer runs single-threaded unless threads= is given
PAD_ALL = 1024  # Aer rounds whose PUBs need at most this many shots run as one simulator call


class Group:
    """Attempts of one round that share (template, k, belief): one PUB with ``shots`` shots."""

    __slots__ = ("query", "k", "belief_key", "shots")

    def __init__(self, query, k: int, belief_key: bytes, shots: int):
        self.query, self.k, self.belief_key, self.shots = query, k, belief_key, shots


class IdealExecutor:
    """Exact-law sampling without circuits: the speed limit of the circuit path."""

    label = "ideal"
    needs_circuits = False

    def __init__(self, gen: np.random.Generator):
        self.gen = gen
        self._cache: dict = {}

    def _law(self, q, key):
        ck = (id(q.ddn), q.action, q.observation, key)
        if ck not in self._cache:
            p = evidence_probability(q.ddn, q.belief, q.action, q.observation)
            post = belief_update(q.ddn, q.belief, q.action, q.observation).reshape(-1) if p > 0 else None
            self._cache[ck] = (p, post)
        return self._cache[ck]

    def run(self, groups: list[Group]) -> list[tuple[np.ndarray, np.ndarray]]:
        out = []
        for g in groups:
            q = g.query
            p, post = self._law(q, g.belief_key)
            accept = self.gen.random(g.shots) < acceptance_probability(g.k, p)
            values = np.zeros((g.shots, len(q.ddn.next_states)), dtype=np.int64)
            n = int(accept.sum())
            if n:
                joint = self.gen.choice(post.size, size=n, p=post)
                values[accept] = np.stack(np.unravel_index(joint, q.ddn.state_shape), axis=1)
            out.append((accept, values))
        return out


class CircuitExecutor:
    """Runs the rounds' PUBs on a ``BaseSamplerV2``, one job per round."""

    needs_circuits = True

    def __init__(self, sampler, label: str, *, gen: np.random.Generator | None = None,
                 target=None, opt: int = 1, threads: int | None = None):
        self.sampler, self.label, self.gen, self.target, self.opt = sampler, label, gen, target, opt
        self.threads = threads
        self._params: dict = {}

    def _shots(self, needed: list[int]) -> list[int]:
        """Shots to request for PUBs that need ``needed``.

        Aer's SamplerV2 starts one simulation call per distinct shot count, so for Aer the counts
        are padded: to the round's largest when that is at most ``PAD_ALL`` (one call per round),
        else each to the next power of two (a handful of calls). Aer samples all shots of a PUB
        from one final statevector, so padding costs next to nothing; the extra outcomes are never
        read and are not counted in any statistic. Other samplers get exactly what they need.
        """
        if self.gen is None:
            return [int(n) for n in needed]
        top = max(needed)
        if top <= PAD_ALL:
            return [int(top)] * len(needed)
        return [1 << (int(n) - 1).bit_length() if n > 1 else 1 for n in needed]

    def _template(self, q):

        return belief_update_template(q.ddn, q.action, q.observation)

    def run(self, groups: list[Group]) -> list[tuple[np.ndarray, np.ndarray]]:
        pubs, tpls = [], []
        shots = self._shots([g.shots for g in groups])
        for g, n_shots in zip(groups, shots):
            tpl = self._template(g.query)
            circ = tpl.amplified(g.k, target=self.target, opt=self.opt)
            pk = (id(tpl), g.belief_key)
            if pk not in self._params:
                self._params[pk] = np.asarray(tpl.belief_parameter_values(g.query.belief), dtype=float)
            values = self._params[pk] if circ.num_parameters else None
            pubs.append((circ, values, n_shots))
            tpls.append(tpl)
        if self.gen is not None:  # Aer samplers: a fresh seed per job keeps rounds independent
            run = self.sampler.options.run_options
            run["seed_simulator"] = seed_int(self.gen)
            # Aer's threads only pay off on wide circuits; on small ones (and a busy machine)
            # OpenMP overhead makes a job 10x slower. threads= overrides.
            wide = max(c.num_qubits for c, _, _ in pubs) >= SMALL_QUBITS
            run["max_parallel_threads"] = self.threads if self.threads else (0 if wide else 1)
        try:
            result = self.sampler.run(pubs).result()
        except Exception as exc:  # surface backend failures with the circuits named
            names = sorted({f"{g.query.ddn.name}[a={g.query.action},o={g.query.observation},k={g.k}]" for g in groups})
            raise RuntimeError(f"{self.label} sampler job failed on circuits {names}: {exc}") from exc
        out = []
        for g, tpl, res in zip(groups, tpls, result):
            ints = bitarray_ints(res.data.meas)[: g.shots]  # padded shots are discarded unseen
            accept, vals = tpl.decode(ints)
            out.append((np.asarray(accept, dtype=bool), np.asarray(vals, dtype=np.int64)))
        return out


def make_executor(backend, gen: np.random.Generator, *, target=None, opt: int = 1, threads: int | None = None):
    """An executor for ``backend``: "aer", "ideal", "statevector", or a BaseSamplerV2 instance."""
    if isinstance(backend, (IdealExecutor, CircuitExecutor)):
        return backend
    if backend == "ideal":
        return IdealExecutor(gen)
    if backend == "aer":
        from qiskit_aer.primitives import SamplerV2

        tgt = list(AER_BASIS) if target is None else target
        return CircuitExecutor(SamplerV2(), "aer", gen=gen, target=tgt, opt=opt, threads=threads)
    if backend == "statevector":
        from qiskit.primitives import StatevectorSampler

        return CircuitExecutor(StatevectorSampler(seed=gen.spawn(1)[0]), "statevector", target=target, opt=opt)
    from qiskit.primitives import BaseSamplerV2, StatevectorSampler
    from qiskit_aer.primitives import SamplerV2 as AerSamplerV2

    if isinstance(backend, BaseSamplerV2):
        fixed = (isinstance(backend, AerSamplerV2) and backend.seed is not None) or (
            isinstance(backend, StatevectorSampler) and isinstance(backend.seed, (int, np.integer)))
        if fixed:
            raise ValueError(
                f"{type(backend).__name__} was built with a fixed integer seed: it would repeat the same "
                "random numbers in every job, so rounds would not be independent. Build it with seed=None "
                "(qbrl then seeds every Aer job from rng=) or, for StatevectorSampler, a numpy Generator"
            )
        gen_aer = gen if isinstance(backend, AerSamplerV2) else None
        # a sampler may carry its own transpile target and label (qbrl.quantum.noise.noisy_backend)
        target = getattr(backend, "qbrl_target", None) if target is None else target
        label = getattr(backend, "qbrl_label", type(backend).__name__)
        return CircuitExecutor(backend, label, gen=gen_aer, target=target, opt=opt, threads=threads)
    raise ValueError(
        f"unknown backend {backend!r}: use 'aer', 'ideal', 'statevector' or a qiskit BaseSamplerV2"
    )
