"""PCA of face points: the mean face and the principal axes that cover a share of the variance."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError


@dataclass
class PCAModel:
    mean: np.ndarray        # (D,) float32
    basis: np.ndarray       # (K, D) float32, orthonormal rows, by decreasing variance
    variance: np.ndarray    # (K,) float32, variance along each axis
    total_variance: float   # the data's total variance (all D axes)

    @property
    def explained(self) -> np.ndarray:
        return self.variance / self.total_variance

    def project(self, x: np.ndarray) -> np.ndarray:
        return ((np.asarray(x, np.float64) - self.mean) @ self.basis.T).astype(np.float32)


def fit_pca(frames: np.ndarray, share: float = 0.99, max_pcs: int | None = None) -> PCAModel:
    """PCA of `frames` (N, D); keeps the fewest PCs whose variance reaches `share`."""
    x = np.asarray(frames, np.float64)
    if x.ndim != 2 or x.shape[0] < 2:
        raise InputError(f"PCA needs at least two frames of flattened points, got shape {x.shape}")
    if not 0 < share <= 1:
        raise InputError(f"variance share must be in (0, 1], got {share}")
    mean = x.mean(0)
    xc = x - mean
    # Eigen-decomposition of the D x D covariance: D (<= 1404) is far smaller than N.
    cov = xc.T @ xc / (len(x) - 1)
    var, vec = np.linalg.eigh(cov)
    order = np.argsort(var)[::-1]
    var, vec = np.clip(var[order], 0, None), vec[:, order]
    total = float(var.sum())
    if total <= 0:
        raise InputError("the face points do not move: PCA has no variance to explain")
    k = int(np.searchsorted(np.cumsum(var) / total, share - 1e-12) + 1)
    if max_pcs:
        k = min(k, max_pcs)
    basis = vec[:, :k].T
    # A deterministic sign: each axis points so that its largest component is positive.
    signs = np.sign(basis[np.arange(k), np.abs(basis).argmax(1)])
    basis *= signs[:, None]
    return PCAModel(mean.astype(np.float32), basis.astype(np.float32), var[:k].astype(np.float32), total)
