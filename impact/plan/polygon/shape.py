"""The types of the contact-space polygon (eqs. 12-13) and the geometry both constructions share.

:class:`JointRows` holds the limits as half-planes over ``x = (zdd, f)``; :class:`Polygon`
the feasible set as counter-clockwise vertices and half-planes ``P x <= p``, each edge
naming the joint limit that made it.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from impact.plan.binding import Binding, LimitSource, decode

FEAS_TOL = 1e-9  # scaled units: rows have unit norm on axes of unit extent

# (G, g, codes) of JointRows as Python lists: [(a, b), ...], [g, ...], [code, ...]
RowLists = tuple[list[tuple[float, float]], list[float], list[int]]


@dataclass(frozen=True)
class JointRows:
    """The joint limits as half-planes ``G x <= g`` over ``x = (zdd, f)``, one source per row."""

    G: np.ndarray  # (m, 2)
    g: np.ndarray  # (m,)
    codes: np.ndarray  # (m,) int: impact.plan.binding.encode of each row's limit
    lists: RowLists | None = field(default=None, compare=False, repr=False)  # (G, g, codes) as lists, if made

    @property
    def sources(self) -> tuple[LimitSource, ...]:
        return tuple(decode(c) for c in self.codes)


@dataclass(frozen=True)
class Polygon:
    """Feasible ``(zdd [m/s^2], f [N])`` pairs: vertices (CCW) and half-planes ``P x <= p``."""

    vertices: np.ndarray  # (k, 2)
    P: np.ndarray  # (e, 2)
    p: np.ndarray  # (e,)
    codes: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))  # limit of each half-plane
    method: str = "direct"
    area_gap: float = 0.0  # outer minus inner area on scaled axes (0: exact)
    scale: tuple[float, float] = (1.0, 1.0)  # (m/s^2, N) used to scale the axes
    queries: int = 0  # LPs solved (Bretl-Lall)

    @property
    def sources(self) -> tuple[LimitSource, ...]:
        """The joint limit behind each half-plane (decoded from :attr:`codes`)."""
        if self.codes.shape[0] != self.P.shape[0]:
            return (LimitSource(Binding.NONE),) * int(self.P.shape[0])
        return tuple(decode(c) for c in self.codes)

    @property
    def empty(self) -> bool:
        return int(self.vertices.shape[0]) == 0

    @property
    def n_edges(self) -> int:
        return int(self.P.shape[0])

    def contains(self, x: np.ndarray, tol: float = 1e-9) -> bool:
        """Whether the point(s) ``x`` (..., 2) satisfy every half-plane (tolerance in scaled units)."""
        s = np.asarray(self.scale)
        Ps = self.P * s
        norms = np.linalg.norm(Ps, axis=1)
        r = (np.asarray(x, float).reshape(-1, 2) @ self.P.T - self.p) / norms
        return bool(np.all(r <= tol))


def empty_polygon(method: str = "direct") -> Polygon:
    """The empty set (no feasible pair)."""
    return Polygon(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0), np.zeros(0, dtype=np.int64), method)


def rows_polygon(vertices: np.ndarray, rows: JointRows, method: str, scale: tuple[float, float],
                 queries: int = 0) -> Polygon:
    """A point or a segment: written with every joint row as its half-planes (exact and safe)."""
    return Polygon(vertices, rows.G.copy(), rows.g.copy(), rows.codes.copy(), method, 0.0, scale, queries)


def order_ccw(points: np.ndarray) -> np.ndarray:
    """The points sorted counter-clockwise by their angle about the centroid."""
    centre = points.mean(axis=0)
    ang = np.arctan2(points[:, 1] - centre[1], points[:, 0] - centre[0])
    return points[np.argsort(ang)]


def halfplanes_of(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Half-planes of a CCW convex polygon: outward normal of edge a->b is (dy, -dx)."""
    a = vertices
    b = np.concatenate((vertices[1:], vertices[:1]))
    d = b - a
    P = np.column_stack([d[:, 1], -d[:, 0]])
    p = np.einsum("ij,ij->i", P, a)
    return P, p


def edge_codes(vertices: np.ndarray, rows: JointRows, scale: np.ndarray) -> np.ndarray:
    """For each edge (v_i, v_{i+1}), the joint row whose boundary line holds both ends."""
    Gs = rows.G * scale
    norms = np.sqrt(np.einsum("ij,ij->i", Gs, Gs))
    norms[norms == 0] = 1.0
    res = np.abs(vertices @ rows.G.T - rows.g) / norms  # (k, m) distance in scaled units
    both = np.maximum(res, np.concatenate((res[1:], res[:1])))
    codes: np.ndarray = rows.codes[np.argmin(both, axis=1)]
    return codes


def drop_collinear(y: np.ndarray, tol: float = 1e-10) -> np.ndarray:
    """Remove vertices that lie on the segment between their neighbours (rare; a safeguard)."""
    while y.shape[0] > 3:
        a, c = np.concatenate((y[-1:], y[:-1])), np.concatenate((y[1:], y[:1]))
        cross = (y[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (y[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
        length = np.maximum(1.0, np.max(np.abs(c - a), axis=1))
        bad = np.flatnonzero(np.abs(cross) <= tol * length)
        if bad.size == 0:
            break
        y = np.delete(y, bad[0], axis=0)
    return y
