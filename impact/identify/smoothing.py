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
    y = _interior(x, starts, ends)
    # edges: the quadratic through the piece's first or last seven samples
    left, right = _edges(x, starts, ends)
    y[starts[:, None] + np.arange(HALF)] = left
    y[ends[:, None] - HALF + np.arange(HALF)] = right
    return np.asarray(y)


def _interior(x: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """The centred filter where its whole window lies inside one piece (``starts``, ``ends``: the pieces of at
    least 7 samples), the samples as they are elsewhere (written into the filter's own output: no copy of x
    beside it)."""
    y = np.convolve(x, CENTRE, mode="same")
    inside = np.zeros(len(x) + 1, dtype=np.int32)  # pieces do not overlap: counts are 0 or 1
    np.add.at(inside, starts + HALF, 1)
    np.add.at(inside, ends - HALF, -1)
    outside = np.cumsum(inside[:-1], dtype=np.int32) == 0
    del inside
    np.copyto(y, x, where=outside)  # = x.copy() with y[interior] = full[interior]
    return y


def _edges(x: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each piece's first and last three samples: the quadratic through its first or last seven (one product
    over all the pieces)."""
    offsets = np.arange(WINDOW)
    return x[starts[:, None] + offsets] @ LEFT.T, x[ends[:, None] - WINDOW + offsets] @ RIGHT.T


def smooth_pieces_in_place(x: np.ndarray, splits: np.ndarray, chunk: int = 1 << 16) -> None:
    """``x[:] = smooth_pieces(x, splits)`` with the interior filtered a run of whole pieces of about ``chunk``
    samples at a time (each interior sample's window lies inside its piece: the same sums) and the edges
    by the one product over all the pieces that :func:`smooth_pieces` makes (taken before any sample
    changes): the same values, with temporaries one run long (tests/test_identify_lean.py)."""
    x = np.asarray(x)
    bounds = np.concatenate([[0], np.asarray(splits, dtype=int), [len(x)]])
    long_enough = bounds[1:] - bounds[:-1] >= WINDOW
    starts, ends = bounds[:-1][long_enough], bounds[1:][long_enough]
    if not len(starts):
        return
    left, right = _edges(x, starts, ends)
    lo = 0
    while lo < len(x):
        hi = int(bounds[min(int(np.searchsorted(bounds, lo + chunk, side="left")), len(bounds) - 1)])
        mine = (starts >= lo) & (ends <= hi)  # the long pieces of this run (none: nothing there changes)
        if mine.any():
            np.copyto(x[lo:hi], _interior(x[lo:hi], starts[mine] - lo, ends[mine] - lo))
        lo = hi
    x[starts[:, None] + np.arange(HALF)] = left
    x[ends[:, None] - HALF + np.arange(HALF)] = right
