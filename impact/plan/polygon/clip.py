"""The exact polygon from the joint rows by clipping a box (the planner's construction, eqs. 12-13).

Three steps: the vertical rows (joint and Cartesian accelerations) and ``f >= 0`` give a strip
``[zdd_lo, zdd_hi] x [f_lo, .)`` (:func:`_strip`); a top ``F`` above any force the rows allow over
it closes the box (:func:`_box_top`); the box is clipped by every other row in turn
(Sutherland-Hodgman on a convex polygon, :func:`_clip`), each edge keeping the limit that made it.
Plain Python floats: on ~15 rows this is several times faster than array code.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from impact.plan.polygon.crossings import polygon_by_crossings
from impact.plan.polygon.shape import JointRows, Polygon, empty_polygon

Row = tuple[float, float, float, int]  # a, b, g, code of the half-plane a zdd + b f <= g
Point = tuple[float, float]


class _Strip(NamedTuple):
    """The bounds the axis-aligned rows give, and the rows left to clip with (a tuple: made on every solve)."""

    lo: float
    hi: float
    lo_code: int
    hi_code: int
    f_lo: float
    f_lo_code: int
    others: list[Row]

    @property
    def bounded(self) -> bool:
        return math.isfinite(self.lo) and math.isfinite(self.hi) and math.isfinite(self.f_lo)


def direct_polygon(rows: JointRows) -> Polygon:
    """Exact polygon from the joint rows (valid for ``qdd0 = 0``, and any ``qdd0`` in the null space).

    The strip's box ``[zdd_lo, zdd_hi] x [f_lo, F]`` is clipped by every other row (module
    docstring). Points, segments and unbounded strips go to :func:`polygon_by_crossings`,
    which tests also compare this with (and with the Bretl-Lall projection).
    """
    strip = _strip(rows)
    if strip is None:
        return empty_polygon()
    if not strip.bounded or strip.lo > strip.hi:
        return empty_polygon() if strip.lo > strip.hi else polygon_by_crossings(rows)
    lo, hi, f_lo = strip.lo, strip.hi, strip.f_lo
    width = max(abs(lo), abs(hi), 1e-12)
    f_top = _box_top(strip.others, width)
    if not math.isfinite(f_top):
        return polygon_by_crossings(rows)
    if f_top < f_lo:
        return empty_polygon()
    f_top = f_top + 0.5 * (f_top - f_lo) + 1.0  # pushed up so that the rows cut it away
    V: list[Point] = [(lo, f_lo), (hi, f_lo), (hi, f_top), (lo, f_top)]
    L = [strip.f_lo_code, strip.hi_code, 0, strip.lo_code]  # edge k joins V[k] and V[k+1]
    for row in _cutting_box(strip.others, lo, hi, f_lo, f_top, width):
        V, L = _clip(V, L, row, width, f_top)
        if len(V) < 3:
            break
    if len(V) < 3:
        return polygon_by_crossings(rows)  # a point, a segment or nothing: the careful path decides
    return _polygon_of(V, L, lo, hi, f_lo)


def _strip(rows: JointRows) -> _Strip | None:
    """Sort the rows: ``zdd`` bounds, the ``f`` lower bound, the rest. None if a constant row fails."""
    G, g, codes = rows.lists if rows.lists is not None else (rows.G.tolist(), rows.g.tolist(), rows.codes.tolist())
    lo, hi, lo_code, hi_code = -math.inf, math.inf, 0, 0
    f_lo, f_lo_code = -math.inf, 0
    others = []
    for (a, b), gi, ci in zip(G, g, codes):
        if b == 0.0:
            if a > 0.0 and gi / a < hi:
                hi, hi_code = gi / a, ci
            elif a < 0.0 and gi / a > lo:
                lo, lo_code = gi / a, ci
            elif a == 0.0 and gi < 0.0:
                return None
        elif a == 0.0 and b < 0.0 and gi / b > f_lo:
            f_lo, f_lo_code = gi / b, ci
        else:
            others.append((a, b, gi, ci))
    return _Strip(lo, hi, lo_code, hi_code, f_lo, f_lo_code, others)


def _box_top(others: list[Row], width: float) -> float:
    """The smallest upper bound on ``f`` that one row gives over the strip ``|zdd| <= width`` (inf: none)."""
    f_top = math.inf
    for a, b, gi, _ in others:
        if b > 0.0:
            f_top = min(f_top, (gi + abs(a) * width) / b)
    return f_top


def _clip(V: list[Point], L: list[int], row: Row, width: float, f_top: float) -> tuple[list[Point], list[int]]:
    """One Sutherland-Hodgman step: the convex polygon ``V`` (edge limits ``L``) cut by ``a zdd + b f <= g``."""
    a, b, gi, ci = row
    tol = 1e-12 * (abs(gi) + abs(a) * width + abs(b) * f_top)
    d = [a * x + b * y - gi for x, y in V]
    if max(d) <= tol:
        return V, L
    k = len(V)
    NV: list[Point] = []
    NL: list[int] = []
    for i in range(k):
        j = (i + 1) % k
        di, dj = d[i], d[j]
        if di <= tol:
            NV.append(V[i])
            NL.append(L[i])
            if dj > tol and di < -tol:
                t = di / (di - dj)
                NV.append((V[i][0] + t * (V[j][0] - V[i][0]), V[i][1] + t * (V[j][1] - V[i][1])))
                NL.append(ci)
            elif dj > tol:  # V[i] on the line: the clipped boundary leaves from here
                NL[-1] = ci
        elif dj < -tol:
            t = di / (di - dj)
            NV.append((V[i][0] + t * (V[j][0] - V[i][0]), V[i][1] + t * (V[j][1] - V[i][1])))
            NL.append(L[i])
    return NV, NL


def _polygon_of(V: list[Point], L: list[int], lo: float, hi: float, f_lo: float) -> Polygon:
    """The clipped box as a :class:`Polygon`, zero-length edges dropped, axes scaled by its extent."""
    scale = (max(hi - lo, 1e-9), max(max(y for _, y in V) - f_lo, 1e-9))
    P = _edge_normals(V)
    keep = [math.hypot(a / scale[1], b / scale[0]) > 1e-12 for a, b in P]
    if not all(keep):
        V, L = [v for v, kk in zip(V, keep) if kk], [c for c, kk in zip(L, keep) if kk]
        P = _edge_normals(V)
    # half-planes of the CCW polygon: outward normal (dy, -dx) of edge a -> b, offset P . a
    p = [a * x + b * y for (a, b), (x, y) in zip(P, V)]
    return Polygon(np.array(V), np.array(P), np.array(p), np.array(L, dtype=np.int64), "direct", 0.0, scale)


def _edge_normals(V: list[Point]) -> list[Point]:
    """Outward normals ``(dy, -dx)`` of the edges ``V[k] -> V[k+1]`` of a CCW polygon (plain floats)."""
    return [(y1 - y0, -(x1 - x0)) for (x0, y0), (x1, y1) in zip(V, V[1:] + V[:1])]


def _cutting_box(others: list[Row], lo: float, hi: float, f_lo: float, f_top: float, width: float) -> list[Row]:
    """The rows (in their order) that may cut the box ``[lo, hi] x [f_lo, f_top]``, by one cheap test each.

    A row whose largest residual over the box corners is at most half the clipping tolerance of
    :func:`_clip` cannot cut any polygon inside the box (clipped vertices stay in it up to
    round-off far below that margin), so the clipping loop would skip it anyway.
    """
    return [(a, b, g, c) for a, b, g, c in others  # largest residual over the corners vs half the tolerance
            if max(a * lo, a * hi) + max(b * f_lo, b * f_top) - g > 0.5e-12 * (abs(g) + abs(a) * width + abs(b) * f_top)]
