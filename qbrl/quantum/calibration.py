"""The noise calibration beside the cost law: a global-depolarising model of B·G^k on a noisy
backend (:class:`NoiseCalibration`), what the ``noise-aware`` schedule plans with (docs/noise.md).
Built for a problem by :func:`qbrl.quantum.noise.calibrate`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .costs import acceptance_probability

__all__ = ["NoiseCalibration"]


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
