"""The ``--noise`` flag of ``qbrl run`` and ``qbrl compare``: what backend and schedule it means.

CLI glue on the public names of :mod:`qbrl.quantum` (the noisy Aer sampler of
:func:`qbrl.quantum.noise.backend_from_noise`, the calibrated
:class:`~qbrl.quantum.NoiseAware` schedule); Qiskit is imported when the flag is used.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from ..model import DynamicDecisionNetwork

__all__ = ["noisy_options"]


def noisy_options(text: str, ddn: DynamicDecisionNetwork | None, *, backend: Any = "aer",
                  schedule: Any = "exponential") -> tuple[Any, Any]:
    """``(backend, schedule)`` for the CLI's ``--noise TEXT``: the noisy Aer sampler, and for
    ``schedule="noise-aware"`` that schedule calibrated for ``ddn`` on it. Input errors raise
    ``ValueError`` (a missing ``ibm`` extra included), so the CLI reports them in one line."""
    if backend != "aer":
        raise ValueError(f"--noise runs the circuits on a noisy Aer simulator; it cannot be combined with --backend {backend}")
    from ..quantum.noise import backend_from_noise

    try:
        sampler = backend_from_noise(text)
    except ImportError as exc:
        raise ValueError(str(exc)) from None
    if schedule == "noise-aware" and ddn is not None:
        from ..quantum import NoiseAware, calibrate

        schedule = NoiseAware(calibration=calibrate(ddn, sampler))
    return sampler, schedule
