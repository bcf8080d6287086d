"""The planner's fast path, beside the reference path of :mod:`impact.plan.planner`.

Selected by ``PlanOptions(core="fast")``. Same problem, same answers (tested against the
reference on the 200-case correctness set, tests/test_plan_fast.py), built with the structure
of the problem instead of general array code:

* model terms: one Pinocchio pass (``computeAllTerms``), as ``RobotModel.contact_terms``;
* limits, polygon and eq. 15's rows: one call into the compiled core
  (:mod:`impact.plan._fastcore`, plain C over caller-owned buffers): the closed-form velocity
  bounds (eq. 10), the joint rows and the direct polygon (eqs. 12-13, the box-and-clip
  construction of :func:`impact.plan.polygon.direct_polygon`), the exact ZOH (eq. 5), the
  Toeplitz prediction maps and the normalised rows in the reduced variables, the secondary
  objective;
* the LP ``max zd_1``: a dense primal simplex in the core, whose answer is **certified** here
  (every row kept to the feasibility tolerance, multipliers non-negative, stationarity and
  duality gap below 1e-10): a certified vertex is the LP optimum, whatever the back end;
* the secondary QP: Goldfarb-Idnani's dual active-set method in the core, its answer certified
  here (KKT: rows kept, multipliers >= 0, stationarity and complementarity below 1e-9), else
  DAQP on the same arrays, as in the reference;
* the binding limit: the reference's aggregation of the LP multipliers.

Whenever the core does not handle a case (qd != 0, self-motion references, Cartesian limits,
Bretl-Lall, sub-sample constraints, a polygon left to the careful construction, a degenerate
or empty problem) or cannot certify its LP answer, :meth:`FastPath.solve` returns ``None``
and the planner runs the reference path: the fast path never answers on its own what it cannot
prove (see ``tests/test_plan_fast.py``).
"""
from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from impact.material import Material
from impact.plan import solvers
from impact.plan.binding import Binding
from impact.plan.mpc import LinearProgram, n_inequalities
from impact.plan.polygon import Polygon
from impact.plan.result import PlanResult, PlanStatus, Trajectory

if TYPE_CHECKING:  # the planner imports this module; only its types are needed here
    from impact.plan.planner import PlanOptions
    from impact.robot import RobotModel

SOLVER_LABEL = "simplex (certified)"  # what PlanResult.solver says: the LP that gave v_max
CERTIFY_TOL = 1e-10  # stationarity residual and duality gap of the LP certificate (rows of unit norm)
KKT_TOL = 1e-9  # stationarity and complementarity of the secondary QP's answer (unit Hessian diagonal)
_SECONDARY_CODE = {"none": 0, "force": 1, "effort": 2}


def available() -> bool:
    """Whether the compiled core is built (``pip install -e .`` builds it)."""
    try:
        from impact.plan import _fastcore  # noqa: F401
    except ImportError:
        return False
    return True


def handles(options: PlanOptions) -> bool:
    """The options under which the fast path runs (else the reference path answers)."""
    o = options
    return (o.solver == "daqp" and not o.via_qpsolvers and o.polygon == "direct" and not o.cartesian
            and o.between_samples == "off" and o.horizon <= 2000)


class FastPath:
    """Buffers and views of the compiled core for one robot and one set of options (one per thread)."""

    def __init__(self, robot: RobotModel, options: PlanOptions) -> None:
        from impact.plan import _fastcore

        self._core = _fastcore
        self.robot = robot
        self.options = options
        h = options.horizon
        lay = _fastcore.layout(h)
        self._lay = lay
        self._out = np.zeros(lay["total"])
        self._codes = np.zeros(lay["codes_total"], dtype=np.int64)
        self._y = np.zeros(h)
        self._x = np.zeros(h)
        rows_max = (lay["hv"] - lay["G"]) // h
        self._rows_max = rows_max
        self._lam = np.zeros(rows_max)  # the LP's multipliers
        self._lamq = np.zeros(rows_max)  # the secondary QP's
        self._work = np.zeros(3 * h * h + 5 * rows_max + 8 * h + 8)  # see _fastcore.lp and .qp
        out = self._out
        n1 = h + 1
        self._G = out[lay["G"]:lay["G"] + rows_max * h].reshape(rows_max, h)
        self._hv = out[lay["hv"]:lay["hv"] + rows_max]
        self._maps = tuple(out[lay[k]:lay[k] + n * n1].reshape(n, n1)
                           for k, n in (("Z", n1), ("ZD", n1), ("ZDD", h), ("F", h)))
        self._tlast = out[lay["tlast"]:lay["tlast"] + h]
        self._H = out[lay["H"]:lay["H"] + h * h].reshape(h, h)
        self._g = out[lay["g"]:lay["g"] + h]
        self._scal = out[lay["scal"]:lay["scal"] + 16]
        self._zeros = np.zeros(robot.nq)
        self._times = np.arange(h + 1) * options.dt

    def solve(self, q: np.ndarray, material: Material, normal: np.ndarray) -> PlanResult | None:
        """The plan, or ``None`` when this path cannot answer with certainty (the caller then runs the
        reference path). Only for ``qd = 0`` without self-motion references (the table and bench case)."""
        o, robot = self.options, self.robot
        clock = time.perf_counter
        t0 = clock()
        lim = robot.limits
        q = np.asarray(q, dtype=float)
        if not (q.shape == lim.q_min.shape and ((q >= lim.q_min) & (q <= lim.q_max)).all()):
            return None  # the reference words the error
        nrm = np.asarray(normal, dtype=float).reshape(3)
        length = math.sqrt(float(nrm.dot(nrm)))
        if not (math.isfinite(length) and length >= 1e-12):
            return None
        model, data = robot.model, robot.data
        pin.computeAllTerms(model, data, q, self._zeros)  # CRBA (upper triangle), nle, joint Jacobians
        pin.updateFramePlacements(model, data)
        J = (nrm / length).dot(pin.getFrameJacobian(model, data, robot.tool_id, pin.LOCAL_WORLD_ALIGNED)[:3])
        M = np.ascontiguousarray(data.M)
        t1 = clock()
        f_max = math.nan if o.force_max is None else float(o.force_max)
        k, d, z_max = float(material.stiffness), float(material.damping), float(material.max_penetration)
        rows = self._core.prepare(J, M, data.nle, lim.qd_max, lim.qdd_max, lim.tau_max, k, d, z_max, o.dt, f_max,
                                  o.f_des, _SECONDARY_CODE[o.secondary], o.horizon, self._out, self._codes)
        if rows <= 0:
            return None
        t2 = clock()
        h = o.horizon
        G, hv, y, lam = self._G[:rows], self._hv[:rows], self._y, self._lam[:rows]
        if self._core.lp(G, hv, rows, h, y, lam, self._work) < 0:
            return None
        if not self._certified(G, hv, y, lam, o.feasibility_tolerance):
            return None
        t3 = clock()
        v = float(y[0])
        if v <= 1e-12:  # zd_1 = 0 is the optimum (round-off may leave -1e-15)
            v = 0.0
        lp = LinearProgram(G, hv, self._codes[:rows], self._T(), rows, False,
                           (self._G[:rows + 1], self._hv[:rows + 1]))
        binding, detail, sens = (Binding.NONE, "", {})
        if o.binding:
            from impact.plan.planner import _binding  # the reference's own aggregation

            binding, detail, sens = _binding(lp, y, lam, robot.joint_names)
        t4 = clock()
        y_plan = y
        if o.secondary != "none":
            y2 = self._secondary(rows, y[0] - o.optimum_tolerance)
            if y2 is not None:
                y_plan = y2
        x = np.empty(h + 1)
        x[:h] = y_plan
        x[h] = float(self._tlast @ y_plan)
        t5 = clock()
        scal = self._scal
        e = int(scal[5])
        lay = self._lay
        polygon = Polygon(self._out[lay["verts"]:lay["verts"] + 2 * e].reshape(e, 2).copy(),
                          self._out[lay["P"]:lay["P"] + 2 * e].reshape(e, 2).copy(),
                          self._out[lay["p"]:lay["p"] + e].copy(), self._codes[-lay["vert_max"]:][:e].copy(),
                          "direct", 0.0, (float(scal[6]), float(scal[7])))
        Z, ZD, ZDD, F = self._maps
        traj = Trajectory(t=self._times.copy(), z=Z @ x, zd=ZD @ x, zdd=ZDD @ x, f=F @ x, u=x[1:] / o.dt)
        timings = {"model_terms": t1 - t0, "polygon": 0.0, "assembly": t2 - t1, "lp": t3 - t2, "binding": t4 - t3,
                   "qp": t5 - t4, "between": 0.0}
        timings["total"] = clock() - t0
        return PlanResult(v_max=v, status=PlanStatus.OPTIMAL, reason="", binding=binding, binding_detail=detail,
                          effective_mass=float(scal[4]), polygon=polygon, trajectory=traj,
                          velocity_bounds=(float(scal[0]), float(scal[1])), n_inequalities=n_inequalities(h, e),
                          solver=SOLVER_LABEL, material=material, timings=timings,
                          sensitivities=sens)

    @staticmethod
    def _certified(G: np.ndarray, hv: np.ndarray, y: np.ndarray, lam: np.ndarray, feas_tol: float) -> bool:
        """Primal feasibility (every row to ``feas_tol``), dual feasibility (multipliers >= 0), stationarity
        ``G^T lam = e_0`` and the duality gap ``hv . lam - y_0``: together they prove ``y_0`` is the LP optimum."""
        if not (float((G @ y - hv).max()) <= feas_tol and float(lam.min()) >= -CERTIFY_TOL):  # NaN fails too
            return False
        r = lam @ G
        r[0] -= 1.0
        gap = float(hv @ lam) - float(y[0])
        return float(np.abs(r).max()) <= CERTIFY_TOL and abs(gap) <= CERTIFY_TOL * max(1.0, abs(float(y[0])))

    def _kkt(self, G: np.ndarray, hv: np.ndarray, x: np.ndarray, lam: np.ndarray) -> bool:
        """The QP's optimality conditions: rows kept, multipliers >= 0, ``H x + g + G^T lam = 0``, complementarity
        (the objective is scaled to a unit Hessian diagonal, the rows to unit norm)."""
        slack = hv - G @ x
        if not (float(-slack.min()) <= self.options.feasibility_tolerance and float(lam.min()) >= -CERTIFY_TOL):
            return False  # (NaN fails too)
        grad = self._H @ x + self._g + lam @ G
        return float(np.abs(grad).max()) <= KKT_TOL and abs(float(lam @ slack)) <= KKT_TOL

    def _T(self) -> np.ndarray:
        h = self.options.horizon
        T = np.eye(h + 1, h)
        T[h] = self._tlast
        return T

    def _secondary(self, rows: int, v_floor: float) -> np.ndarray | None:
        """The lexicographic QP of the reference (:func:`impact.plan.mpc.secondary_problem`) on the core's rows:
        Goldfarb-Idnani in the core, its answer certified (KKT), else DAQP as in the reference."""
        G, hv = self._G[:rows + 1], self._hv[:rows + 1]
        G[-1] = 0.0
        G[-1, 0] = -1.0  # -zd_1 <= -v_floor
        hv[-1] = -v_floor
        x, lam = self._x, self._lamq[:rows + 1]
        if self._core.qp(self._H, self._g, G, hv, rows + 1, self.options.horizon, x, lam, self._work) >= 0 \
                and self._kkt(G, hv, x, lam):
            return x.copy()
        sol = solvers.solve(self._H, self._g, G, hv, solver="daqp")
        if not sol.found or float((G @ sol.x - hv).max()) > self.options.feasibility_tolerance:
            return None
        return sol.x
