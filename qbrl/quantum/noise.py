"""Noisy execution: parameterised Aer noise models, fake IBM devices, a noise calibration, TVD.

- :func:`noisy_backend` — an Aer ``SamplerV2`` (:class:`NoisySampler`) whose simulator carries a
  ``NoiseModel``: depolarising errors on the two-qubit (``cx``) and one-qubit (``sx``, ``x``)
  basis gates and a symmetric readout error; ``rz`` is virtual and error-free, as on IBM devices.
  Or, with ``device="kingston"``, Aer built from a fake IBM device (``AerSimulator.from_backend``,
  the ``ibm`` extra), whose circuits are routed and transpiled to the device's target.
  Either is usable wherever a backend is (``sample_many``, the planner, the CLI's ``--noise``).
- :class:`NoiseCalibration` — a global-depolarising model of a noisy backend for one problem:
  the fidelity F_k = F_B·F_G^k of B·G^k from the gate counts and error rates, the readout error,
  and from these the predicted acceptance and a bound on the posterior error of accepted samples
  for every k (the documented calibration the ``noise-aware`` schedule plans with; docs/noise.md).
- :func:`total_variation`, :func:`empirical_distribution` — the posterior-error estimator.
- :func:`measure_k` — acceptance, TVD of accepted samples and queries per accepted sample of a
  fixed Grover power on a backend (the per-k measurement of ``scripts/bench_noise.py``).

Error convention: ``error_2q`` and ``error_1q`` are *average gate errors* (1 − average gate
fidelity, the number IBM reports per gate); a d-dimensional depolarising channel with that error
has parameter λ = error · d/(d − 1) (ρ → (1 − λ)ρ + λ I/d). ``readout`` is the probability that a
measured bit is read flipped (both directions).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from qiskit_aer.primitives import SamplerV2 as AerSamplerV2

from ..compile import belief_update_template
from ..exact import belief_update
from ..model import DynamicDecisionNetwork
from ..rng import RngLike
from .costs import acceptance_probability

__all__ = [
    "NoiseSpec",
    "NoisySampler",
    "NoiseCalibration",
    "KPoint",
    "noisy_backend",
    "fake_device",
    "fake_devices",
    "parse_noise",
    "backend_from_noise",
    "noisy_options",
    "calibrate",
    "depolarizing_parameter",
    "empirical_distribution",
    "total_variation",
    "measure_k",
    "ONE_QUBIT_NOISY",
]

ONE_QUBIT_NOISY = ("sx", "x")  # one-qubit basis gates that carry error_1q (rz is virtual)
TWO_QUBIT = ("cx",)


def depolarizing_parameter(error: float, n_qubits: int) -> float:
    """λ of the depolarising channel whose average gate error is ``error``: error·d/(d−1)."""
    d = 2**n_qubits
    return float(error) * d / (d - 1)


@dataclass(frozen=True)
class NoiseSpec:
    """Parameters of the depolarising + readout noise model (average gate errors, readout flip)."""

    error_2q: float = 0.0
    error_1q: float = 0.0
    readout: float = 0.0

    def __post_init__(self):
        for name, v, top in (("error_2q", self.error_2q, 0.75), ("error_1q", self.error_1q, 0.5),
                             ("readout", self.readout, 0.5)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and 0 <= v <= top):
                raise ValueError(f"{name} must be in [0, {top}], got {v!r}")

    @classmethod
    def device_like(cls, error_2q: float) -> NoiseSpec:
        """One knob: error_1q = error_2q/10, readout = 5·error_2q (capped at 0.5), the ratios of
        IBM Heron devices (2q ≈ 2e-3, 1q ≈ 2e-4, readout ≈ 1 %)."""
        return cls(error_2q=error_2q, error_1q=error_2q / 10, readout=min(0.5, 5 * error_2q))

    @property
    def is_ideal(self) -> bool:
        return self.error_2q == self.error_1q == self.readout == 0

    @property
    def label(self) -> str:
        return f"noise(e2={self.error_2q:g},e1={self.error_1q:g},ro={self.readout:g})"

    def noise_model(self):
        """The Aer ``NoiseModel``: depolarising on cx (2q) and sx, x (1q), readout on every qubit."""
        from qiskit_aer.noise import NoiseModel, ReadoutError, depolarizing_error

        nm = NoiseModel(basis_gates=["cx", "rz", "sx", "x"])
        if self.error_2q > 0:
            nm.add_all_qubit_quantum_error(depolarizing_error(depolarizing_parameter(self.error_2q, 2), 2),
                                           list(TWO_QUBIT))
        if self.error_1q > 0:
            nm.add_all_qubit_quantum_error(depolarizing_error(depolarizing_parameter(self.error_1q, 1), 1),
                                           list(ONE_QUBIT_NOISY))
        if self.readout > 0:
            r = self.readout
            nm.add_all_qubit_readout_error(ReadoutError([[1 - r, r], [r, 1 - r]]))
        return nm


class NoisySampler(AerSamplerV2):
    """An Aer ``SamplerV2`` with a noise model, built with ``seed=None`` (qbrl seeds every job).

    ``qbrl_target`` is the transpile target its circuits need (None: the default basis
    cx, rz, sx, x; a fake device: the device itself, so circuits are routed); ``qbrl_label`` names
    it in :class:`qbrl.stats.SamplingStats`; ``noise`` is the :class:`NoiseSpec` or the device.
    """

    qbrl_target: Any = None
    qbrl_label: str = "aer+noise"
    noise: Any = None


def noisy_backend(*, error_2q: float = 0.0, error_1q: float = 0.0, readout: float = 0.0,
                  device: str | None = None, spec: NoiseSpec | None = None) -> NoisySampler:
    """A noisy Aer sampler: the parameterised model, or the fake IBM ``device`` named.

    >>> b = noisy_backend(error_2q=2e-3, error_1q=2e-4, readout=1e-2)
    >>> b.qbrl_label, b.qbrl_target is None
    ('aer+noise(e2=0.002,e1=0.0002,ro=0.01)', True)
    """
    if device is not None:
        if spec is not None or error_2q or error_1q or readout:
            raise ValueError("give either device= or the error parameters, not both")
        fake = fake_device(device)
        s = NoisySampler.from_backend(fake)
        s.qbrl_target, s.qbrl_label, s.noise = fake, f"aer+{fake.name}", fake
        return s
    spec = spec if spec is not None else NoiseSpec(error_2q, error_1q, readout)
    s = NoisySampler(options={"backend_options": {"noise_model": spec.noise_model()}} if not spec.is_ideal else None)
    s.qbrl_label, s.noise = f"aer+{spec.label}", spec
    return s


def fake_device(name: str):
    """The fake IBM device ``name`` ("kingston", "fake_kingston", "FakeKingston"); needs the
    ``ibm`` extra (``pip install 'qbrl[ibm]'``)."""
    try:
        from qiskit_ibm_runtime import fake_provider
    except ImportError as exc:
        raise ImportError(f"fake device {name!r} needs qiskit-ibm-runtime: pip install 'qbrl[ibm]'") from exc
    stem = name.strip()
    if stem.lower().startswith("fake"):
        stem = stem[4:].lstrip("_-")
    stem = stem[:1].upper() + stem[1:].lower()
    for cand in (f"Fake{stem}", f"Fake{stem}V2"):
        cls = getattr(fake_provider, cand, None)
        if cls is not None:
            return cls()
    known = sorted(n[4:].lower().removesuffix("v2") for n in dir(fake_provider)
                   if n.startswith("Fake") and n[4:5].isupper() and "Provider" not in n)
    raise ValueError(f"unknown fake device {name!r}; known: {', '.join(known)}")


def fake_devices(family: str | None = None, revision: Any = None) -> list[dict]:
    """The fake IBM devices of qiskit-ibm-runtime, newest first (by the real device's
    ``online_date``), read from each one's configuration file without building it: ``name``
    (``FakeAachen``), ``backend_name`` (``ibm_aachen``), ``family`` and ``revision`` (the
    configuration's ``processor_type``: "Heron" "3", "Nighthawk" "1", ...), ``num_qubits`` and
    ``online_date``. ``family`` / ``revision`` filter (case-insensitive). Needs the ``ibm`` extra."""
    import json
    import os

    try:
        from qiskit_ibm_runtime import fake_provider
        from qiskit_ibm_runtime.fake_provider.fake_backend import FakeBackendV2
    except ImportError as exc:
        raise ImportError("fake devices need qiskit-ibm-runtime: pip install 'qbrl[ibm]'") from exc
    out = []
    for name in sorted(dir(fake_provider)):
        cls = getattr(fake_provider, name)
        if not (isinstance(cls, type) and issubclass(cls, FakeBackendV2) and cls is not FakeBackendV2):
            continue
        path = os.path.join(getattr(cls, "dirname", ""), getattr(cls, "conf_filename", "") or "")
        if not os.path.isfile(path):
            continue
        with open(path) as fh:
            conf = json.load(fh)
        pt = conf.get("processor_type") or {}
        out.append({"name": name, "backend_name": conf.get("backend_name"), "family": pt.get("family"),
                    "revision": None if pt.get("revision") is None else str(pt.get("revision")),
                    "num_qubits": conf.get("n_qubits"), "online_date": conf.get("online_date")})
    if family is not None:
        out = [d for d in out if (d["family"] or "").lower() == str(family).lower()]
    if revision is not None:
        out = [d for d in out if d["revision"] == str(revision)]
    return sorted(out, key=lambda d: (d["online_date"] or "", d["name"]), reverse=True)


def parse_noise(text: str) -> NoiseSpec | str:
    """The CLI's ``--noise`` value: ``e2=2e-3,e1=2e-4,ro=0.01`` (any subset), a bare number
    (``2e-3``: :meth:`NoiseSpec.device_like`), or a fake device name (``kingston``).

    >>> parse_noise("e2=2e-3,ro=0.01")
    NoiseSpec(error_2q=0.002, error_1q=0.0, readout=0.01)
    >>> parse_noise("2e-3").readout
    0.01
    >>> parse_noise("fake_kingston")
    'fake_kingston'
    """
    text = text.strip()
    try:
        number = float(text)
    except ValueError:
        number = None
    if number is not None:  # a number is a two-qubit error, never a device name
        try:
            return NoiseSpec.device_like(number)
        except ValueError as exc:
            raise ValueError(f"--noise {text!r}: a bare number is a two-qubit error rate; {exc}") from None
    if "=" not in text:
        if not text or not text.replace("_", "").replace("-", "").isalnum():
            raise ValueError(f"--noise {text!r}: give e2=..,e1=..,ro=.., a two-qubit error, or a fake device name")
        return text
    keys = {"e2": "error_2q", "error_2q": "error_2q", "e1": "error_1q", "error_1q": "error_1q",
            "ro": "readout", "readout": "readout"}
    kw = {}
    for part in text.split(","):
        k, _, v = part.partition("=")
        if k.strip() not in keys:
            raise ValueError(f"--noise: unknown key {k.strip()!r}; use e2, e1, ro")
        try:
            kw[keys[k.strip()]] = float(v)
        except ValueError:
            raise ValueError(f"--noise: {k.strip()}={v!r} is not a number") from None
    return NoiseSpec(**kw)


def backend_from_noise(text: str) -> NoisySampler:
    """:func:`noisy_backend` from a ``--noise`` value (see :func:`parse_noise`)."""
    spec = parse_noise(text)
    return noisy_backend(device=spec) if isinstance(spec, str) else noisy_backend(spec=spec)


# --- calibration -----------------------------------------------------------------------------


@dataclass(frozen=True)
class NoiseCalibration:
    """Global-depolarising model of B·G^k on a noisy backend (docs/noise.md).

    The state before measurement is ρ_k = F_k |ψ_k⟩⟨ψ_k| + (1 − F_k) I/2^n with
    F_k = ``fidelity_b`` · ``fidelity_g``^k (the products of (1 − λ) over the gates of B and of
    one G). Each measured bit reads flipped with probability ``readout``. With s_k = sin²((2k+1)θ):

    - acceptance a_k = F_k [s_k (1−r)^{n_e} + (1 − s_k) r] + (1 − F_k) 2^{−n_e}
    - contamination ε_k = [F_k (1 − s_k) r + (1 − F_k) 2^{−n_e}] / a_k: the share of accepted
      shots that are not posterior samples (a depolarised shot, or a rejection read as accepted)
    - posterior-error bound TVD_k ≤ ε_k · ``mix_tvd`` + (1 − (1 − r)^{n_q}), where ``mix_tvd`` is
      a bound on the TVD of the contaminating law from the posterior (default 1 − 2^{−n_q}: the
      uniform law against a point mass) and the last term the readout flips of the query bits.
    """

    fidelity_b: float = 1.0
    fidelity_g: float = 1.0
    readout: float = 0.0
    evidence_bits: int = 1
    query_bits: int = 1
    mix_tvd: float | None = None
    label: str = "ideal"

    def __post_init__(self):
        for name in ("fidelity_b", "fidelity_g"):
            v = getattr(self, name)
            if not 0 < v <= 1:
                raise ValueError(f"{name} must be in (0, 1], got {v}")
        if not 0 <= self.readout <= 0.5:
            raise ValueError(f"readout must be in [0, 0.5], got {self.readout}")
        if self.evidence_bits < 1 or self.query_bits < 1:
            raise ValueError("evidence_bits and query_bits must be >= 1")

    @property
    def mix(self) -> float:
        return 1 - 2.0**-self.query_bits if self.mix_tvd is None else float(self.mix_tvd)

    def fidelity(self, k, fidelity_g: float | None = None):
        """F_k = F_B · F_G^k (``fidelity_g`` overrides the calibrated per-iteration fidelity)."""
        fg = self.fidelity_g if fidelity_g is None else fidelity_g
        return self.fidelity_b * fg ** np.asarray(k, dtype=float)

    def _parts(self, k, p, fidelity_g=None):
        s = acceptance_probability(k, p)
        f = self.fidelity(k, fidelity_g)
        r, ne = self.readout, self.evidence_bits
        good = f * s * (1 - r) ** ne
        bad = f * (1 - s) * r + (1 - f) * 2.0**-ne
        return good, bad

    def acceptance(self, k, p: float, fidelity_g: float | None = None):
        """Predicted acceptance a_k of the noisy backend at evidence probability p."""
        good, bad = self._parts(k, p, fidelity_g)
        return good + bad

    def contamination(self, k, p: float, fidelity_g: float | None = None):
        good, bad = self._parts(k, p, fidelity_g)
        return bad / (good + bad)

    def tvd_bound(self, k, p: float, fidelity_g: float | None = None):
        """Model bound on the TVD of accepted samples from the posterior at Grover power k."""
        return self.contamination(k, p, fidelity_g) * self.mix + (1 - (1 - self.readout) ** self.query_bits)

    def fit_fidelity_g(self, k: int, p: float, observed_acceptance: float) -> float:
        """The per-iteration fidelity that makes a_k equal ``observed_acceptance`` (online step).

        a_k is linear in F_k: a = F (b − c) + c with b = s(1−r)^{n_e} + (1−s) r, c = 2^{−n_e}.
        Returns the calibrated value where k = 0 or the observation is uninformative.
        """
        s = float(acceptance_probability(k, p))
        r, c = self.readout, 2.0**-self.evidence_bits
        b = s * (1 - r) ** self.evidence_bits + (1 - s) * r
        if k == 0 or abs(b - c) < 0.05:
            return self.fidelity_g
        f = (observed_acceptance - c) / (b - c)
        f = min(max(f, 1e-6), self.fidelity_b)
        return float(min(self.fidelity_g, (f / self.fidelity_b) ** (1 / k)))


def _gate_fidelity(ops: dict, spec: NoiseSpec) -> float:
    l2 = depolarizing_parameter(spec.error_2q, 2)
    l1 = depolarizing_parameter(spec.error_1q, 1)
    n2 = sum(int(ops.get(g, 0)) for g in ("cx", "cz", "ecr"))
    n1 = sum(int(ops.get(g, 0)) for g in ONE_QUBIT_NOISY)
    return (1 - l2) ** n2 * (1 - l1) ** n1


def _device_spec(fake) -> NoiseSpec:
    """Median two-qubit, sx and readout errors over a device target's calibration data (the
    median, not the mean: a few broken qubits or pairs report errors near 1)."""
    tgt = fake.target

    def mean_error(names):
        errs = [props.error for n in names if n in tgt.operation_names
                for props in tgt[n].values() if props is not None and props.error is not None]
        return float(np.median(errs)) if errs else 0.0

    return NoiseSpec(error_2q=min(0.75, mean_error(["cz", "ecr", "cx"])), error_1q=min(0.5, mean_error(["sx", "x"])),
                     readout=min(0.5, mean_error(["measure"])))


def calibrate(ddn: DynamicDecisionNetwork, noise: Any, *, opt: int = 1) -> NoiseCalibration:
    """The :class:`NoiseCalibration` of ``noise`` (a :class:`NoiseSpec`, a :func:`noisy_backend`
    or a fake device) for ``ddn``'s belief-update circuits.

    One calibration serves all of a problem's queries: it takes the largest gate counts of B and
    of one G over all (action, observation) templates, so its bound is conservative for the
    smaller ones. A fake device uses its median gate and readout errors and the routed circuits.
    """
    target = None
    if isinstance(noise, NoisySampler):
        target, noise = noise.qbrl_target, noise.noise
    if isinstance(noise, NoiseSpec):
        spec = noise
    elif hasattr(noise, "target") and hasattr(noise, "num_qubits"):
        spec, target = _device_spec(noise), noise
    else:
        raise TypeError(f"calibrate needs a NoiseSpec, a noisy_backend or a fake device, got {type(noise).__name__}")
    fb = fg = 1.0
    ne = nq = 1
    for a in range(len(ddn.action_labels)):
        for o in range(len(ddn.observation_labels)):
            tpl = belief_update_template(ddn, a, o)
            r0 = tpl.resources("BG^k", k=0, target=target, opt=opt).ops
            r1 = tpl.resources("BG^k", k=1, target=target, opt=opt).ops
            g_ops = {n: max(0, r1.get(n, 0) - r0.get(n, 0)) for n in set(r0) | set(r1)}
            fb = min(fb, _gate_fidelity(r0, spec))
            fg = min(fg, _gate_fidelity(g_ops, spec))
            ne = max(ne, len(tpl.evidence_qubits))
            nq = max(nq, len(tpl.layout.qubits_of(ddn.next_states)))
    label = getattr(target, "name", None) or spec.label
    return NoiseCalibration(fidelity_b=max(fb, 1e-12), fidelity_g=max(fg, 1e-12), readout=spec.readout,
                            evidence_bits=ne, query_bits=nq, label=f"{ddn.name}@{label}")


# --- posterior error -------------------------------------------------------------------------


def empirical_distribution(samples: np.ndarray, shape: Sequence[int]) -> np.ndarray:
    """Relative frequencies of ``samples`` ``(n, len(shape))`` over the joint of ``shape``."""
    samples = np.asarray(samples, dtype=np.int64)
    size = int(np.prod(shape))
    if samples.size == 0:
        return np.full(size, np.nan).reshape(shape)
    idx = np.ravel_multi_index(tuple(samples.T), tuple(shape))
    return (np.bincount(idx, minlength=size) / len(samples)).reshape(shape)


def total_variation(p: Any, q: Any) -> float:
    """TVD(p, q) = ½ Σ |p − q| over two distributions of the same shape.

    >>> total_variation([0.75, 0.25], [0.5, 0.5])
    0.25
    """
    p, q = np.asarray(p, dtype=float).reshape(-1), np.asarray(q, dtype=float).reshape(-1)
    if p.shape != q.shape:
        raise ValueError(f"distributions of different sizes: {p.size} and {q.size}")
    return float(0.5 * np.abs(p - q).sum())


@dataclass(frozen=True)
class KPoint:
    """One fixed-k measurement on a backend: ``shots`` attempts of B·G^k."""

    k: int
    p: float
    shots: int
    accepted: int
    queries: int
    acceptance_ideal: float
    tvd: float  # TVD of the accepted samples' empirical law from the exact posterior (nan if none)

    @property
    def acceptance(self) -> float:
        return self.accepted / self.shots if self.shots else math.nan

    @property
    def queries_per_sample(self) -> float:
        return self.queries / self.accepted if self.accepted else math.inf


def measure_k(ddn: DynamicDecisionNetwork, belief: Any, action: Any, observation: Any, *, k: int, shots: int,
              backend: Any, rng: RngLike = None, target: Any = None, memory_limit: Any = None) -> KPoint:
    """Run ``shots`` attempts of B·G^k on ``backend`` and compare with the exact law
    (``memory_limit``: passed to ``sample_many``, see :mod:`qbrl.guards`)."""
    from .engine import BeliefQuery, sample_many

    q = BeliefQuery(ddn, belief, action, observation, budget=shots * (2 * k + 1))
    [(samples, st)] = sample_many([q], schedule=int(k), backend=backend, rng=rng, target=target,
                                  memory_limit=memory_limit)
    post = belief_update(ddn, q.belief, q.action, q.observation)
    emp = empirical_distribution(samples, ddn.state_shape)
    p = q.p_exact
    return KPoint(k=int(k), p=float(p), shots=st.shots, accepted=st.accepted, queries=st.queries,
                  acceptance_ideal=float(acceptance_probability(k, p)),
                  tvd=total_variation(emp, post) if st.accepted else math.nan)


def noisy_options(text: str, ddn: DynamicDecisionNetwork | None, *, backend: Any = "aer",
                  schedule: Any = "exponential") -> tuple[NoisySampler, Any]:
    """``(backend, schedule)`` for the CLI's ``--noise TEXT``: the noisy Aer sampler, and for
    ``schedule="noise-aware"`` that schedule calibrated for ``ddn`` on it. Input errors raise
    ``ValueError`` (a missing ``ibm`` extra included), so the CLI reports them in one line."""
    if backend != "aer":
        raise ValueError(f"--noise runs the circuits on a noisy Aer simulator; it cannot be combined with --backend {backend}")
    try:
        sampler = backend_from_noise(text)
    except ImportError as exc:
        raise ValueError(str(exc)) from None
    if schedule == "noise-aware" and ddn is not None:
        from .schedules import NoiseAware

        schedule = NoiseAware(calibration=calibrate(ddn, sampler))
    return sampler, schedule
