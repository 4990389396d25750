import numpy as np
import pytest

from thinkhead_native.build.pca import fit_pca
from thinkhead_native.errors import InputError


def test_recovers_a_low_rank_model(rng):
    basis = np.linalg.qr(rng.normal(size=(30, 3)))[0].T
    coeffs = rng.normal(size=(500, 3)) * np.array([5.0, 2.0, 1.0])
    x = coeffs @ basis + 7.0 + rng.normal(size=(500, 30)) * 1e-3
    m = fit_pca(x, share=0.99)
    assert m.basis.shape == (3, 30)
    np.testing.assert_allclose(m.basis @ m.basis.T, np.eye(3), atol=1e-5)
    # The same subspace (sample correlations may rotate the axes within it slightly).
    np.testing.assert_allclose(m.basis.T @ m.basis, basis.T @ basis, atol=1e-3)
    assert m.explained.sum() >= 0.99
    assert (np.diff(m.variance) <= 0).all()
    recon = m.project(x) @ m.basis + m.mean
    assert np.abs(recon - x).max() < 0.05


def test_keeps_fewest_pcs_reaching_the_share(rng):
    x = rng.normal(size=(400, 10)) * np.arange(10, 0, -1)
    m = fit_pca(x, share=0.9)
    cum = np.cumsum(m.variance) / m.total_variance
    assert cum[-1] >= 0.9 - 1e-9 and (len(cum) == 1 or cum[-2] < 0.9)


def test_refuses_degenerate_input():
    with pytest.raises(InputError, match="do not move"):
        fit_pca(np.ones((10, 6)))
    with pytest.raises(InputError, match="two frames"):
        fit_pca(np.ones((1, 6)))
