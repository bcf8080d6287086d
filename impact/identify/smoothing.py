"""Zero-phase quadratic Savitzky-Golay smoothing over 7 samples, for many pieces at once.

The plain version is ``scipy.signal.savgol_filter(x, 7, 2)`` called on each piece
(mode ``interp``: the first and last three samples of a piece take the least-squares
quadratic through its first or last seven). One call costs about a millisecond of
overhead, and the delay scan smooths a few hundred contact windows several times, so
here every piece is done in a few whole-array operations: one convolution for the
interior samples, and two fixed 3x7 matrices for the edges. Pieces shorter than
seven samples are left as they are (as the caller did). ``tests/test_identify_smoothing.py``
checks it against scipy's filter piece by piece.
"""
from __future__ import annotations

import numpy as np

WINDOW = 7
HALF = WINDOW // 2
# the quadratic least-squares fit over 7 equally spaced samples, evaluated at the centre
CENTRE = np.array([-2.0, 3.0, 6.0, 7.0, 6.0, 3.0, -2.0]) / 21.0


def _edge_matrices() -> tuple[np.ndarray, np.ndarray]:
    """The fitted quadratic through 7 samples, evaluated at the first three and the last three."""
    x = np.arange(WINDOW, dtype=float)
    vander = np.stack([np.ones(WINDOW), x, x * x], axis=1)
    fit = np.linalg.pinv(vander)  # (3, 7): samples -> polynomial coefficients
    return vander[:HALF] @ fit, vander[WINDOW - HALF:] @ fit


LEFT, RIGHT = _edge_matrices()


def smooth_pieces(x: np.ndarray, splits: np.ndarray) -> np.ndarray:
    """``x`` smoothed within each piece ``np.split(range(len(x)), splits)`` (pieces under 7 samples kept)."""
    x = np.asarray(x, dtype=float)
    bounds = np.concatenate([[0], np.asarray(splits, dtype=int), [len(x)]])
    starts, ends = bounds[:-1], bounds[1:]
    long_enough = ends - starts >= WINDOW
    starts, ends = starts[long_enough], ends[long_enough]
    if not len(starts):
        return np.asarray(x.copy())
    # interior: the centred filter, used only where the whole window lies inside one piece; elsewhere
    # the samples as they are (written into the filter's own output: no copy of x beside it)
    y = np.convolve(x, CENTRE, mode="same")
    inside = np.zeros(len(x) + 1, dtype=np.int32)  # pieces do not overlap: counts are 0 or 1
    np.add.at(inside, starts + HALF, 1)
    np.add.at(inside, ends - HALF, -1)
    outside = np.cumsum(inside[:-1], dtype=np.int32) == 0
    del inside
    np.copyto(y, x, where=outside)  # = x.copy() with y[interior] = full[interior]
    del outside
    # edges: the quadratic through the piece's first or last seven samples
    offsets = np.arange(WINDOW)
    y[starts[:, None] + np.arange(HALF)] = x[starts[:, None] + offsets] @ LEFT.T
    y[ends[:, None] - HALF + np.arange(HALF)] = x[ends[:, None] - WINDOW + offsets] @ RIGHT.T
    return np.asarray(y)
