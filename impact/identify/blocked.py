"""Reductions over a whole stream's ``(N, 3)`` force in blocks of rows, so that no temporary as large
as the stream is made (``x`` an array, or a force made as its slices are read:
:mod:`impact.identify.force_rows`); each gives the same bits as the whole-array expression it replaces
(``tests/test_identify_blocked.py`` compares them with it).

numpy reduces a C-ordered ``(N, 3)`` array along axis 0 row after row, so a sum carried from block
to block (the running sum stacked on top of the next block) adds in the same order as ``x.sum(0)``.
"""
from __future__ import annotations

from collections.abc import Callable

import numpy as np

from impact.identify.force_rows import Rows

BLOCK_ROWS = 1 << 16  # rows per block: 1.5 MiB of (., 3) float64


def row_norms(x: Rows, offset: np.ndarray | None = None) -> np.ndarray:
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


def _masked_sum(x: Rows, mask: np.ndarray, centre: np.ndarray | None,
                norms: list[np.ndarray] | None = None) -> np.ndarray:
    """``((x[mask] - centre) ** 2).sum(axis=0)`` (``x[mask].sum(axis=0)`` without a centre), by blocks
    (``norms``: each block's selected rows' norms appended, = ``row_norms(x[mask])`` in pieces)."""
    acc: np.ndarray | None = None
    for i in range(0, len(x), BLOCK_ROWS):
        block = x[i:i + BLOCK_ROWS][mask[i:i + BLOCK_ROWS]]
        if not len(block):
            continue
        if norms is not None:
            norms.append(row_norms(block))
        if centre is not None:
            block = block - centre
            np.multiply(block, block, out=block)
        if acc is None:
            acc = np.add.reduce(block, axis=0)
        else:
            acc = np.add.reduce(np.concatenate([acc[None], block]), axis=0)
    return acc if acc is not None else np.zeros(x.shape[1:])


def masked_mean(x: Rows, mask: np.ndarray, norms: list[np.ndarray] | None = None) -> np.ndarray:
    """``x[mask].mean(axis=0)`` (at least one row selected); ``norms``: the selected rows' norms appended
    in pieces on the way (the same pass over ``x``)."""
    return np.asarray(_masked_sum(x, mask, None, norms) / np.count_nonzero(mask))


def masked_std(x: Rows, mask: np.ndarray, mean: np.ndarray | None = None) -> np.ndarray:
    """``x[mask].std(axis=0)``: numpy's steps (mean, squared deviations summed, divided, root), by blocks
    (``mean``: :func:`masked_mean` of the same rows, already taken: the same value, one pass fewer)."""
    count = np.count_nonzero(mask)
    if mean is None:
        mean = _masked_sum(x, mask, None) / count
    return np.asarray(np.sqrt(_masked_sum(x, mask, mean) / count))


def sorted_groups(groups: np.ndarray, block: int = BLOCK_ROWS) -> bool:
    """``bool(np.all(np.diff(groups) >= 0))`` (each group one run, in order), one block at a time."""
    for i in range(0, max(len(groups) - 1, 0), block):
        part = groups[i:i + block + 1]  # the block and the next one's first value
        if not bool(np.all(part[1:] >= part[:-1])):
            return False
    return True


def _group_blocks(groups: np.ndarray, block: int) -> list[tuple[int, int]]:
    """Row ranges of about ``block`` rows cut where the (sorted) group changes: no group in two of them."""
    out, i, n = [], 0, len(groups)
    while i < n:
        j = min(i + block, n)
        if j < n:
            g = groups[j]
            cut = i + int(np.searchsorted(groups[i:j], g, side="left"))  # where group g starts
            j = cut if cut > i else i + int(np.searchsorted(groups[i:], g, side="right"))  # or past a long group
        out.append((i, j))
        i = j
    return out


def group_sums(groups: np.ndarray, n_groups: int, weights: list[np.ndarray] | None = None,
               block: int = BLOCK_ROWS) -> list[np.ndarray]:
    """``np.bincount(groups, weights=w, minlength=n_groups)`` for each of ``weights`` (the counts without),
    for sorted ``groups``, one range of whole groups at a time: each group's sum is the one bincount adds in
    order from zero, in the one range holding it (other ranges add exact zeros, and a sum from +0 is never
    -0), so the same bits, with the index cast and the weights' copies one range long (a strided column)."""
    cols = weights if weights is not None else [None]
    out = [np.zeros(n_groups) if w is not None else np.zeros(n_groups, dtype=np.intp) for w in cols]
    for i, j in _group_blocks(groups, block):
        g = groups[i:j]
        for acc, w in zip(out, cols):
            acc += np.bincount(g, weights=None if w is None else w[i:j], minlength=n_groups)
    return out


def pairwise_sum(part: Callable[[int, int], np.ndarray], lo: int, hi: int, leaf: int = BLOCK_ROWS) -> float:
    """``np.add.reduce`` of a 1-D float64 array ``x`` (``part(a, b)``: ``x[a:b]``, contiguous) of which a block
    at a time exists: numpy adds a contiguous array pairwise, halving it (the first half's length rounded
    down to a multiple of 8) down to 128 values; the same halving is done here down to ``leaf`` values, each
    leaf numpy's own sum of that stretch: the same additions in the same order."""
    n = hi - lo
    if n <= leaf:
        return float(np.add.reduce(part(lo, hi)))
    half = n // 2
    half -= half % 8
    return pairwise_sum(part, lo, lo + half, leaf) + pairwise_sum(part, lo + half, hi, leaf)


def std(x: np.ndarray, leaf: int = BLOCK_ROWS) -> float:
    """``float(np.std(x))`` of a 1-D float64 array by numpy's steps (mean, squared deviations summed, divided,
    root) with the deviations one block at a time (:func:`pairwise_sum`): the same bits."""
    n = len(x)
    mean = np.float64(pairwise_sum(lambda a, b: x[a:b], 0, n, leaf)) / n

    def squares(a: int, b: int) -> np.ndarray:
        d = np.asarray(x[a:b] - mean)
        return np.asarray(np.multiply(d, d, out=d))
    return float(np.sqrt(np.float64(pairwise_sum(squares, 0, n, leaf)) / n))
