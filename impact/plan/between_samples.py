"""What a plan does between its samples, and constraints that keep it safe there too.

Under zero-order hold the continuous state between samples is exact:
``s(t_i + tau) = Phi(tau) s_i + Gamma(tau) u_i``; the acceleration is
``zdd(t) = u_i - f(t) / m`` with ``f(t) = k z(t) + d zd(t)``, so the joint torques are
``M qdd(t) + h + J^T f(t)`` with ``J qdd(t) + Jdot qd = zdd(t)``. The constraints of
eq. 15 hold at the instants ``t_i`` (with the discrete, averaged acceleration);
:func:`evaluate` measures how far the continuous trajectory leaves every bound;
:func:`substep_rows` writes the same bounds at finer instants as rows linear in
the decision vector, the safe setting ``between_samples="fine"``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from impact.plan.binding import Binding, LimitSource, encode
from impact.plan.discretize import zoh
from impact.plan.mpc import Prediction
from impact.plan.polygon import JointRows, Polygon


@dataclass(frozen=True)
class BetweenSamples:
    """Largest excess of every bound over the continuous trajectory (0 when kept), SI units."""

    excess: dict[str, float]  # limit -> largest excess (m, m/s, rad/s^2 or N m)
    worst: str  # the limit with the largest relative excess ("" when all kept)
    worst_relative: float  # that excess divided by the limit's magnitude
    t: np.ndarray = field(repr=False)  # fine time grid, s (0 = contact)
    z: np.ndarray = field(repr=False)
    zd: np.ndarray = field(repr=False)
    zdd: np.ndarray = field(repr=False)  # continuous acceleration u - f/m
    f: np.ndarray = field(repr=False)

    @property
    def safe(self) -> bool:
        return not self.worst


def _substep_maps(stiffness: float, damping: float, mass: float, dt: float, r: int) -> tuple[np.ndarray, np.ndarray]:
    """``Phi(j dt/r)``, ``Gamma(j dt/r)`` for ``j = 0..r`` (powers of one hold of ``dt/r``)."""
    Phi1, Gam1 = zoh(stiffness, damping, mass, dt / r)
    Phis, Gams = [np.eye(2)], [np.zeros(2)]
    for _ in range(r):
        Phis.append(Phi1 @ Phis[-1])
        Gams.append(Phi1 @ Gams[-1] + Gam1)
    return np.array(Phis), np.array(Gams)


def continuous_maps(pred: Prediction, stiffness: float, damping: float, mass: float, r: int
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Linear maps from the decision vector to ``t, z, zd, zdd, f`` at ``t_i + j dt/r``, ``j = 0..r``.

    Arrays of shape ``(h, r+1, n)`` (times ``(h, r+1)``).
    """
    h, dt = pred.horizon, pred.dt
    n = pred.Z.shape[1]
    Phis, Gams = _substep_maps(stiffness, damping, mass, dt, r)
    S = np.stack([pred.Z[:h], pred.ZD[:h]], axis=1)  # (h, 2, n): s_i
    Ui = np.zeros((h, n))
    Ui[np.arange(h), np.arange(1, h + 1)] = 1.0 / dt  # u_i
    st = np.einsum("jab,ibn->ijan", Phis, S) + Gams[None, :, :, None] * Ui[:, None, None, :]
    z, zd = st[:, :, 0], st[:, :, 1]
    f = stiffness * z + damping * zd
    zdd = Ui[:, None, :] - f / mass
    t = (np.arange(h)[:, None] + np.arange(r + 1)[None, :] / r) * dt
    return t, z, zd, zdd, f


def evaluate(x: np.ndarray, pred: Prediction, stiffness: float, damping: float, mass: float, z_max: float,
             zd_min: float, zd_max: float, rows: JointRows, joint_names: tuple[str, ...], r: int = 50
             ) -> BetweenSamples:
    """Continuous-time check of a plan ``x`` on ``r`` points per step (hold exact at each)."""
    t, Zm, ZDm, ZDDm, Fm = continuous_maps(pred, stiffness, damping, mass, r)
    z, zd, zdd, f = (M @ x for M in (Zm, ZDm, ZDDm, Fm))  # (h, r+1)
    excess: dict[str, float] = {
        "penetration z_max (m)": float(max(0.0, z.max() - z_max)),
        "contact z >= 0 (m)": float(max(0.0, -z.min())),
        "velocity zd_max (m/s)": float(max(0.0, zd.max() - zd_max)),
        "velocity zd_min (m/s)": float(max(0.0, zd_min - zd.min())),
    }
    magnitude = {"penetration z_max (m)": max(z_max, 1e-6), "contact z >= 0 (m)": max(z_max, 1e-6),
                 "velocity zd_max (m/s)": abs(zd_max), "velocity zd_min (m/s)": abs(zd_min)}
    X = np.stack([zdd.ravel(), f.ravel()], axis=1)
    res = X @ rows.G.T - rows.g  # (points, rows) in the row's own units
    worst_row = res.max(axis=0)
    for j, src in enumerate(rows.sources):
        unit = {Binding.TORQUE: "N m", Binding.ACCELERATION: "rad/s^2", Binding.CONTACT: "N",
                Binding.FORCE: "N", Binding.CARTESIAN: "m/s^2"}.get(src.kind, "")
        key = f"{src.describe(joint_names)} ({unit})"
        excess[key] = max(excess.get(key, 0.0), float(max(0.0, worst_row[j])))
        # relative to the limit's own size; rows whose bound is ~0 (f >= 0) are measured per unit (1 N)
        magnitude[key] = max(abs(rows.g[j]), 1.0)
    rel = {k: v / magnitude[k] for k, v in excess.items()}
    worst = max(rel, key=lambda name: rel[name])
    worst_rel = rel[worst]
    if worst_rel <= 1e-7:
        worst, worst_rel = "", 0.0
    return BetweenSamples(excess, worst, float(worst_rel), t.ravel(), z.ravel(), zd.ravel(), zdd.ravel(), f.ravel())


def substep_rows(pred: Prediction, stiffness: float, damping: float, mass: float, r: int, z_max: float,
                 zd_min: float, zd_max: float, polygon: Polygon,
                 velocity_sources: tuple[LimitSource, LimitSource]) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Eq. 15's bounds at ``t_i + j dt/r`` with the continuous acceleration (the safe setting)."""
    _, Zm, ZDm, ZDDm, Fm = continuous_maps(pred, stiffness, damping, mass, r)
    n = Zm.shape[-1]
    Zi, ZDi = Zm[:, 1:].reshape(-1, n), ZDm[:, 1:].reshape(-1, n)  # interior and end points
    m = Zi.shape[0]
    pen, con = encode(Binding.PENETRATION, -1, 1), encode(Binding.CONTACT, -1, -1)
    out = [
        (Zi, np.full(m, z_max), np.full(m, pen)),
        (-Zi, np.zeros(m), np.full(m, con)),
        (ZDi, np.full(m, zd_max), np.full(m, velocity_sources[1].code)),
        (-ZDi, np.full(m, -zd_min), np.full(m, velocity_sources[0].code)),
    ]
    A, F = ZDDm.reshape(-1, n), Fm.reshape(-1, n)  # every sub-instant, the sample included
    P, p = polygon.P, polygon.p
    rows = (P[:, 0, None, None] * A[None] + P[:, 1, None, None] * F[None]).transpose(1, 0, 2).reshape(-1, n)
    out.append((rows, np.tile(p, A.shape[0]), np.tile(polygon.codes, A.shape[0])))
    return out
