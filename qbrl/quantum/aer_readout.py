"""Readout calibration for :mod:`qbrl.quantum.mitigation` (M3, ``mthree``; the ``mitigation``
extra): an ``M3Mitigation`` calibrated with M3's own circuits on a seeded Aer simulator that
carries the backend's noise model, or from the exact readout matrices of that Aer noise model.
See :mod:`qbrl.quantum.mitigation`'s docstring ("Calibration"); the names here are also
importable from there.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from contextlib import contextmanager

import numpy as np

from ..rng import RngLike, as_generator, seed_int

__all__ = ["INSTALL", "readout_matrices", "readout_mitigator"]

INSTALL = "pip install 'qbrl[mitigation]'"


def _mthree():
    try:
        import mthree
    except ImportError as exc:
        raise ImportError(f"readout mitigation needs mthree (M3): {INSTALL}") from exc
    return mthree


def _noise_source(backend):
    """``(kind, object)``: ("spec", NoiseSpec) | ("device", fake backend) | ("simulator", AerSimulator)
    | ("backend", other BackendV2) for what ``backend`` is."""
    from qiskit_aer import AerSimulator
    from qiskit_aer.primitives import SamplerV2 as AerSamplerV2

    from .noise import NoiseSpec

    noise = getattr(backend, "noise", None)
    if isinstance(backend, AerSamplerV2):
        if isinstance(noise, NoiseSpec):
            return "spec", noise
        if noise is not None and hasattr(noise, "target"):
            return "device", noise
        return "simulator", backend._backend  # a user's Aer SamplerV2: its simulator carries the noise model
    if isinstance(backend, NoiseSpec):
        return "spec", backend
    if isinstance(backend, AerSimulator):
        return "simulator", backend
    if hasattr(backend, "target") and hasattr(backend, "num_qubits"):
        if type(backend).__module__.startswith("qiskit_ibm_runtime.fake_provider"):
            return "device", backend
        return "backend", backend
    raise TypeError(f"readout calibration needs a noisy_backend, a NoiseSpec, an AerSimulator or a backend, "
                    f"got {type(backend).__name__}")


@contextmanager
def _calibration_system(backend, kind, obj, seed: int):
    """The backend M3 runs its calibration circuits on, seeded with ``seed`` for the duration: the
    simulator of an Aer ``SamplerV2`` (its noise model, already built) or an ``AerSimulator``
    (their ``seed_simulator`` option is restored afterwards), a fresh Aer model of a fake device or
    of a ``NoiseSpec``, or any other backend as is (unseeded)."""
    from qiskit_aer import AerSimulator
    from qiskit_aer.primitives import SamplerV2 as AerSamplerV2

    if isinstance(backend, AerSamplerV2) or kind == "simulator":
        sim = backend._backend if isinstance(backend, AerSamplerV2) else obj
        old = getattr(sim.options, "seed_simulator", None)
        sim.set_options(seed_simulator=seed)
        try:
            yield sim
        finally:
            sim.set_options(seed_simulator=old)
    elif kind == "spec":
        yield AerSimulator(noise_model=obj.noise_model(), seed_simulator=seed)
    elif kind == "device":
        yield AerSimulator.from_backend(obj, seed_simulator=seed)
    else:
        yield obj


def readout_matrices(backend, qubits: Sequence[int]) -> dict[int, np.ndarray]:
    """Exact readout matrices ``M[measured, prepared]`` of ``qubits`` in ``backend``'s Aer noise model
    (a :func:`~qbrl.quantum.noise.noisy_backend`, a ``NoiseSpec``, an ``AerSimulator`` with a noise
    model, or a fake device: ``AerSimulator.from_backend``'s model); identity where none."""
    from qiskit_aer import AerSimulator
    from qiskit_aer.primitives import SamplerV2 as AerSamplerV2

    kind, obj = _noise_source(backend)
    if isinstance(backend, AerSamplerV2):
        nm = backend._backend.options.noise_model
    elif kind == "spec":
        nm = obj.noise_model()
    elif kind == "device":
        nm = AerSimulator.from_backend(obj).options.noise_model
    elif kind == "simulator":
        nm = obj.options.noise_model
    else:
        raise ValueError(f"{type(obj).__name__} has no Aer noise model to read; use calibration='shots'")
    default, local = np.eye(2), {}
    if nm is not None:
        for e in nm.to_dict().get("errors", []):
            if e.get("type") != "roerror":
                continue
            m = np.asarray(e["probabilities"], dtype=float).T  # Aer: rows prepared; M3: columns prepared
            if "gate_qubits" in e:
                for qs in e["gate_qubits"]:
                    if len(qs) == 1:
                        local[int(qs[0])] = m
            else:
                default = m
    return {int(q): local.get(int(q), default) for q in qubits}


def readout_mitigator(backend, qubits: Sequence[int], *, calibration: str = "shots", shots: int = 10_000,
                      rng: RngLike = None):
    """An ``mthree.M3Mitigation`` calibrated on ``qubits`` (the measured physical qubits) of
    ``backend``'s readout (see the module docstring for ``calibration`` = "shots" | "model").

    ``backend``: a :func:`~qbrl.quantum.noise.noisy_backend` (its noise model or fake device), a
    ``NoiseSpec``, an ``AerSimulator`` or a fake device (calibrated on a seeded Aer copy), or any
    other ``BackendV2`` (M3 runs its circuits on it, unseeded)."""
    mthree = _mthree()
    qubits = sorted({int(q) for q in qubits})
    if not qubits:
        raise ValueError("no qubits to calibrate")
    kind, obj = _noise_source(backend)
    if calibration == "model":
        mats = readout_matrices(backend, qubits)
        mit = mthree.M3Mitigation()
        cals: list = [None] * (max(qubits) + 1)
        for q, m in mats.items():
            cals[q] = np.asarray(m, dtype=np.float32)
        mit.cals_from_matrices(cals)
        mit.cal_method = "model"
        return mit
    if calibration != "shots":
        raise ValueError(f"calibration must be 'shots' or 'model', got {calibration!r}")
    if not (isinstance(shots, (int, np.integer)) and shots >= 1):
        raise ValueError(f"shots must be a positive int, got {shots!r}")
    with _calibration_system(backend, kind, obj, seed_int(as_generator(rng))) as system:
        mit = mthree.M3Mitigation(system)
        with warnings.catch_warnings():  # Aer ignores M3's hardware run options (rep_delay, job_tags)
            warnings.simplefilter("ignore")
            mit.cals_from_system(qubits, shots=int(shots), method="independent", async_cal=False)
    return mit
