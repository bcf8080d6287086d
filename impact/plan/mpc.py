"""The penetration-planning problem of paper eq. 15 in one place: structure, rows and objectives.

Built once, re-filled with numbers per solve: :class:`Eq15Structure` (the prediction maps),
:func:`assemble` (the constraint rows), :func:`primary_objective` (``max zd_1``) and
:func:`secondary_problem` (the lexicographic QP that picks the trajectory).

Decision vector (spec): ``U = [zd_1, u_1, ..., u_h]``. Internally the inputs are
scaled to velocity units, ``x = [zd_1, dt u_1, ..., dt u_h]`` (m/s), which keeps
the rows well conditioned; ``U = x / [1, dt, ..., dt]``.

:class:`Eq15Structure` builds, once per horizon ``h`` and with casadi, the
prediction of every state as a linear map of ``x`` whose entries are symbolic in
the discrete model ``(A, B)`` and the material ``(k, d)``: ``z_i``, ``zd_i``
(``i = 1..h+1``), the discrete acceleration ``zdd_i = C s_i + D u_i`` and the force
``f_i = k z_i + d zd_i`` (``i = 1..h``), and the secondary objectives. Each solve
evaluates that casadi function with new numbers; :func:`assemble` stacks the
constraint rows (the polygon's edge count varies with the configuration):

* ``0 <= z_i <= z_max`` and ``zd_min <= zd_i <= zd_max``, ``i = 1..h+1``: ``4 (h+1)`` rows;
* ``P [zdd_i; f_i] <= p``, ``i = 1..h``: ``n_edges h`` rows;
* terminal ``zd_{h+1} = 0``: one equality.

``h = 20`` with six edges gives 84 + 120 = 204 inequalities, the paper's count.
The rows ``0 <= z_1 <= z_max`` are identically true (``z_1 = 0``), are counted, and
are not passed to the solvers.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import casadi as ca
import numpy as np

from impact.plan.binding import Binding, LimitSource, encode
from impact.plan.discretize import DiscreteModel
from impact.plan.polygon import Polygon


@dataclass(frozen=True)
class Prediction:
    """Linear maps from ``x`` to the planned quantities."""

    Z: np.ndarray  # (h+1, h+1): z_1..z_{h+1}
    ZD: np.ndarray  # (h+1, h+1): zd_1..zd_{h+1}
    ZDD: np.ndarray  # (h, h+1): discrete zdd_1..zdd_h
    F: np.ndarray  # (h, h+1): f_1..f_h
    dt: float

    @property
    def horizon(self) -> int:
        return int(self.ZDD.shape[0])

    def inputs(self, x: np.ndarray) -> np.ndarray:
        """``u_1..u_h`` (m/s^2) from ``x``."""
        return x[1:] / self.dt


@dataclass(frozen=True)
class LinearProgram:
    """Eq. 15 in reduced variables ``y``: ``G y <= hv`` (rows normalised), ``x = T y``.

    The terminal equality ``zd_{h+1} = 0`` is eliminated by solving it for the last input,
    so the back ends see inequalities only; ``x_0 = y_0 = zd_1``.
    """

    G: np.ndarray  # (rows, h)
    hv: np.ndarray
    codes: np.ndarray  # (rows,) int: the limit of each row (impact.plan.binding.encode)
    T: np.ndarray  # (h+1, h): x = T y
    n_inequalities: int  # the paper's count, z_1 rows included
    contradiction: bool = False  # a row reads 0 <= negative: infeasible before any solve
    room: tuple[np.ndarray, np.ndarray] | None = field(default=None, repr=False, compare=False)
    # (G', hv') with one spare last row, G = G'[:-1] and hv = hv'[:-1] (views), for with_row()

    def with_row(self) -> tuple[np.ndarray, np.ndarray]:
        """``(G, hv)`` with one more row at the end, to be filled by the caller (fresh arrays unless
        :func:`assemble` left room; the LP's own rows are never changed)."""
        if self.room is not None and self.room[0].shape[0] == self.G.shape[0] + 1:
            return self.room
        G = np.empty((self.G.shape[0] + 1, self.G.shape[1]))
        G[:-1] = self.G
        hv = np.empty(G.shape[0])
        hv[:-1] = self.hv
        return G, hv


class Eq15Structure:
    """Casadi build of the prediction maps for one horizon (built once, evaluated per solve).

    It owns the input/output buffers of its casadi Function: like the Pinocchio data of a
    :class:`~impact.robot.RobotModel`, one per thread (pickling rebuilds it).
    """

    def __init__(self, horizon: int) -> None:
        if horizon < 1:
            raise ValueError("the horizon needs at least one step")
        self.horizon = h = int(horizon)
        par = ca.SX.sym("par", 9)  # [A (column-major), B, k, d, dt]: one vector, one call
        A, B = ca.reshape(par[0:4], 2, 2), par[4:6]
        k, d, dt = par[6], par[7], par[8]
        # The model is time-invariant, so every map is Toeplitz in the inputs: casadi propagates
        # the response to zd_1 (column 0) and to the first input x_1 = dt u_1 (column 1); the
        # other columns are shifted copies of column 1, laid out by index arrays in predict().
        S = ca.SX.zeros(2, 2)
        S[1, 0] = 1  # s_1 = [0, zd_1]: contact happens now
        Z, ZD, ZDD, F = [S[0, :]], [S[1, :]], [], []
        for i in range(h):
            U = ca.SX.zeros(1, 2)
            if i == 0:
                U[0, 1] = 1 / dt  # u_1 = x_1 / dt
            S_next = ca.mtimes(A, S) + ca.mtimes(B, U)  # eq. 5
            ZDD.append((S_next[1, :] - S[1, :]) / dt)  # eq. 6: C s_i + D u_i
            F.append(k * S[0, :] + d * S[1, :])  # eq. 2, spec signs
            S = S_next
            Z.append(S[0, :])
            ZD.append(S[1, :])
        # Output: [response to zd_1 (4h + 2); 0; response to x_1 (4h + 2)] - the zero pads the
        # Toeplitz gather below. Evaluated through casadi's numeric buffers (fixed input/output
        # arrays, no DM conversion per call): the symbolic maps are the same casadi Function.
        R = ca.densify(ca.vertcat(*Z, *ZD, *ZDD, *F))
        self._fn = ca.Function("eq15_responses", [par], [ca.densify(ca.vertcat(R[:, 0], ca.SX.zeros(1), R[:, 1]))],
                               ["par"], ["responses"])
        self._par = np.zeros(9)
        self._out = np.zeros(2 * (4 * h + 2) + 1)
        self._buffer, self._eval = self._fn.buffer()
        # casadi's stubs want (index, buffer, size) and a bytes-like buffer; it reads the size from the memoryview
        self._buffer.set_arg(0, memoryview(self._par))  # type: ignore[call-arg, arg-type]  # see above
        self._buffer.set_res(0, memoryview(self._out))  # type: ignore[call-arg, arg-type]  # see above
        pad, blocks, offset = 4 * h + 2, [], 0  # index of the zero in the output
        for n_rows in (h + 1, h + 1, h, h):  # z, zd, zdd, f
            idx = _toeplitz_index(n_rows, h)
            block = np.where(idx > 0, idx + offset, 0) + pad  # column j >= 1: x_1 response, delayed
            block[:, 0] = offset + np.arange(n_rows)  # column 0: the zd_1 response
            blocks.append(block)
            offset += n_rows
        self._index = np.vstack(blocks)

    def __getstate__(self) -> dict[str, int]:  # casadi buffers do not pickle: rebuild
        return {"horizon": self.horizon}

    def __setstate__(self, state: dict[str, int]) -> None:
        Eq15Structure.__init__(self, state["horizon"])

    def predict(self, model: DiscreteModel, stiffness: float, damping: float) -> Prediction:
        h, dt, A, B = self.horizon, model.dt, model.A, model.B
        self._par[:] = (A[0, 0], A[1, 0], A[0, 1], A[1, 1], B[0], B[1], stiffness, damping, dt)
        self._eval()  # fills self._out from self._par
        # one gather lays out all four Toeplitz maps (h+1 + h+1 + h + h rows, h+1 columns)
        maps = self._out[self._index]
        n1 = h + 1
        return Prediction(maps[:n1], maps[n1:2 * n1], maps[2 * n1:2 * n1 + h], maps[2 * n1 + h:], dt)


def _toeplitz_index(n_rows: int, h: int) -> np.ndarray:
    """Index into ``[0, r_1(0), r_1(1), ...]`` for entry (i, j): ``r_1(i - j + 1)`` if ``i >= j - 1`` ... else 0."""
    i = np.arange(n_rows)[:, None]
    j = np.arange(h + 1)[None, :]
    lag = i - (j - 1)  # the response to x_j at row i is r_1 at row i - (j - 1)
    return np.where((j >= 1) & (lag >= 0), lag + 1, 0)


def n_inequalities(horizon: int, n_edges: int) -> int:
    """The paper's count: ``4 (h+1) + n_edges h``."""
    return 4 * (horizon + 1) + n_edges * horizon


def assemble(pred: Prediction, z_max: float, zd_min: float, zd_max: float, polygon: Polygon,
             velocity_sources: tuple[LimitSource, LimitSource],
             extra: list[tuple[np.ndarray, np.ndarray, np.ndarray]] | None = None) -> LinearProgram:
    """Constraint rows of eq. 15 (see module docstring); ``extra`` rows (G, h, codes) are appended.

    The terminal equality ``zd_{h+1} = a.x = 0`` is solved for the last input,
    ``x_h = t.y`` with ``t = -a[:h] / a_h``, so every row ``r.x`` becomes ``r[:h] + r_h t``;
    the bounds on ``zd_{h+1}`` itself then read ``0 <= zd_max`` and ``0 <= -zd_min`` (rows of
    zero norm, true: the caller checks ``zd_min <= 0 <= zd_max``) and are left out. Each row
    is scaled to unit norm; a row ``-r`` shares the norm of ``r``.
    """
    h = pred.horizon
    P, p = polygon.P, polygon.p
    e = P.shape[0]
    a = pred.ZD[h]
    t_last = -a[:h] / a[h]
    # rows in x: z_2..z_{h+1}, zd_1..zd_h, then P [zdd_i; f_i] for i = 1..h, step by step
    R = np.concatenate((pred.Z[1:], pred.ZD[:h], np.matmul(P, np.stack((pred.ZDD, pred.F), axis=1)).reshape(-1, h + 1)))
    if extra:
        R = np.concatenate([R] + [Ge for Ge, _, _ in extra])
    Ry = R[:, :h] + R[:, h:] * t_last  # in y: r[:h] + r_h t
    norms = np.sqrt(np.einsum("ij,ij->i", Ry, Ry))
    # 0 <= z_i <= z_max (i = 2..h+1; z_1 = 0 identically), zd_min <= zd_i <= zd_max (i = 1..h),
    # the polygon, the extra rows: each upper/lower pair is +-(one row of Ry)
    rows, sign = _row_layout(h, e * h + sum(Ge.shape[0] for Ge, _, _ in extra or ()))
    G, norms = Ry[rows] * sign[:, None], norms[rows]
    hv = np.array([z_max] * h + [0.0] * h + [zd_max] * h + [-zd_min] * h + p.tolist() * h)
    codes = _fixed_codes(h, velocity_sources[1].code, velocity_sources[0].code, tuple(polygon.codes.tolist()))
    if extra:
        hv = np.concatenate([hv] + [he for _, he, _ in extra])
        codes = np.concatenate([codes] + [ce for _, _, ce in extra])
    contradiction = False
    top = norms.max()
    if norms.min() <= 1e-12 * top:  # a row without direction: true (dropped) or a contradiction
        keep = norms > 1e-12 * top
        contradiction = bool(np.any(hv[~keep] < -1e-12))
        G, hv, codes, norms = G[keep], hv[keep], codes[keep], norms[keep]
    T = np.eye(h + 1, h)
    T[h] = t_last
    m = G.shape[0]
    Gr, hr = np.empty((m + 1, h)), np.empty(m + 1)  # one spare row for the secondary QP's bound
    np.divide(G, norms[:, None], out=Gr[:m])
    np.divide(hv, norms, out=hr[:m])
    return LinearProgram(Gr[:m], hr[:m], codes, T, n_inequalities(h, e), contradiction, (Gr, hr))


@lru_cache(maxsize=256)
def _row_layout(h: int, n_rest: int) -> tuple[np.ndarray, np.ndarray]:
    """Which reduced row, and with which sign, each constraint row is (read-only, shared).

    The reduced rows are ``[z_2..z_{h+1}; zd_1..zd_h; rest]``; the constraints are
    ``[z; -z; zd; -zd; rest]``.
    """
    z, zd, rest = np.arange(h), np.arange(h, 2 * h), np.arange(2 * h, 2 * h + n_rest)
    rows = np.concatenate((z, z, zd, zd, rest))
    sign = np.concatenate((np.ones(h), -np.ones(h), np.ones(h), -np.ones(h), np.ones(n_rest)))
    rows.setflags(write=False)
    sign.setflags(write=False)
    return rows, sign


@lru_cache(maxsize=1024)
def _fixed_codes(h: int, upper_velocity: int, lower_velocity: int, edges: tuple[int, ...]) -> np.ndarray:
    """Limit codes of the rows: penetration, contact, velocity, then the polygon's edges step by step
    (read-only, shared: few combinations recur)."""
    codes = np.array([_PEN] * h + [_CON] * h + [upper_velocity] * h + [lower_velocity] * h + list(edges) * h,
                     dtype=np.int64)
    codes.setflags(write=False)
    return codes


_PEN, _CON = encode(Binding.PENETRATION, -1, 1), encode(Binding.CONTACT, -1, -1)


def secondary_objective(pred: Prediction, kind: str, f_des: float, T: np.ndarray | None = None
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Hessian and gradient (in ``x``) of the secondary cost, normalised, with a tiny effort term.

    The force cost does not see ``u_h``, so a small weight (1e-8 relative) on every variable keeps
    the QP strictly convex; the effort cost does not see ``zd_1`` (fixed by the primary), same fix.
    """
    n = pred.Z.shape[1]
    if kind == "force":  # sum (f_des - f_i)^2 = f_des^2 h - 2 f_des 1'F x + x'F'F x
        Fy = pred.F if T is None else pred.F @ T  # in the reduced variables x = T y
        H, g = 2.0 * Fy.T @ Fy, -2.0 * f_des * Fy.sum(axis=0)
    elif kind == "effort":  # sum u_i^2 with u_i = x_{i+1} / dt
        W = np.r_[0.0, np.full(n - 1, 2.0 / pred.dt**2)]
        H, g = (np.diag(W) if T is None else (T.T * W) @ T), np.zeros(n if T is None else T.shape[1])
    else:
        raise ValueError(f"unknown secondary objective {kind!r}")
    top = float(np.max(np.abs(np.diagonal(H)))) or 1.0
    H, g = H / top, g / top
    H.flat[::H.shape[0] + 1] += 1e-8
    return H, g


def primary_objective(lp: LinearProgram) -> np.ndarray:
    """Eq. 15's primary cost in ``y``: minimise ``-zd_1`` (``y_0 = zd_1``), i.e. maximise the pre-impact speed."""
    c = np.zeros(lp.G.shape[1])
    c[0] = -1.0
    return c


def secondary_problem(lp: LinearProgram, pred: Prediction, kind: str, f_des: float, v_floor: float
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The lexicographic second stage ``(H, g, G, hv)``: the secondary cost of
    :func:`secondary_objective` over the LP's rows plus ``zd_1 >= v_floor`` (m/s; the LP optimum
    minus the optimum tolerance). The extra row goes into the spare row :func:`assemble` left."""
    H, g = secondary_objective(pred, kind, f_des, lp.T)
    G, hv = lp.with_row()
    G[-1] = 0.0
    G[-1, 0] = -1.0  # -zd_1 <= -v_floor
    hv[-1] = -v_floor
    return H, g, G, hv
