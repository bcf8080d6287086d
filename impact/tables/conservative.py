"""The conservative node rule: why a table's interpolant never exceeds its samples.

Plain multilinear interpolation of the optimum ``v_max`` at the grid nodes can
promise more speed than the real optimum between nodes (``v_max`` is not
concave over the workspace). The rule used here:

1. **Sample each cell.** Besides its ``2^d`` corners, each cell of the
   continuous axes is sampled at interior points of the *refined lattice* (the
   grid with the midpoint inserted between every pair of neighbouring nodes):
   ``interior = "centres"`` adds the cell centre (all ``d`` coordinates at a
   midpoint), ``"faces"`` adds the centres of the ``2 d`` faces as well (``d - 1``
   midpoint coordinates), ``"edges"`` the edge midpoints, ``"all"`` every refined
   point. Every sample is solved with the exact MPC.
2. **Cell minimum.** ``c(cell) = min`` over the cell's corners and sub-samples.
   A sample that failed (unreachable, singular) counts as 0.
3. **Node value.** ``v_safe(node) = min`` over the cells that touch the node.

Inside one cell, the multilinear interpolant is a convex combination of the
cell's corner values, and every corner's ``v_safe`` is at most ``c(cell)``, so
the interpolant never exceeds the cell's sampled minimum anywhere in the cell.
That bounds the lookup by the smallest *sampled* optimum of the cell; it is a
guarantee about the samples, not about the continuum between them, which is
what ``impact tables verify`` measures (and ``--certify`` covers with a margin).

Discrete axes (a list of materials) have no cells: each label is a separate
slice, never interpolated across.

Both minima are separable (the minimum over a box is the minimum along each
axis in turn), so they are computed with one pass per continuous axis.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from impact.tables.grid_spec import INTERIOR_LEVELS


def refined_shape(counts: Sequence[int], continuous: Sequence[bool]) -> tuple[int, ...]:
    """Shape of the refined lattice: ``2 n - 1`` points on continuous axes, ``n`` on discrete ones."""
    return tuple(2 * n - 1 if c else n for n, c in zip(counts, continuous, strict=True))


def allowed_odd_counts(level: str, d: int) -> frozenset[int]:
    """Numbers of midpoint coordinates a sample may have (0 = a node) for an interior level."""
    if level not in INTERIOR_LEVELS:
        raise ValueError(f"unknown interior level {level!r}")
    extra = {"none": 0, "centres": 1, "faces": 2, "edges": 3, "all": d + 1}[level]
    return frozenset({0} | {d - j for j in range(min(extra, d + 1)) if d - j >= 0})


def odd_count(shape: Sequence[int], continuous: Sequence[bool]) -> np.ndarray:
    """For every refined-lattice point, how many of its continuous coordinates are midpoints."""
    total = np.zeros(tuple(shape), dtype=np.int16)
    for axis, (n, c) in enumerate(zip(shape, continuous, strict=True)):
        if not c:
            continue
        odd = (np.arange(n) % 2).astype(np.int16)
        view = [1] * len(shape)
        view[axis] = n
        total = total + odd.reshape(view)
    return total


def sample_mask(counts: Sequence[int], continuous: Sequence[bool], level: str) -> np.ndarray:
    """Boolean mask over the refined lattice: the points to solve (nodes and sub-samples)."""
    shape = refined_shape(counts, continuous)
    allowed = allowed_odd_counts(level, sum(bool(c) for c in continuous))
    return np.isin(odd_count(shape, continuous), sorted(allowed))


def cell_minimum(refined: np.ndarray, continuous: Sequence[bool]) -> np.ndarray:
    """Minimum of each cell over its refined points (unsolved points must hold +inf).

    Cell ``i`` of a continuous axis spans refined indices ``2i, 2i+1, 2i+2``.
    The result has ``n - 1`` entries per continuous axis and ``n`` per discrete one.
    """
    out = np.asarray(refined, dtype=float)
    for axis, c in enumerate(continuous):
        if not c:
            continue
        a = np.moveaxis(out, axis, 0)
        a = np.minimum(np.minimum(a[0:-2:2], a[1:-1:2]), a[2::2])
        out = np.moveaxis(a, 0, axis)
    return out


def node_minimum(cells: np.ndarray, continuous: Sequence[bool]) -> np.ndarray:
    """Each node's minimum over the cells that touch it (one or two per continuous axis)."""
    out = np.asarray(cells, dtype=float)
    for axis, c in enumerate(continuous):
        if not c:
            continue
        a = np.moveaxis(out, axis, 0)
        inf = np.full((1,) + a.shape[1:], np.inf)
        left = np.concatenate([inf, a])  # cell to the left of node j is j - 1
        right = np.concatenate([a, inf])  # cell to the right of node j is j
        out = np.moveaxis(np.minimum(left, right), 0, axis)
    return out


def conservative_nodes(refined: np.ndarray, continuous: Sequence[bool]) -> np.ndarray:
    """``v_safe`` at every node from solved values on the refined lattice (+inf where not solved)."""
    return node_minimum(cell_minimum(refined, continuous), continuous)


def nodes_of(refined: np.ndarray, continuous: Sequence[bool]) -> np.ndarray:
    """The node values of a refined-lattice array (every other point on continuous axes)."""
    index = tuple(slice(None, None, 2) if c else slice(None) for c in continuous)
    return np.asarray(refined)[index]


def round_down_float32(values: np.ndarray) -> np.ndarray:
    """float32 values that never exceed the float64 inputs (a plain cast may round up)."""
    v64 = np.asarray(values, dtype=np.float64)
    v32 = v64.astype(np.float32)
    up = v32.astype(np.float64) > v64
    v32[up] = np.nextafter(v32[up], np.float32(-np.inf))
    return v32
