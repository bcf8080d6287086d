"""The piecewise Savitzky-Golay smoother of the delay scan against scipy's filter, piece by piece."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import savgol_filter

from impact.identify.smoothing import smooth_pieces


def _reference(x: np.ndarray, splits: np.ndarray) -> np.ndarray:
    y = x.copy()
    for piece in np.split(np.arange(len(x)), splits):
        if len(piece) >= 7:
            y[piece] = savgol_filter(x[piece], 7, 2)
    return y


@pytest.mark.parametrize("seed", range(6))
def test_equals_scipy_savgol_on_every_piece(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(50, 3000))
    t = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, n))
    x = 0.02 * np.sin(7.0 * t) + rng.normal(0.0, 1e-4, n) + (seed - 3) * 0.5
    splits = np.unique(rng.integers(1, n, int(rng.integers(0, 40))))  # pieces of 1 sample and more
    mine, ref = smooth_pieces(x, splits), _reference(x, splits)
    scale = np.max(np.abs(x))
    assert np.max(np.abs(mine - ref)) <= 1e-13 * scale
    short = [p for p in np.split(np.arange(n), splits) if len(p) < 7]
    for piece in short:
        assert np.array_equal(mine[piece], x[piece])  # left as they are


def test_a_quadratic_passes_unchanged() -> None:
    """The filter keeps polynomials of degree 2 exactly (closed form), edges included."""
    t = np.linspace(0.0, 1.0, 40)
    x = 3.0 - 2.0 * t + 5.0 * t * t
    assert np.allclose(smooth_pieces(x, np.array([11, 25])), x, rtol=0, atol=1e-12)
