"""The lookup's cell arithmetic (``docs/table-format.md``, "Lookup"), shared by the scalar and vectorised paths.

Float32 operations in exactly the order of the C++ reader ``runtime/include/impact/table.hpp``: the
corners of a cell are ordered so that corner ``b``'s bit ``m - 1 - k`` selects the upper node along
interpolated axis ``k``, and the reduction runs over the last interpolated axis first.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def strides(shape: Sequence[int]) -> np.ndarray:
    """C-order strides (in elements) of an array of ``shape`` (int64)."""
    out = [1] * len(shape)
    for a in range(len(shape) - 2, -1, -1):
        out[a] = out[a + 1] * shape[a + 1]
    return np.array(out, dtype=np.int64)


def corner_offsets(axis_strides: np.ndarray, interp: Sequence[int]) -> np.ndarray:
    """Flat offsets of a cell's ``2**m`` corners from its lower corner, first interpolated axis most significant."""
    m = len(interp)
    bits = (np.arange(2 ** m)[:, None] >> np.arange(m - 1, -1, -1)[None, :]) & 1
    offsets: np.ndarray = (bits * axis_strides[list(interp)][None, :]).sum(axis=1).astype(np.int64)
    return offsets


def reduce_many(corners: np.ndarray, weights: dict[int, np.ndarray], interp: Sequence[int]) -> np.ndarray:
    """Multilinear reduction of (n, 2**m) float32 corners, last interpolated axis first."""
    n = corners.shape[0]
    one = np.float32(1.0)
    v = corners
    for a in reversed(interp):  # last interpolated axis first: pairs differ in the lowest bit
        t = weights[a][:, None]
        v = v.reshape(n, -1, 2)
        v = (one - t) * v[:, :, 0] + t * v[:, :, 1]
    out: np.ndarray = v[:, 0]
    return out


def reduce_one(corners: np.ndarray, ts: list[float]) -> np.float32:
    """Multilinear reduction of one cell's float32 corners (the scalar twin of :func:`reduce_many`)."""
    one = np.float32(1.0)
    v = list(corners)  # float32 scalars
    weights = list(np.array(ts, dtype=np.float32)) if ts else []
    for t in reversed(weights):  # last interpolated axis first: pairs differ in the lowest bit
        v = [(one - t) * v[i] + t * v[i + 1] for i in range(0, len(v), 2)]
    value: np.float32 = v[0]
    return value


def reduce_rows(corners: np.ndarray, ts: list[float]) -> np.ndarray:
    """:func:`reduce_one` of every column of (2**m, k) float32 corners at once (e.g. all joints of a posture)."""
    one = np.float32(1.0)
    v = corners
    for t in reversed(np.array(ts, dtype=np.float32)) if ts else ():
        v = (one - t) * v[0::2] + t * v[1::2]
    out: np.ndarray = v[0]
    return out


def cell_status(status: np.ndarray, interp: Sequence[int]) -> np.ndarray:
    """Per node, the largest status code over the cell whose lower corner it is (flat, uint8).

    Entries of nodes on an upper boundary (no cell above them) are never read.
    """
    cs = np.array(status, dtype=np.uint8, copy=True)
    for a in interp:
        lower: list[slice] = [slice(None)] * cs.ndim
        upper: list[slice] = [slice(None)] * cs.ndim
        lower[a], upper[a] = slice(0, -1), slice(1, None)
        cs[tuple(lower)] = np.maximum(cs[tuple(lower)], cs[tuple(upper)])
    return cs.reshape(-1)
