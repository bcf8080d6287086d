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

import numpy as np

from impact.plan.binding import Binding, LimitSource
from impact.plan.velocity_bounds import nullspace_projector, pinv_row

FEAS_TOL = 1e-9  # scaled units: rows have unit norm on axes of unit extent


@dataclass(frozen=True)
class JointRows:
    """The joint limits as half-planes ``G x <= g`` over ``x = (zdd, f)``, one source per row."""

    G: np.ndarray  # (m, 2)
    g: np.ndarray  # (m,)
    sources: tuple[LimitSource, ...]


@dataclass(frozen=True)
class Polygon:
    """Feasible ``(zdd [m/s^2], f [N])`` pairs: vertices (CCW) and half-planes ``P x <= p``."""

    vertices: np.ndarray  # (k, 2)
    P: np.ndarray  # (e, 2)
    p: np.ndarray  # (e,)
    sources: tuple[LimitSource, ...] = ()  # the joint limit behind each half-plane
    method: str = "direct"
    area_gap: float = 0.0  # outer minus inner area on scaled axes (0: exact)
    scale: tuple[float, float] = (1.0, 1.0)  # (m/s^2, N) used to scale the axes
    queries: int = 0  # LPs solved (Bretl-Lall)
    extra: dict = field(default_factory=dict)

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


def joint_rows(J: np.ndarray, M: np.ndarray, h: np.ndarray, jdot_qd: float, qdd_max: np.ndarray,
               tau_max: np.ndarray, qdd0: np.ndarray | None = None, f_max: float | None = None,
               zdd_abs_max: float | None = None) -> JointRows:
    """Every limit of eq. 12 written in ``(zdd, f)`` with ``qdd = qdd0 + pinv(J)(zdd - Jdot qd)``."""
    n = J.size
    qdd0 = np.zeros(n) if qdd0 is None else qdd0
    c = pinv_row(J)  # dqdd / dzdd
    Mc = M @ c
    Mq0 = M @ qdd0
    G, g, src = [], [], []
    for j in range(n):  # joint accelerations: -qdd_max <= qdd0 + c (zdd - jdot) <= qdd_max
        G += [[c[j], 0.0], [-c[j], 0.0]]
        g += [qdd_max[j] - qdd0[j] + c[j] * jdot_qd, qdd_max[j] + qdd0[j] - c[j] * jdot_qd]
        src += [LimitSource(Binding.ACCELERATION, j, 1), LimitSource(Binding.ACCELERATION, j, -1)]
    for j in range(n):  # torques: tau = M qdd + h + J^T f within +-tau_max
        base = h[j] + Mq0[j] - Mc[j] * jdot_qd
        G += [[Mc[j], J[j]], [-Mc[j], -J[j]]]
        g += [tau_max[j] - base, tau_max[j] + base]
        src += [LimitSource(Binding.TORQUE, j, 1), LimitSource(Binding.TORQUE, j, -1)]
    G.append([0.0, -1.0])  # unilateral contact f >= 0
    g.append(0.0)
    src.append(LimitSource(Binding.CONTACT, -1, -1))
    if f_max is not None:
        G.append([0.0, 1.0])
        g.append(float(f_max))
        src.append(LimitSource(Binding.FORCE, -1, 1))
    if zdd_abs_max is not None:
        G += [[1.0, 0.0], [-1.0, 0.0]]
        g += [zdd_abs_max + jdot_qd, zdd_abs_max - jdot_qd]
        src += [LimitSource(Binding.CARTESIAN, -1, 1), LimitSource(Binding.CARTESIAN, -1, -1)]
    G, g = np.array(G, dtype=float), np.array(g, dtype=float)
    # A joint that does not move with zdd or f (J_j = 0 and no inertial coupling) gives a row
    # 0 <= g_j: drop it when it holds; keep it (the set is empty) when it does not.
    norms = np.linalg.norm(G, axis=1)
    keep = (norms > 1e-12 * norms.max()) | (g < 0)
    return JointRows(G[keep], g[keep], tuple(s for s, kk in zip(src, keep) if kk))


def _row_scale(rows: JointRows) -> np.ndarray:
    """Axis scales (m/s^2, N) from the rows alone: the tightest single-row bounds on |zdd| and on f."""
    G, g = rows.G, rows.g
    out = np.ones(2)
    for axis in (0, 1):
        use = np.abs(G[:, axis]) > 1e-12 * np.max(np.abs(G[:, axis]) + 1e-300)
        vals = np.abs(g[use] / G[use, axis])
        vals = vals[np.isfinite(vals) & (vals > 1e-9)]
        out[axis] = float(np.min(vals)) if vals.size else 1.0
    return out


def _order_ccw(points: np.ndarray) -> np.ndarray:
    centre = points.mean(axis=0)
    ang = np.arctan2(points[:, 1] - centre[1], points[:, 0] - centre[0])
    return points[np.argsort(ang)]


def _dedupe(points: np.ndarray, tol: float) -> np.ndarray:
    keep: list[np.ndarray] = []
    for pt in points:
        if all(np.max(np.abs(pt - k)) > tol for k in keep):
            keep.append(pt)
    return np.array(keep).reshape(-1, 2)


def _edge_sources(vertices: np.ndarray, rows: JointRows, scale: np.ndarray) -> list[LimitSource]:
    """For each edge (v_i, v_{i+1}), the joint row whose boundary line holds both ends."""
    Gs = rows.G * scale
    norms = np.linalg.norm(Gs, axis=1)
    norms[norms == 0] = 1.0
    res = np.abs(vertices @ rows.G.T - rows.g) / norms  # (k, m) distance in scaled units
    k = vertices.shape[0]
    out = []
    for i in range(k):
        both = np.maximum(res[i], res[(i + 1) % k])
        out.append(rows.sources[int(np.argmin(both))])
    return out


def _halfplanes_of(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Half-planes of a CCW convex polygon: outward normal of edge a->b is (dy, -dx)."""
    a = vertices
    b = np.roll(vertices, -1, axis=0)
    d = b - a
    P = np.column_stack([d[:, 1], -d[:, 0]])
    p = np.einsum("ij,ij->i", P, a)
    return P, p


def direct_polygon(rows: JointRows) -> Polygon:
    """Exact polygon from the joint rows (valid for ``qdd0 = 0``, and any ``qdd0`` in the null space)."""
    scale = _row_scale(rows)
    Gs = rows.G * scale
    norms = np.linalg.norm(Gs, axis=1)
    if np.any(norms == 0):  # a violated row without direction: nothing is feasible
        return Polygon(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0), (), "direct", 0.0, tuple(scale))
    Gs, gs = Gs / norms[:, None], rows.g / norms
    m = Gs.shape[0]
    i, j = np.triu_indices(m, 1)
    det = Gs[i, 0] * Gs[j, 1] - Gs[i, 1] * Gs[j, 0]
    ok = np.abs(det) > 1e-12
    i, j, det = i[ok], j[ok], det[ok]
    y = np.column_stack([(gs[i] * Gs[j, 1] - gs[j] * Gs[i, 1]) / det, (Gs[i, 0] * gs[j] - Gs[j, 0] * gs[i]) / det])
    feasible = np.all(y @ Gs.T - gs <= FEAS_TOL * np.maximum(1.0, np.abs(gs)), axis=1)
    y = y[feasible]
    if y.shape[0] == 0:
        return Polygon(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0), (), "direct", 0.0, tuple(scale))
    y = _dedupe(y, 1e-9)
    if y.shape[0] < 3:  # a point or a segment: keep every row, exact and safe
        return Polygon(y * scale, rows.G.copy(), rows.g.copy(), rows.sources, "direct", 0.0, tuple(scale))
    y = _order_ccw(y)
    # drop points that lie on an edge between neighbours (collinear within tolerance)
    y = _drop_collinear(y)
    vertices = y * scale
    P, p = _halfplanes_of(vertices)
    return Polygon(vertices, P, p, tuple(_edge_sources(vertices, rows, scale)), "direct", 0.0, tuple(scale))


def _drop_collinear(y: np.ndarray, tol: float = 1e-10) -> np.ndarray:
    changed = True
    while changed and y.shape[0] > 3:
        changed = False
        k = y.shape[0]
        for i in range(k):
            a, b, c = y[i - 1], y[i], y[(i + 1) % k]
            cross = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
            if abs(cross) <= tol * max(1.0, np.linalg.norm(c - a)):
                y = np.delete(y, i, axis=0)
                changed = True
                break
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
            return Polygon(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0), (), "bretl-lall", 0.0, (1.0, 1.0), 1)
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
        return Polygon(vertices, rows.G.copy(), rows.g.copy(), rows.sources, "bretl-lall", 0.0, tuple(scale), queries)
    P, p = _halfplanes_of(vertices)
    sources = tuple(_edge_sources(vertices, rows, scale)) if rows is not None else ()
    return Polygon(vertices, P, p, sources, "bretl-lall", total, tuple(scale), queries)
