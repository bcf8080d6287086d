"""The exact polygon from the joint rows by the pairwise crossings of their boundary lines (a check).

A second, vectorised construction of :func:`impact.plan.polygon.clip.direct_polygon`'s polygon,
which tests compare with it; :func:`direct_polygon` also falls back on it for points, segments
and unbounded strips.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np

from impact.plan.polygon.rows import row_scale
from impact.plan.polygon.shape import (FEAS_TOL, JointRows, Polygon, drop_collinear, edge_codes, empty_polygon,
                                       halfplanes_of, order_ccw, rows_polygon)


def polygon_by_crossings(rows: JointRows) -> Polygon:
    """Exact polygon from the joint rows by their pairwise crossings (vectorised; a second construction).

    Rows whose normal is ``(+-1, 0)`` (the joint accelerations) reduce to the tightest two;
    the feasible pairwise crossings of the remaining boundary lines are the vertices (a
    feasible crossing of two non-parallel boundary lines cannot lie inside an edge).
    Tolerances are relative, on rows of unit norm with the axes scaled by the tightest
    single-row bounds on ``|zdd|`` and ``f``.
    """
    scale = row_scale(rows)
    unit = _unit_rows(rows, scale)
    if unit is None:  # a violated row without direction: nothing is feasible
        return empty_polygon()
    y = _feasible_crossings(*unit)
    if y.shape[0] == 0:
        return empty_polygon()
    y = _distinct_ccw(y)
    if y.shape[0] < 3:  # a point or a segment: keep every row, exact and safe
        return rows_polygon(y * scale, rows, "direct", _pair(scale))
    vertices = drop_collinear(y) * scale
    P, p = halfplanes_of(vertices)
    return Polygon(vertices, P, p, edge_codes(vertices, rows, scale), "crossings", 0.0, _pair(scale))


def _pair(scale: np.ndarray) -> tuple[float, float]:
    """The axis scales as the :attr:`Polygon.scale` tuple (NumPy floats, as computed)."""
    return (scale[0], scale[1])


def _unit_rows(rows: JointRows, scale: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The rows on scaled axes with unit normals, the vertical ones reduced to the tightest of each side.

    Rows whose normal is ``(+-1, 0)`` (the seven joints' accelerations, the Cartesian bound)
    can only bound ``zdd``: the tightest up and down are the only ones that may make a vertex.
    None when a row has no direction (its ``0 <= g`` is violated).
    """
    G, g = rows.G, rows.g
    vertical = G[:, 1] == 0.0
    Gs = G * scale
    norms = np.sqrt(np.einsum("ij,ij->i", Gs, Gs))
    if np.any(norms == 0):
        return None
    Gs, gs = Gs / norms[:, None], g / norms
    idx = np.flatnonzero(~vertical)
    if vertical.any():
        up, down = vertical & (Gs[:, 0] > 0), vertical & (Gs[:, 0] < 0)
        tight = [int(np.flatnonzero(side)[np.argmin(gs[side])]) for side in (up, down) if side.any()]
        idx = np.concatenate((idx, tight))
    return Gs[idx], gs[idx]


def _feasible_crossings(Gr: np.ndarray, gr: np.ndarray) -> np.ndarray:
    """The crossings of every two non-parallel boundary lines that satisfy all the rows (scaled units)."""
    i, j = _pairs(gr.size)
    det = Gr[i, 0] * Gr[j, 1] - Gr[i, 1] * Gr[j, 0]
    ok = np.abs(det) > 1e-12
    i, j, det = i[ok], j[ok], det[ok]
    y = np.column_stack([(gr[i] * Gr[j, 1] - gr[j] * Gr[i, 1]) / det, (Gr[i, 0] * gr[j] - Gr[j, 0] * gr[i]) / det])
    return y[np.all(y @ Gr.T - gr <= FEAS_TOL * np.maximum(1.0, np.abs(gr)), axis=1)]


def _distinct_ccw(y: np.ndarray) -> np.ndarray:
    """The crossings in CCW order, near-duplicates merged (several lines through one vertex)."""
    y = order_ccw(y)
    keep = np.ones(y.shape[0], dtype=bool)
    keep[1:] = np.max(np.abs(y[1:] - y[:-1]), axis=1) > 1e-9
    y = y[keep]
    if y.shape[0] > 1 and np.max(np.abs(y[-1] - y[0])) <= 1e-9:
        y = y[:-1]
    return y


@lru_cache(maxsize=64)
def _pairs(m: int) -> tuple[np.ndarray, np.ndarray]:
    """``np.triu_indices(m, 1)``, cached (read-only arrays, the same for every solve)."""
    i, j = np.triu_indices(m, 1)
    i.setflags(write=False)
    j.setflags(write=False)
    return i, j
