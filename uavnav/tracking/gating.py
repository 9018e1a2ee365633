"""Chi-square gate on the squared Mahalanobis distance of a detection from a track's prediction.

For a predicted measurement ẑ with innovation covariance S, a detection z lies in the gate when

    d² = (z − ẑ)ᵀ S⁻¹ (z − ẑ) ≤ γ,   γ = χ²⁻¹(P_G; n_z)

(Bar-Shalom & Fortmann 1988, §2.3); with P_G = 0.999 and n_z = 3, γ ≈ 16.3. The true detection of a
track falls outside its gate with probability 1 − P_G.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from scipy.stats import chi2

from uavnav.errors import TrackingError


class Gater(Protocol):
    """Scores detections against predicted measurements; +inf outside the gate."""

    def distances(self, predictions: Sequence[tuple[np.ndarray, np.ndarray]],
                  detections_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """-> (d² matrix (tracks × detections), ln det S per track)."""
        ...


@dataclass(frozen=True)
class ChiSquareGate:
    """Gate with probability ``gate_prob`` for ``dim_z``-dimensional measurements."""

    gate_prob: float = 0.999
    dim_z: int = 3

    def __post_init__(self) -> None:
        if not 0.0 < self.gate_prob < 1.0:
            raise TrackingError(f"gate_prob must be in (0, 1), got {self.gate_prob!r}")

    @property
    def threshold(self) -> float:
        """γ: the largest squared Mahalanobis distance inside the gate."""
        return float(chi2.ppf(self.gate_prob, self.dim_z))

    def distances(self, predictions: Sequence[tuple[np.ndarray, np.ndarray]],
                  detections_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        z = np.asarray(detections_m, dtype=float).reshape(-1, self.dim_z)
        d2 = np.full((len(predictions), len(z)), np.inf)
        logdet = np.zeros(len(predictions))
        gamma = self.threshold
        for i, (z_pred, s) in enumerate(predictions):
            # Cholesky once per track, then all detections at once: d² = |L⁻¹ (z − ẑ)|²
            chol = np.linalg.cholesky(s)
            y = np.linalg.solve(chol, (z - z_pred).T)
            row = np.einsum("ij,ij->j", y, y)
            d2[i] = np.where(row <= gamma, row, np.inf)
            logdet[i] = 2.0 * np.sum(np.log(np.diag(chol)))
        return d2, logdet
