"""Reductions over a whole stream's ``(N, 3)`` force in blocks of rows, so that no temporary as large
as the stream is made; each gives the same bits as the whole-array expression it replaces
(``tests/test_identify_blocked.py`` compares them with it).

numpy reduces a C-ordered ``(N, 3)`` array along axis 0 row after row, so a sum carried from block
to block (the running sum stacked on top of the next block) adds in the same order as ``x.sum(0)``.
"""
from __future__ import annotations

import numpy as np

BLOCK_ROWS = 1 << 16  # rows per block: 1.5 MiB of (., 3) float64


def row_norms(x: np.ndarray, offset: np.ndarray | None = None) -> np.ndarray:
    """``np.linalg.norm(x - offset, axis=1)``, one block of rows at a time."""
    out = np.empty(len(x))
    for i in range(0, len(x), BLOCK_ROWS):
        block = x[i:i + BLOCK_ROWS]
        out[i:i + BLOCK_ROWS] = np.linalg.norm(block if offset is None else block - offset, axis=1)
    return out


def largest_finite_abs(a: np.ndarray) -> float:
    """``abs(where(isfinite(a), a, 0)).max()`` (0 when nothing is finite), one block of rows at a time."""
    top = 0.0
    for i in range(0, len(a), BLOCK_ROWS):
        block = a[i:i + BLOCK_ROWS]
        finite = np.isfinite(block)
        if finite.any():
            top = max(top, float(np.abs(np.where(finite, block, 0.0)).max()))
    return top


def _masked_sum(x: np.ndarray, mask: np.ndarray, centre: np.ndarray | None) -> np.ndarray:
    """``((x[mask] - centre) ** 2).sum(axis=0)`` (``x[mask].sum(axis=0)`` without a centre), by blocks."""
    acc: np.ndarray | None = None
    for i in range(0, len(x), BLOCK_ROWS):
        block = x[i:i + BLOCK_ROWS][mask[i:i + BLOCK_ROWS]]
        if not len(block):
            continue
        if centre is not None:
            block = block - centre
            np.multiply(block, block, out=block)
        if acc is None:
            acc = np.add.reduce(block, axis=0)
        else:
            acc = np.add.reduce(np.concatenate([acc[None], block]), axis=0)
    return acc if acc is not None else np.zeros(x.shape[1:])


def masked_mean(x: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """``x[mask].mean(axis=0)`` (at least one row selected)."""
    return np.asarray(_masked_sum(x, mask, None) / np.count_nonzero(mask))


def masked_std(x: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """``x[mask].std(axis=0)``: numpy's steps (mean, squared deviations summed, divided, root), by blocks."""
    count = np.count_nonzero(mask)
    mean = _masked_sum(x, mask, None) / count
    return np.asarray(np.sqrt(_masked_sum(x, mask, mean) / count))
