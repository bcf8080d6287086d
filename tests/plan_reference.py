"""An independent statement of eq. 15, for the tests: plain numpy rows from the joint limits, scipy's HiGHS.

Nothing here uses impact.plan: the discretisation is scipy's expm, the velocity bounds
and the acceleration/force polygon are not formed; every joint row is written at every
step with ``qd = pinv(J) zd`` and ``qdd = pinv(J) zdd`` (``qd0 = qdd0 = 0``, ``qd = 0``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm
from scipy.optimize import linprog


@dataclass
class ReferencePlan:
    v: float  # optimum, m/s (nan when infeasible)
    status: int
    A: np.ndarray  # discrete model
    B: np.ndarray


def discrete(k: float, d: float, m: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    Mc = np.zeros((3, 3))
    Mc[:2, :2] = [[0.0, 1.0], [-k / m, -d / m]]
    Mc[1, 2] = 1.0
    E = expm(Mc * dt)
    return E[:2, :2], E[:2, 2]


def state_maps(A: np.ndarray, B: np.ndarray, h: int) -> np.ndarray:
    """(h+1, 2, h+1): s_i as a linear map of U = [zd_1, u_1..u_h]."""
    S = np.zeros((h + 1, 2, h + 1))
    S[0, 1, 0] = 1.0
    for i in range(h):
        S[i + 1] = A @ S[i]
        S[i + 1, :, i + 1] += B
    return S


def reference_lp(J, M, hvec, limits, k, d, z_max, h=20, dt=0.025, f_max=None, tau_scale=1.0,
                 jdot_qd=0.0) -> ReferencePlan:
    """max zd_1 with every joint row at every step; ``qdd = pinv(J) (zdd - Jdot qd)``."""
    m = 1.0 / (J @ np.linalg.solve(M, J))
    A, B = discrete(k, d, m, dt)
    S = state_maps(A, B, h)
    n = h + 1
    c = J / (J @ J)
    z, zd = S[:, 0, :], S[:, 1, :]  # (h+1, n)
    zdd = (zd[1:] - zd[:-1]) / dt  # (h, n)
    f = k * z[:h] + d * zd[:h]
    rows, rhs = [], []

    def both(G, lo, hi):
        rows.extend([G, -G])
        rhs.extend([hi, -lo])

    both(z[1:], np.zeros(h), np.full(h, z_max))
    tau_max = limits.tau_max * tau_scale
    for j in range(J.size):
        both(c[j] * zd, np.full(n, -limits.qd_max[j]), np.full(n, limits.qd_max[j]))
        shift = c[j] * jdot_qd  # qdd_j = c_j zdd - c_j Jdot qd
        both(c[j] * zdd, np.full(h, -limits.qdd_max[j] + shift), np.full(h, limits.qdd_max[j] + shift))
        tau = (M @ c)[j] * zdd + J[j] * f  # + hvec[j] - (M c)_j Jdot qd
        t0 = hvec[j] - (M @ c)[j] * jdot_qd
        both(tau, np.full(h, -tau_max[j] - t0), np.full(h, tau_max[j] - t0))
    rows.append(-f)
    rhs.append(np.zeros(h))
    if f_max is not None:
        rows.append(f)
        rhs.append(np.full(h, f_max))
    G = np.vstack(rows)
    g = np.concatenate(rhs)
    cost = np.zeros(n)
    cost[0] = -1.0
    res = linprog(cost, A_ub=G, b_ub=g, A_eq=zd[h:h + 1], b_eq=[0.0], bounds=(None, None), method="highs",
                  options={"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10})
    return ReferencePlan(float(res.x[0]) if res.status == 0 else float("nan"), res.status, A, B)


def trajectory_violation(traj, J, M, hvec, limits, k, d, z_max, A, B, f_max=None) -> dict[str, float]:
    """Largest relative violation of every constraint by a planned trajectory (0 when kept)."""
    c = J / (J @ J)
    dt = traj.t[1] - traj.t[0]
    out = {}
    s = np.stack([traj.z, traj.zd], axis=1)
    pred = s[:-1] @ A.T + np.outer(traj.u, B)
    out["dynamics"] = float(np.max(np.abs(pred - s[1:]) / np.array([max(z_max, 1e-3), 1.0])))
    out["start"] = abs(traj.z[0])
    out["terminal"] = abs(traj.zd[-1])
    out["z_max"] = max(0.0, float(np.max(traj.z) - z_max)) / max(z_max, 1e-6)
    out["z_min"] = max(0.0, float(-np.min(traj.z))) / max(z_max, 1e-6)
    qd = np.outer(traj.zd, c)
    out["velocity"] = max(0.0, float(np.max(np.abs(qd) / limits.qd_max)) - 1.0)
    zdd = (traj.zd[1:] - traj.zd[:-1]) / dt
    out["zdd_consistent"] = float(np.max(np.abs(zdd - traj.zdd))) / max(1.0, float(np.max(np.abs(zdd))))
    f = k * traj.z[:-1] + d * traj.zd[:-1]
    out["f_consistent"] = float(np.max(np.abs(f - traj.f))) / max(1.0, float(np.max(np.abs(f))))
    qdd = np.outer(zdd, c)
    out["acceleration"] = max(0.0, float(np.max(np.abs(qdd) / limits.qdd_max)) - 1.0)
    tau = qdd @ M.T + hvec + np.outer(f, J)
    out["torque"] = max(0.0, float(np.max(np.abs(tau) / limits.tau_max)) - 1.0)
    out["contact"] = max(0.0, float(-np.min(f)))
    if f_max is not None:
        out["force"] = max(0.0, float(np.max(f)) - f_max) / max(f_max, 1.0)
    return out
