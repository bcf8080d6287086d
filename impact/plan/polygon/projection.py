"""The iterative projection of Bretl & Lall (2008), in its named steps.

1. :func:`initial_polygon`: four support LPs along ``+-zdd`` and ``+-f`` give the axis scales
   and a first inner polygon (up to four vertices, each with the directions that support it);
2. :func:`edge_gap`: between an edge of the inner polygon and the supporting lines through its
   ends lies a triangle that the true set may reach into; their sum is the outer-minus-inner area;
3. :func:`expand_edge`: the edge with the largest gap is probed by a support LP along its outward
   normal: the answer is a new vertex, or it confirms the edge as exact;
4. the stop rule: the summed gap is at most the tolerance, or enough vertices, or LPs, were spent.

All of it on axes scaled by the extent found in step 1, so m/s^2 and N weigh the same.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from impact.plan.polygon.shape import (JointRows, Polygon, drop_collinear, edge_codes, empty_polygon, halfplanes_of,
                                       rows_polygon)

Support = Callable[[np.ndarray], "np.ndarray | None"]  # w -> argmax w . x (original units), None if empty

_AXES = (np.array([1.0, 0.0]), np.array([0.0, 1.0]), np.array([-1.0, 0.0]), np.array([0.0, -1.0]))


@dataclass
class _Vertex:
    """A vertex of the inner polygon (scaled units) and the first and last directions it is known optimal for."""

    y: np.ndarray
    w_first: np.ndarray
    w_last: np.ndarray


def bretl_lall(support: Support, area_tol: float = 1e-6, max_vertices: int | None = None,
               max_queries: int = 200, rows: JointRows | None = None, point_tol: float = 1e-7) -> Polygon:
    """Iterative projection (Bretl & Lall 2008) of a bounded convex set onto the plane.

    ``support(w)`` returns the point maximising ``w . x`` (original units) or None.
    The axes are first scaled by the extent found along ``+-zdd`` and ``+-f``; then the
    edge of the inner polygon with the largest gap triangle (between the edge and the
    two supporting lines through its ends) is probed along its outward normal, until
    the summed gap is at most ``area_tol`` (scaled units, the bounding box has area 1),
    or ``max_vertices`` vertices are found. ``rows``, if given, names each edge's limit.
    ``point_tol`` (scaled units) is the LP accuracy: a new point closer than it to the
    edge's line confirms the edge; closer than it to a vertex, it is that vertex.
    """
    start = initial_polygon(support, point_tol)
    if start is None:
        return empty_polygon("bretl-lall")
    verts, scale = start
    queries = len(_AXES)
    total = 0.0
    while queries < max_queries:
        k = len(verts)
        if k < 2:
            total = 0.0
            break
        gaps = [edge_gap(verts[i], verts[(i + 1) % k]) for i in range(k)]
        total = float(np.sum(gaps))
        if total <= area_tol or (max_vertices is not None and k >= max_vertices):  # the stop rule
            break
        queries += 1
        if not expand_edge(verts, int(np.argmax(gaps)), support, scale, point_tol):
            break
    return _finish(verts, scale, total, queries, rows, point_tol)


def initial_polygon(support: Support, point_tol: float) -> tuple[list[_Vertex], np.ndarray] | None:
    """Step 1: the extreme points along ``+-zdd`` and ``+-f`` (CCW, merged when equal) and the axis scales.

    None when the set is empty.
    """
    found = []
    for w in _AXES:
        x = support(w)
        if x is None:
            return None
        found.append(x)
    F = np.array(found)
    scale = np.array([max(F[0, 0] - F[2, 0], 1e-9), max(F[1, 1] - F[3, 1], 1e-9)])
    verts: list[_Vertex] = []
    for x, w in zip(F, _AXES):
        ws = w * scale  # the same direction expressed on scaled axes: w.x = (w*scale).(x/scale)
        ws = ws / np.linalg.norm(ws)
        y = x / scale
        if verts and np.max(np.abs(verts[-1].y - y)) <= point_tol:
            verts[-1].w_last = ws
        else:
            verts.append(_Vertex(y, ws, ws))
    if len(verts) > 1 and np.max(np.abs(verts[-1].y - verts[0].y)) <= point_tol:
        verts[0].w_first = verts[-1].w_first
        verts.pop()
    return verts, scale


def edge_gap(a: _Vertex, b: _Vertex) -> float:
    """Step 2: the area between edge ``a -> b`` and the supporting lines through its ends (inf: unbounded)."""
    wa, wb = a.w_last, b.w_first
    Ab = np.array([wa, wb])
    det = np.linalg.det(Ab)
    if abs(det) < 1e-12:
        return 0.0 if float(np.dot(wa, wb)) > 0 else np.inf
    c = np.linalg.solve(Ab, np.array([wa @ a.y, wb @ b.y]))
    d1, d2 = b.y - a.y, c - a.y
    return float(0.5 * abs(d1[0] * d2[1] - d1[1] * d2[0]))


def expand_edge(verts: list[_Vertex], i: int, support: Support, scale: np.ndarray, point_tol: float) -> bool:
    """Step 3: probe edge ``i`` along its outward normal; insert the new vertex or mark the edge exact.

    False when the LP found nothing (the caller stops).
    """
    a, b = verts[i], verts[(i + 1) % len(verts)]
    d = b.y - a.y
    n_e = np.array([d[1], -d[0]])
    n_e /= np.linalg.norm(n_e)
    x = support(n_e / scale)
    if x is None:
        return False
    y = x / scale
    if n_e @ y <= n_e @ a.y + point_tol or min(np.max(np.abs(y - a.y)), np.max(np.abs(y - b.y))) <= point_tol:
        a.w_last = n_e  # the edge is exact: both ends are supported along its normal
        b.w_first = n_e
    else:
        verts.insert(i + 1, _Vertex(y, n_e, n_e))
    return True


def _finish(verts: list[_Vertex], scale: np.ndarray, total: float, queries: int, rows: JointRows | None,
            point_tol: float) -> Polygon:
    """The inner polygon in original units, each edge named by the joint row along it (when ``rows`` given)."""
    Y = np.array([v.y for v in verts])
    if Y.shape[0] >= 3:  # an LP with a whole edge optimal may return a point inside that edge
        Y = drop_collinear(Y, point_tol)
    vertices = Y * scale
    pair = (scale[0], scale[1])
    if vertices.shape[0] < 3:
        if rows is None:
            raise ValueError("a degenerate polygon needs the joint rows to be written as half-planes")
        return rows_polygon(vertices, rows, "bretl-lall", pair, queries)
    P, p = halfplanes_of(vertices)
    codes = edge_codes(vertices, rows, scale) if rows is not None else np.zeros(0, dtype=np.int64)
    return Polygon(vertices, P, p, codes, "bretl-lall", total, pair, queries)
