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
from dataclasses import dataclass
from typing import Any

import numpy as np
from qiskit_aer.primitives import SamplerV2 as AerSamplerV2

from ..compile import belief_update_template
from ..model import DynamicDecisionNetwork
from .calibration import NoiseCalibration
from .measure import KPoint, empirical_distribution, measure_k, total_variation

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
    try:
        from qiskit_ibm_runtime import fake_provider
        from qiskit_ibm_runtime.fake_provider.fake_backend import FakeBackendV2
    except ImportError as exc:
        raise ImportError("fake devices need qiskit-ibm-runtime: pip install 'qbrl[ibm]'") from exc
    classes = [(name, getattr(fake_provider, name)) for name in sorted(dir(fake_provider))]
    rows = [_device_row(name, cls) for name, cls in classes
            if isinstance(cls, type) and issubclass(cls, FakeBackendV2) and cls is not FakeBackendV2]
    out = [d for d in rows if d is not None and _matches(d, family, revision)]
    return sorted(out, key=lambda d: (d["online_date"] or "", d["name"]), reverse=True)


def _matches(row: dict, family: str | None, revision: Any) -> bool:
    if family is not None and (row["family"] or "").lower() != str(family).lower():
        return False
    return revision is None or row["revision"] == str(revision)


def _device_row(name: str, cls: type) -> dict | None:
    """One fake device's row of :func:`fake_devices`, from its configuration file (None: no file)."""
    import json
    import os

    path = os.path.join(getattr(cls, "dirname", ""), getattr(cls, "conf_filename", "") or "")
    if not os.path.isfile(path):
        return None
    with open(path) as fh:
        conf = json.load(fh)
    pt = conf.get("processor_type") or {}
    revision = pt.get("revision")
    return {"name": name, "backend_name": conf.get("backend_name"), "family": pt.get("family"),
            "revision": None if revision is None else str(revision),
            "num_qubits": conf.get("n_qubits"), "online_date": conf.get("online_date")}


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
