"""The contact-space acceleration/force polygon (paper eqs. 12-13).

At a configuration the joint limits allow a convex set of pairs ``x = (zdd, f)``:
over ``(qdd, f, zdd)`` with ``N qdd = qdd0``, ``J qdd - zdd = -Jdot qd``,
``|qdd| <= qdd_max``, ``tau_min <= M qdd + h + J^T f <= tau_max``, ``0 <= f (<= f_max)``,
projected on the ``(zdd, f)`` plane. Two constructions, which tests compare:

* :func:`bretl_lall` — the iterative projection of Bretl & Lall (2008): repeated
  LPs (:class:`Eq12Support`) in directions normal to the edges of an inner
  approximation, until the area between the inner polygon and the outer one
  (the supporting lines found so far) is below a tolerance, measured on axes
  scaled by the polygon's own extent (so m/s^2 and N weigh the same);
* :func:`direct_polygon` — the equalities give ``qdd = qdd0 + pinv(J) (zdd - Jdot qd)``
  exactly, so every joint row is a half-plane in ``(zdd, f)``
  (:func:`joint_rows`); the polygon is their intersection.

Both return a :class:`Polygon`: counter-clockwise vertices and half-planes ``P x <= p``.
The Bretl-Lall result is an inner approximation (never larger than the truth).
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache

import math

import numpy as np

from impact.plan.binding import Binding, LimitSource, decode, encode
from impact.plan.velocity_bounds import nullspace_projector

FEAS_TOL = 1e-9  # scaled units: rows have unit norm on axes of unit extent


@dataclass(frozen=True)
class JointRows:
    """The joint limits as half-planes ``G x <= g`` over ``x = (zdd, f)``, one source per row."""

    G: np.ndarray  # (m, 2)
    g: np.ndarray  # (m,)
    codes: np.ndarray  # (m,) int: impact.plan.binding.encode of each row's limit
    lists: tuple | None = field(default=None, compare=False, repr=False)  # (G, g, codes) as Python lists, if made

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
            return (LimitSource(Binding.NONE),) * self.P.shape[0]
        return tuple(decode(c) for c in self.codes)

    @property
    def empty(self) -> bool:
        return self.vertices.shape[0] == 0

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


_ACC, _TAU = int(Binding.ACCELERATION), int(Binding.TORQUE)


def joint_rows(J: np.ndarray, M: np.ndarray, h: np.ndarray, jdot_qd: float, qdd_max: np.ndarray,
               tau_max: np.ndarray, qdd0: np.ndarray | None = None, f_max: float | None = None,
               zdd_abs_max: float | None = None) -> JointRows:
    """Every limit of eq. 12 written in ``(zdd, f)`` with ``qdd = qdd0 + pinv(J)(zdd - Jdot qd)``.

    Rows, per joint ``j``: acceleration ``+-c_j zdd <= qdd_max_j -+ (qdd0_j - c_j Jdot qd)``;
    torque ``+-(Mc_j zdd + J_j f) <= tau_max_j -+ (h_j + (M qdd0)_j - Mc_j Jdot qd)``; then
    ``f >= 0``, optionally ``f <= f_max`` and ``|zdd - Jdot qd| <= zdd_abs_max`` (Cartesian).
    """
    n = J.size
    c = J / float(J @ J)  # pinv(J) = dqdd / dzdd
    Mc = M @ c
    extra = (f_max is not None) + 2 * (zdd_abs_max is not None)
    if qdd0 is None and jdot_qd == 0.0:  # qdd = 0 and tau = h at zdd = 0, f = 0
        acc_lo = acc_hi = qdd_max
        tau_lo, tau_hi = tau_max - h, tau_max + h
    else:
        acc0 = -c * jdot_qd if qdd0 is None else qdd0 - c * jdot_qd  # qdd at zdd = 0
        tau0 = h + M @ acc0  # torque at zdd = 0, f = 0
        acc_lo, acc_hi = qdd_max - acc0, qdd_max + acc0
        tau_lo, tau_hi = tau_max - tau0, tau_max + tau0
    # the rows after the joints' (f >= 0, then optional f <= f_max and |zdd - Jdot qd| <= zdd_abs_max)
    tail_a, tail_b, tail_g = [0.0], [-1.0], [0.0]  # unilateral contact f >= 0
    if f_max is not None:
        tail_a += [0.0]
        tail_b += [1.0]
        tail_g += [float(f_max)]
    if zdd_abs_max is not None:
        tail_a += [1.0, -1.0]
        tail_b += [0.0, 0.0]
        tail_g += [zdd_abs_max + jdot_qd, zdd_abs_max - jdot_qd]
    # plain floats: on 4 n + 1 rows of two numbers, lists beat a dozen small array operations
    cl, Mcl, Jl = c.tolist(), Mc.tolist(), J.tolist()
    col_zdd = cl + [-x for x in cl] + Mcl + [-x for x in Mcl] + tail_a
    col_f = [0.0] * (2 * n) + Jl + [-x for x in Jl] + tail_b
    gl = acc_lo.tolist() + acc_hi.tolist() + tau_lo.tolist() + tau_hi.tolist() + tail_g
    codes = _row_codes(n, extra)
    G = np.ascontiguousarray(np.array((col_zdd, col_f)).T)
    # A joint that does not move with zdd or f (J_j = 0 and no inertial coupling) gives a row
    # 0 <= g_j: drop it when it holds; keep it (the set is empty) when it does not.
    norms = [abs(a) + abs(b) for a, b in zip(col_zdd, col_f)]
    small = 1e-12 * max(norms)
    if min(norms) > small:
        return JointRows(G, np.array(gl), codes, (list(zip(col_zdd, col_f)), gl, codes.tolist()))
    keep = np.array([nm > small or gi < 0 for nm, gi in zip(norms, gl)])
    g = np.array(gl)
    if keep.all():
        return JointRows(G, g, codes)
    return JointRows(G[keep], g[keep], codes[keep])


@lru_cache(maxsize=16)
def _row_codes(n: int, extra: int) -> np.ndarray:
    """The limit codes of :func:`joint_rows`' rows (read-only, shared)."""
    j = np.arange(n)
    parts = [_ACC * 1000 + 2 * (j + 1) + 1, _ACC * 1000 + 2 * (j + 1), _TAU * 1000 + 2 * (j + 1) + 1,
             _TAU * 1000 + 2 * (j + 1), [encode(Binding.CONTACT, -1, -1)]]
    if extra & 1:
        parts.append([encode(Binding.FORCE, -1, 1)])
    if extra & 2:
        parts.append([encode(Binding.CARTESIAN, -1, 1), encode(Binding.CARTESIAN, -1, -1)])
    codes = np.concatenate(parts).astype(np.int64)
    codes.setflags(write=False)
    return codes


def _row_scale(rows: JointRows) -> np.ndarray:
    """Axis scales (m/s^2, N) from the rows alone: the tightest single-row bounds on |zdd| and on f."""
    G, g = rows.G, rows.g
    out = np.ones(2)
    for axis in (0, 1):
        with np.errstate(divide="ignore", invalid="ignore"):
            vals = np.abs(g / G[:, axis])
        vals = vals[np.isfinite(vals) & (vals > 1e-9)]
        if vals.size:
            out[axis] = float(np.min(vals))
    return out


def _order_ccw(points: np.ndarray) -> np.ndarray:
    centre = points.mean(axis=0)
    ang = np.arctan2(points[:, 1] - centre[1], points[:, 0] - centre[0])
    return points[np.argsort(ang)]


def _edge_codes(vertices: np.ndarray, rows: JointRows, scale: np.ndarray) -> np.ndarray:
    """For each edge (v_i, v_{i+1}), the joint row whose boundary line holds both ends."""
    Gs = rows.G * scale
    norms = np.sqrt(np.einsum("ij,ij->i", Gs, Gs))
    norms[norms == 0] = 1.0
    res = np.abs(vertices @ rows.G.T - rows.g) / norms  # (k, m) distance in scaled units
    both = np.maximum(res, np.concatenate((res[1:], res[:1])))
    return rows.codes[np.argmin(both, axis=1)]


def _halfplanes_of(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Half-planes of a CCW convex polygon: outward normal of edge a->b is (dy, -dx)."""
    a = vertices
    b = np.concatenate((vertices[1:], vertices[:1]))
    d = b - a
    P = np.column_stack([d[:, 1], -d[:, 0]])
    p = np.einsum("ij,ij->i", P, a)
    return P, p


def _empty(method: str = "direct") -> Polygon:
    return Polygon(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0), np.zeros(0, dtype=np.int64), method)


def polygon_by_crossings(rows: JointRows) -> Polygon:
    """Exact polygon from the joint rows by their pairwise crossings (vectorised; a second construction).

    Rows whose normal is ``(+-1, 0)`` (the joint accelerations) reduce to the tightest two;
    the feasible pairwise crossings of the remaining boundary lines are the vertices (a
    feasible crossing of two non-parallel boundary lines cannot lie inside an edge).
    Tolerances are relative, on rows of unit norm with the axes scaled by the tightest
    single-row bounds on ``|zdd|`` and ``f``.
    """
    G, g = rows.G, rows.g
    vertical = G[:, 1] == 0.0
    scale = _row_scale(rows)
    Gs = G * scale
    norms = np.sqrt(np.einsum("ij,ij->i", Gs, Gs))
    if np.any(norms == 0):  # a violated row without direction: nothing is feasible
        return _empty()
    Gs, gs = Gs / norms[:, None], g / norms
    # keep the tightest row of each direction among the vertical ones (the seven joints' accelerations)
    idx = np.flatnonzero(~vertical)
    if vertical.any():
        up, down = vertical & (Gs[:, 0] > 0), vertical & (Gs[:, 0] < 0)
        tight = [int(np.flatnonzero(side)[np.argmin(gs[side])]) for side in (up, down) if side.any()]
        idx = np.concatenate((idx, tight))
    Gr, gr = Gs[idx], gs[idx]
    i, j = _pairs(idx.size)
    det = Gr[i, 0] * Gr[j, 1] - Gr[i, 1] * Gr[j, 0]
    ok = np.abs(det) > 1e-12
    i, j, det = i[ok], j[ok], det[ok]
    y = np.column_stack([(gr[i] * Gr[j, 1] - gr[j] * Gr[i, 1]) / det, (Gr[i, 0] * gr[j] - Gr[j, 0] * gr[i]) / det])
    y = y[np.all(y @ Gr.T - gr <= FEAS_TOL * np.maximum(1.0, np.abs(gr)), axis=1)]
    if y.shape[0] == 0:
        return _empty()
    y = _order_ccw(y)
    keep = np.ones(y.shape[0], dtype=bool)  # merge near-duplicates (several lines through a vertex)
    keep[1:] = np.max(np.abs(y[1:] - y[:-1]), axis=1) > 1e-9
    y = y[keep]
    if y.shape[0] > 1 and np.max(np.abs(y[-1] - y[0])) <= 1e-9:
        y = y[:-1]
    if y.shape[0] < 3:  # a point or a segment: keep every row, exact and safe
        return Polygon(y * scale, G.copy(), g.copy(), rows.codes.copy(), "direct", 0.0, tuple(scale))
    y = _drop_collinear(y)
    vertices = y * scale
    P, p = _halfplanes_of(vertices)
    return Polygon(vertices, P, p, _edge_codes(vertices, rows, scale), "crossings", 0.0, tuple(scale))


def direct_polygon(rows: JointRows) -> Polygon:
    """Exact polygon from the joint rows (valid for ``qdd0 = 0``, and any ``qdd0`` in the null space).

    The vertical rows (joint and Cartesian accelerations) and ``f >= 0`` give a box
    ``[zdd_lo, zdd_hi] x [0, F]`` (``F`` above any force the rows allow over that strip);
    the box is clipped by every other row in turn (Sutherland-Hodgman on a convex polygon),
    and each edge keeps the limit that made it. Plain Python floats: on ~15 rows this is
    several times faster than array code. Tests compare it with :func:`polygon_by_crossings`
    and with the Bretl-Lall projection.
    """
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
                return _empty()
        elif a == 0.0 and b < 0.0 and gi / b > f_lo:
            f_lo, f_lo_code = gi / b, ci
        else:
            others.append((a, b, gi, ci))
    if not (math.isfinite(lo) and math.isfinite(hi) and math.isfinite(f_lo)) or lo > hi:
        return _empty() if lo > hi else polygon_by_crossings(rows)
    width = max(abs(lo), abs(hi), 1e-12)
    # the smallest upper bound on f that one row gives over the strip, pushed up so it is cut away
    f_top = math.inf
    for a, b, gi, _ in others:
        if b > 0.0:
            f_top = min(f_top, (gi + abs(a) * width) / b)
    if not math.isfinite(f_top):
        return polygon_by_crossings(rows)
    if f_top < f_lo:
        return _empty()
    f_top = f_top + 0.5 * (f_top - f_lo) + 1.0
    V = [(lo, f_lo), (hi, f_lo), (hi, f_top), (lo, f_top)]
    L = [f_lo_code, hi_code, 0, lo_code]  # edge k joins V[k] and V[k+1]
    for a, b, gi, ci in _cutting_box(others, lo, hi, f_lo, f_top, width):
        tol = 1e-12 * (abs(gi) + abs(a) * width + abs(b) * f_top)
        d = [a * x + b * y - gi for x, y in V]
        if max(d) <= tol:
            continue
        k = len(V)
        NV, NL = [], []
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
        V, L = NV, NL
        if len(V) < 3:
            break
    if len(V) < 3:
        return polygon_by_crossings(rows)  # a point, a segment or nothing: the careful path decides
    scale = (max(hi - lo, 1e-9), max(max(y for _, y in V) - f_lo, 1e-9))
    P = _edge_normals(V)
    keep = [math.hypot(a / scale[1], b / scale[0]) > 1e-12 for a, b in P]  # drop zero-length edges
    if not all(keep):
        V, L = [v for v, kk in zip(V, keep) if kk], [c for c, kk in zip(L, keep) if kk]
        P = _edge_normals(V)
    # half-planes of the CCW polygon: outward normal (dy, -dx) of edge a -> b, offset P . a
    p = [a * x + b * y for (a, b), (x, y) in zip(P, V)]
    return Polygon(np.array(V), np.array(P), np.array(p), np.array(L, dtype=np.int64), "direct", 0.0, scale)


def _edge_normals(V: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Outward normals ``(dy, -dx)`` of the edges ``V[k] -> V[k+1]`` of a CCW polygon (plain floats)."""
    return [(y1 - y0, -(x1 - x0)) for (x0, y0), (x1, y1) in zip(V, V[1:] + V[:1])]


def _cutting_box(others: list[tuple[float, float, float, int]], lo: float, hi: float, f_lo: float, f_top: float,
                 width: float) -> list[tuple[float, float, float, int]]:
    """The rows (in their order) that may cut the box ``[lo, hi] x [f_lo, f_top]``, by one cheap test each.

    A row whose largest residual over the box corners is at most half the clipping tolerance of
    :func:`direct_polygon` cannot cut any polygon inside the box (clipped vertices stay in it up
    to round-off far below that margin), so the clipping loop would skip it anyway.
    """
    return [(a, b, g, c) for a, b, g, c in others  # largest residual over the corners vs half the tolerance
            if max(a * lo, a * hi) + max(b * f_lo, b * f_top) - g > 0.5e-12 * (abs(g) + abs(a) * width + abs(b) * f_top)]


@lru_cache(maxsize=64)
def _pairs(m: int) -> tuple[np.ndarray, np.ndarray]:
    """``np.triu_indices(m, 1)``, cached (read-only arrays, the same for every solve)."""
    i, j = np.triu_indices(m, 1)
    i.setflags(write=False)
    j.setflags(write=False)
    return i, j


def _drop_collinear(y: np.ndarray, tol: float = 1e-10) -> np.ndarray:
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


# -- Bretl & Lall iterative projection ----------------------------------------

Support = Callable[[np.ndarray], "np.ndarray | None"]


class Eq12Support:
    """The LP of eq. 12 over ``v = (qdd, f, zdd)``: the point of the polygon farthest along ``w``.

    ``lp="highs"`` passes ``N qdd = qdd0`` as written (rank n-1) to scipy's HiGHS;
    any other name is a qpsolvers back end, given the equivalent full-rank
    ``Z^T qdd = Z^T qdd0`` (``Z`` an orthonormal basis of the null space, ``N = Z Z^T``).
    """

    def __init__(self, J: np.ndarray, M: np.ndarray, h: np.ndarray, jdot_qd: float, qdd_max: np.ndarray,
                 tau_max: np.ndarray, qdd0: np.ndarray | None = None, f_max: float | None = None,
                 lp: str = "highs") -> None:
        n = J.size
        qdd0 = np.zeros(n) if qdd0 is None else qdd0
        self.n, self.lp = n, lp
        nv = n + 2
        if lp == "highs":
            E_null, e_null = nullspace_projector(J), qdd0
        else:
            _, _, Vt = np.linalg.svd(J.reshape(1, -1))
            Z = Vt[1:].T
            E_null, e_null = Z.T, Z.T @ qdd0
        Aeq = np.zeros((E_null.shape[0] + 1, nv))
        Aeq[:-1, :n] = E_null
        Aeq[-1, :n] = J
        Aeq[-1, n + 1] = -1.0
        self.Aeq = Aeq
        self.beq = np.concatenate([e_null, [-jdot_qd]])
        Gt = np.zeros((2 * n, nv))  # torque rows: -tau_max - h <= M qdd + J^T f <= tau_max - h
        Gt[:n, :n], Gt[:n, n] = M, J
        Gt[n:, :n], Gt[n:, n] = -M, -J
        self.G = Gt
        self.hvec = np.concatenate([tau_max - h, tau_max + h])
        f_hi = np.inf if f_max is None else float(f_max)
        self.lb = np.concatenate([-qdd_max, [0.0], [-np.inf]])
        self.ub = np.concatenate([qdd_max, [f_hi], [np.inf]])
        self.calls = 0

    def __call__(self, w: np.ndarray) -> np.ndarray | None:
        """``argmax w . (zdd, f)``; None when the set is empty."""
        self.calls += 1
        n = self.n
        c = np.zeros(n + 2)
        c[n + 1], c[n] = -w[0], -w[1]  # minimise -(w0 zdd + w1 f)
        if self.lp == "highs":
            from scipy.optimize import linprog

            res = linprog(c, A_ub=self.G, b_ub=self.hvec, A_eq=self.Aeq, b_eq=self.beq,
                          bounds=list(zip(self.lb, self.ub)), method="highs")
            if res.status != 0:
                return None
            v = res.x
        else:
            from impact.plan.solvers import solve_lp

            lb = np.where(np.isfinite(self.lb), self.lb, -1e6)
            ub = np.where(np.isfinite(self.ub), self.ub, 1e6)
            v = solve_lp(c, self.G, self.hvec, self.Aeq, self.beq, lb, ub, solver=self.lp)
            if v is None:
                return None
        return np.array([v[n + 1], v[n]])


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
    axes = [np.array([1.0, 0.0]), np.array([0.0, 1.0]), np.array([-1.0, 0.0]), np.array([0.0, -1.0])]
    found = []
    for w in axes:
        x = support(w)
        if x is None:
            return _empty("bretl-lall")
        found.append(x)
    F = np.array(found)
    scale = np.array([max(F[0, 0] - F[2, 0], 1e-9), max(F[1, 1] - F[3, 1], 1e-9)])
    queries = 4
    # vertex list (CCW, by the angle of their supporting directions): [point_scaled, w_first, w_last]
    verts: list[list[np.ndarray]] = []
    for x, w in zip(F, axes):
        ws = w * scale  # the same direction expressed on scaled axes: w.x = (w*scale).(x/scale)
        ws = ws / np.linalg.norm(ws)
        y = x / scale
        if verts and np.max(np.abs(verts[-1][0] - y)) <= point_tol:
            verts[-1][2] = ws
        else:
            verts.append([y, ws, ws])
    if len(verts) > 1 and np.max(np.abs(verts[-1][0] - verts[0][0])) <= point_tol:
        verts[0][1] = verts[-1][1]
        verts.pop()

    def gap(a: list[np.ndarray], b: list[np.ndarray]) -> float:
        wa, wb = a[2], b[1]
        Ab = np.array([wa, wb])
        det = np.linalg.det(Ab)
        if abs(det) < 1e-12:
            return 0.0 if float(np.dot(wa, wb)) > 0 else np.inf
        c = np.linalg.solve(Ab, np.array([wa @ a[0], wb @ b[0]]))
        d1, d2 = b[0] - a[0], c - a[0]
        return 0.5 * abs(d1[0] * d2[1] - d1[1] * d2[0])

    total = 0.0
    while queries < max_queries:
        k = len(verts)
        if k < 2:
            total = 0.0
            break
        gaps = [gap(verts[i], verts[(i + 1) % k]) for i in range(k)]
        total = float(np.sum(gaps))
        if total <= area_tol or (max_vertices is not None and k >= max_vertices):
            break
        i = int(np.argmax(gaps))
        a, b = verts[i], verts[(i + 1) % k]
        d = b[0] - a[0]
        n_e = np.array([d[1], -d[0]])
        n_e /= np.linalg.norm(n_e)
        x = support(n_e / scale)
        queries += 1
        if x is None:
            break
        y = x / scale
        if n_e @ y <= n_e @ a[0] + point_tol or min(np.max(np.abs(y - a[0])), np.max(np.abs(y - b[0]))) <= point_tol:
            a[2] = n_e  # the edge is exact: both ends are supported along its normal
            b[1] = n_e
        else:
            verts.insert(i + 1, [y, n_e, n_e])
    Y = np.array([v[0] for v in verts])
    if Y.shape[0] >= 3:  # an LP with a whole edge optimal may return a point inside that edge
        Y = _drop_collinear(Y, point_tol)
    vertices = Y * scale
    if vertices.shape[0] < 3:
        if rows is None:
            raise ValueError("a degenerate polygon needs the joint rows to be written as half-planes")
        return Polygon(vertices, rows.G.copy(), rows.g.copy(), rows.codes.copy(), "bretl-lall", 0.0, tuple(scale),
                       queries)
    P, p = _halfplanes_of(vertices)
    codes = _edge_codes(vertices, rows, scale) if rows is not None else np.zeros(0, dtype=np.int64)
    return Polygon(vertices, P, p, codes, "bretl-lall", total, tuple(scale), queries)
