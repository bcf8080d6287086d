"""The penetration-planning problem of paper eq. 15, built once, re-filled with numbers.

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

from dataclasses import dataclass

import casadi as ca
import numpy as np

from impact.plan.binding import Binding, LimitSource
from impact.plan.discretize import DiscreteModel
from impact.plan.polygon import Polygon


@dataclass(frozen=True)
class Prediction:
    """Linear maps from ``x`` to the planned quantities."""

    Z: np.ndarray  # (h+1, h+1): z_1..z_{h+1}
    ZD: np.ndarray  # (h+1, h+1): zd_1..zd_{h+1}
    ZDD: np.ndarray  # (h, h+1): discrete zdd_1..zdd_h
    F: np.ndarray  # (h, h+1): f_1..f_h
    H_force: np.ndarray  # (h+1, h+1) Hessian of sum (f_des - f_i)^2 per unit f_des^0
    g_force: np.ndarray  # (h+1,) gradient of it per unit f_des
    H_effort: np.ndarray  # (h+1, h+1) Hessian of sum u_i^2
    dt: float

    @property
    def horizon(self) -> int:
        return self.ZDD.shape[0]

    def inputs(self, x: np.ndarray) -> np.ndarray:
        """``u_1..u_h`` (m/s^2) from ``x``."""
        return x[1:] / self.dt


@dataclass(frozen=True)
class LinearProgram:
    """``G x <= hv`` (rows normalised), ``A x = b``, with a limit source per row."""

    G: np.ndarray
    hv: np.ndarray
    A: np.ndarray
    b: np.ndarray
    sources: tuple[LimitSource, ...]
    scale: np.ndarray  # physical rhs magnitude per row, for the sensitivity of the optimum
    n_inequalities: int  # the paper's count, z_1 rows included


class Eq15Structure:
    """Casadi build of the prediction maps for one horizon (built once, evaluated per solve)."""

    def __init__(self, horizon: int) -> None:
        if horizon < 1:
            raise ValueError("the horizon needs at least one step")
        self.horizon = h = int(horizon)
        A = ca.SX.sym("A", 2, 2)
        B = ca.SX.sym("B", 2)
        k, d, dt = ca.SX.sym("k"), ca.SX.sym("d"), ca.SX.sym("dt")
        x = ca.SX.sym("x", h + 1)
        s = ca.vertcat(0, x[0])  # s_1 = [0, zd_1]: contact happens now
        z, zd, zdd, f = [s[0]], [s[1]], [], []
        for i in range(h):
            u = x[i + 1] / dt
            s_next = ca.mtimes(A, s) + B * u  # eq. 5
            zdd.append((s_next[1] - s[1]) / dt)  # eq. 6: C s_i + D u_i
            f.append(k * s[0] + d * s[1])  # eq. 2, spec signs
            s = s_next
            z.append(s[0])
            zd.append(s[1])
        Zs, ZDs, ZDDs, Fs = (ca.vertcat(*v) for v in (z, zd, zdd, f))
        jac = lambda e: ca.jacobian(e, x)  # noqa: E731 - all maps are linear in x
        Fj = jac(Fs)
        H_force = 2 * ca.mtimes(Fj.T, Fj)
        g_force = -2 * ca.mtimes(Fj.T, ca.DM.ones(h))
        w = ca.vertcat(0, ca.DM.ones(h)) / dt**2
        H_effort = 2 * ca.diag(w)
        self._fn = ca.Function(
            "eq15_prediction", [A, B, k, d, dt],
            [jac(Zs), jac(ZDs), jac(ZDDs), Fj, H_force, g_force, H_effort],
            ["A", "B", "k", "d", "dt"], ["Z", "ZD", "ZDD", "F", "H_force", "g_force", "H_effort"],
        )

    def predict(self, model: DiscreteModel, stiffness: float, damping: float) -> Prediction:
        out = self._fn(model.A, model.B, stiffness, damping, model.dt)
        Z, ZD, ZDD, F, Hf, gf, He = (np.array(o) for o in out)
        return Prediction(Z, ZD, ZDD, F, Hf, gf.ravel(), He, model.dt)


def n_inequalities(horizon: int, n_edges: int) -> int:
    """The paper's count: ``4 (h+1) + n_edges h``."""
    return 4 * (horizon + 1) + n_edges * horizon


def assemble(pred: Prediction, z_max: float, zd_min: float, zd_max: float, polygon: Polygon,
             velocity_sources: tuple[LimitSource, LimitSource], extra: list[tuple[np.ndarray, np.ndarray,
                                                                                 list[LimitSource]]] | None = None
             ) -> LinearProgram:
    """Constraint rows of eq. 15 (see module docstring); ``extra`` rows are appended as given."""
    h = pred.horizon
    Zr = pred.Z[1:]
    rows = [Zr, -Zr, pred.ZD, -pred.ZD]
    rhs = [np.full(h, z_max), np.zeros(h), np.full(h + 1, zd_max), np.full(h + 1, -zd_min)]
    src: list[LimitSource] = (
        [LimitSource(Binding.PENETRATION, -1, 1)] * h + [LimitSource(Binding.CONTACT, -1, -1)] * h
        + [velocity_sources[1]] * (h + 1) + [velocity_sources[0]] * (h + 1)
    )
    mag = [np.full(h, z_max), np.zeros(h), np.full(h + 1, abs(zd_max)), np.full(h + 1, abs(zd_min))]
    P, p = polygon.P, polygon.p
    # P [zdd_i; f_i] <= p for i = 1..h, stacked step by step
    poly = (P[:, 0, None, None] * pred.ZDD[None] + P[:, 1, None, None] * pred.F[None]).transpose(1, 0, 2)
    rows.append(poly.reshape(-1, h + 1))
    rhs.append(np.tile(p, h))
    poly_sources = polygon.sources if len(polygon.sources) == P.shape[0] else (LimitSource(Binding.NONE),) * P.shape[0]
    src += list(poly_sources) * h
    mag.append(np.tile(np.abs(p), h))
    if extra:
        for Ge, he, se in extra:
            rows.append(Ge)
            rhs.append(he)
            src += se
            mag.append(np.abs(he))
    G = np.vstack(rows)
    hv = np.concatenate(rhs)
    norms = np.linalg.norm(G, axis=1)
    keep = norms > 0
    G, hv, norms = G[keep] / norms[keep, None], hv[keep] / norms[keep], norms[keep]
    sources = tuple(s for s, kk in zip(src, keep) if kk)
    scale = np.concatenate(mag)[keep]
    A = pred.ZD[h:h + 1] / np.linalg.norm(pred.ZD[h])  # terminal zd_{h+1} = 0
    return LinearProgram(G, hv, A, np.zeros(1), sources, scale, n_inequalities(h, P.shape[0]))


def secondary_objective(pred: Prediction, kind: str, f_des: float) -> tuple[np.ndarray, np.ndarray]:
    """Hessian and gradient (in ``x``) of the secondary cost, normalised, with a tiny effort term.

    The force cost does not see ``u_h``, so a small effort weight (1e-8 relative) keeps the QP
    strictly convex; the effort cost does not see ``zd_1`` (fixed by the primary), same fix.
    """
    n = pred.Z.shape[1]
    if kind == "force":
        H, g = pred.H_force.copy(), pred.g_force * f_des
    elif kind == "effort":
        H, g = pred.H_effort.copy(), np.zeros(n)
    else:
        raise ValueError(f"unknown secondary objective {kind!r}")
    top = float(np.max(np.abs(np.diag(H)))) or 1.0
    H, g = H / top, g / top
    H = H + 1e-8 * np.eye(n)
    return 0.5 * (H + H.T), g
