"""The support LP of eq. 12: the point of the polygon farthest along a direction (Bretl-Lall's oracle)."""
from __future__ import annotations

import numpy as np
from scipy.optimize import linprog

from impact.plan.solvers import solve_lp
from impact.plan.velocity_bounds import nullspace_projector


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
            res = linprog(c, A_ub=self.G, b_ub=self.hvec, A_eq=self.Aeq, b_eq=self.beq,
                          bounds=list(zip(self.lb, self.ub)), method="highs")
            if res.status != 0:
                return None
            v = res.x
        else:
            lb = np.where(np.isfinite(self.lb), self.lb, -1e6)
            ub = np.where(np.isfinite(self.ub), self.ub, 1e6)
            v = solve_lp(c, self.G, self.hvec, self.Aeq, self.beq, lb, ub, solver=self.lp)
            if v is None:
                return None
        return np.array([v[n + 1], v[n]])
