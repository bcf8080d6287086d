"""The planner's fast path, beside the reference path of :mod:`impact.plan.planner`.

Selected by ``PlanOptions(core="fast")``. Same problem, same answers (tested against the
reference on the 200-case correctness set, tests/test_plan_fast.py), built with the structure
of the problem instead of general array code:

* model terms: one Pinocchio pass (``computeAllTerms``) and the tool's frame Jacobian;
* everything after them: one call into the compiled core (:mod:`impact.plan._fastcore`, plain C
  over buffers this object owns, see _fastcore.c): the closed-form velocity bounds (eq. 10), the
  joint rows and the direct polygon (eqs. 12-13, the box-and-clip construction of
  :func:`impact.plan.polygon.direct_polygon`), the exact ZOH (eq. 5), the Toeplitz prediction maps
  and the normalised rows in the reduced variables, the secondary objective;
* the LP ``max zd_1``: a dense primal simplex (steepest-edge pricing, else Dantzig's) whose ratio
  test runs on the rows' structure (``G d`` for every row from one run of the ZOH recursion over the
  horizon), and whose answer is **certified** in the core before it is used (every row kept to
  1e-11, the rows having unit norm, so that zd_1 cannot pass the optimum by more than round-off;
  multipliers non-negative, stationarity and duality gap below 1e-10): a certified vertex is the LP
  optimum, whatever the algorithm that found it;
* the binding limit: the multipliers summed by limit in the core, in the reference's order of
  additions, and ranked there by a stable sort as the reference's ``sorted``; worded here;
* the secondary QP: Goldfarb-Idnani's dual active-set method in the core (started from the rows violated at the
  unconstrained minimum, taken in together and thinned to a dual-feasible set), its answer checked there
  (KKT: rows kept, multipliers >= 0, stationarity and complementarity below 1e-9), else DAQP on the
  same arrays, as in the reference; the trajectory from the same maps.

Whenever the core does not handle a case (qd != 0, self-motion references, Cartesian limits,
Bretl-Lall, sub-sample constraints, a polygon left to the careful construction, a degenerate
or empty problem, q outside its limits) or cannot certify its LP answer, :meth:`FastPath.solve`
returns ``None`` and the planner runs the reference path: the fast path never answers on its own
what it cannot prove (see ``tests/test_plan_fast.py``). Nothing is carried from one call to the
next but preallocated buffers, so an answer never depends on the calls before it.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from impact.material import Material
from impact.plan import solvers
from impact.plan.binding import Binding, decode
from impact.plan.mpc import n_inequalities
from impact.plan.polygon import Polygon
from impact.plan.result import PlanResult, PlanStatus, Trajectory

if TYPE_CHECKING:  # the planner imports this module; only its types are needed here
    from impact.plan.planner import PlanOptions
    from impact.robot import RobotModel

SOLVER_LABEL = "simplex (certified)"  # what PlanResult.solver says: the LP that gave v_max
CERTIFY_TOL = 1e-10  # the LP certificate's stationarity and duality gap (rows of unit norm): CERTIFY_TOL in C
KKT_TOL = 1e-9  # the QP's stationarity and complementarity (unit Hessian diagonal): KKT_TOL in _fastcore.h
LP_FEAS_TOL = 1e-11  # rows kept by a certified LP vertex (unit norm): LP_FEAS_TOL in _fastcore.h
_S = {"zd_min": 0, "zd_max": 1, "mass": 4, "edges": 5, "scale": 6, "rows": 8, "t_prepare": 9, "t_lp": 10,
      "t_qp": 11, "n_bind": 12, "qp_ok": 13}  # slots of the core's scalars (enum S_* in _fastcore.h)
_SECONDARY_CODE = {"none": 0, "force": 1, "effort": 2}


def available() -> bool:
    """Whether the compiled core is built (``pip install -e .`` builds it)."""
    try:
        from impact.plan import _fastcore  # type: ignore[attr-defined]  # noqa: F401 - a compiled extension, no stubs
    except ImportError:
        return False
    return True


def handles(options: PlanOptions) -> bool:
    """The options under which the fast path runs (else the reference path answers)."""
    o = options
    return (o.solver == "daqp" and not o.via_qpsolvers and o.polygon == "direct" and not o.cartesian
            and o.between_samples == "off" and o.horizon <= 2000)




@dataclass(frozen=True)
class SampleValue:
    """What a table build keeps of one plan (:meth:`FastPath.sample`)."""

    v_max: float  # m/s
    effective_mass: float  # kg
    binding: Binding


class FastPath:
    """Buffers and views of the compiled core for one robot and one set of options (one per thread)."""

    def __init__(self, robot: RobotModel, options: PlanOptions) -> None:
        from impact.plan import _fastcore  # type: ignore[attr-defined]  # a compiled extension, no stubs
        from impact.plan.planner import _describe  # the reference's wording of a limit (cached)

        self._core = _fastcore
        self._describe = _describe
        self.robot = robot
        self.options = options
        h = options.horizon
        lay = _fastcore.layout(h)
        self._lay = lay
        self._out = out = np.zeros(lay["total"])
        self._codes = np.zeros(lay["codes_total"], dtype=np.int64)
        self._work = np.zeros(lay["work"])
        rows_max = lay["rows_max"]
        self._rows_max = rows_max
        n1 = h + 1
        self._G = out[lay["G"]:lay["G"] + rows_max * h].reshape(rows_max, h)
        self._hv = out[lay["hv"]:lay["hv"] + rows_max]
        self._y, self._x = out[lay["y"]:lay["y"] + h], out[lay["x"]:lay["x"] + h]
        self._lam, self._lamq = out[lay["lam"]:lay["lam"] + rows_max], out[lay["lamq"]:lay["lamq"] + rows_max]
        self._H = out[lay["H"]:lay["H"] + h * h].reshape(h, h)
        self._g = out[lay["g"]:lay["g"] + h]
        self._scal = out[lay["scal"]:lay["scal"] + 16]
        self._traj = out[lay["traj"]:lay["traj"] + 3 * n1 + 3 * h]
        self._bind = out[lay["bind"]:lay["bind"] + 2 * rows_max]
        self._pcodes = self._codes[rows_max:]
        self._poly = lay["poly"]
        self._secondary = _SECONDARY_CODE[options.secondary]
        self._zeros = np.zeros(robot.nq)
        f_max = math.nan if options.force_max is None else float(options.force_max)
        # k, d, z_max (per call), dt, f_max, f_des, optimum and feasibility tolerances, test perturbation
        self._num = np.array([0.0, 0.0, 0.0, options.dt, f_max, options.f_des, options.optimum_tolerance,
                              options.feasibility_tolerance, 0.0])
        self._limits = robot.limits
        self._lims = self._pack_limits()
        self._words: dict[float, tuple[Binding, str]] = {}  # _word(): limit code (as the core's float) -> kind, wording
        self._terms_key: bytes | None = None  # sample(): the posture whose terms _terms holds
        self._terms: tuple[np.ndarray, np.ndarray, np.ndarray] = (np.zeros(0), np.zeros(0), np.zeros(0))

    def _refresh_limits(self) -> None:
        """A robot given new limits since the last call: pack them again."""
        if self.robot.limits is not self._limits:
            self._limits = self.robot.limits
            self._lims = self._pack_limits()

    def _pack_limits(self) -> np.ndarray:
        lim = self._limits
        return np.ascontiguousarray(np.concatenate([lim.q_min, lim.q_max, lim.qd_max, lim.qdd_max, lim.tau_max]),
                                    dtype=float)

    def solve(self, q: np.ndarray, material: Material, normal: np.ndarray) -> PlanResult | None:
        """The plan, or ``None`` when this path cannot answer with certainty (the caller then runs the
        reference path). Only for ``qd = 0`` without self-motion references (the table and bench case)."""
        o, robot = self.options, self.robot
        clock = time.perf_counter
        t0 = clock()
        q = np.asarray(q, dtype=float)
        if q.shape != self._zeros.shape:
            return None  # the reference words the error
        model, data = robot.model, robot.data
        pin.computeAllTerms(model, data, q, self._zeros)  # CRBA (upper triangle), nle, joint Jacobians
        pin.updateFramePlacements(model, data)
        J6 = pin.getFrameJacobian(model, data, robot.tool_id, pin.LOCAL_WORLD_ALIGNED)
        t1 = clock()
        rows = self._run(q, material, normal, J6, data.M, data.nle)
        if rows <= 0:
            return None  # not handled, or not certified: the reference path answers
        t2 = clock()
        sc = self._scal.tolist()  # the core's scalars as Python floats, read once (slots: _S)
        v = self._v_max()
        binding, detail, sens = self._binding(int(sc[_S["n_bind"]])) if o.binding else (Binding.NONE, "", {})
        t3 = clock()
        traj = self._trajectory(rows, sc[_S["qp_ok"]] != 0.0)
        e = int(sc[_S["edges"]])
        block = self._out[self._poly:self._poly + 5 * e].copy()
        polygon = Polygon(block[:2 * e].reshape(e, 2), block[2 * e:4 * e].reshape(e, 2), block[4 * e:],
                          self._pcodes[:e].copy(), "direct", 0.0, (sc[_S["scale"]], sc[_S["scale"] + 1]))
        t4 = clock()
        timings = {"model_terms": t1 - t0, "polygon": 0.0, "assembly": sc[_S["t_prepare"]], "lp": sc[_S["t_lp"]],
                   "binding": t3 - t2, "qp": sc[_S["t_qp"]] + (t4 - t3), "between": 0.0, "total": clock() - t0}
        return PlanResult(v_max=v, status=PlanStatus.OPTIMAL, reason="", binding=binding, binding_detail=detail,
                          effective_mass=sc[_S["mass"]], polygon=polygon, trajectory=traj,
                          velocity_bounds=(sc[_S["zd_min"]], sc[_S["zd_max"]]),
                          n_inequalities=n_inequalities(o.horizon, e), solver=SOLVER_LABEL, material=material,
                          timings=timings, sensitivities=sens)

    def sample(self, q: np.ndarray, material: Material, normal: np.ndarray) -> SampleValue | None:
        """:meth:`solve` for a table build: the same core call, the same certificate and the same binding rank,
        without the trajectory, the polygon, the limits' wording or the result object (``None``: the reference
        path answers). ``tests/test_tables_build_paths.py`` checks it against :meth:`solve`."""
        q = np.asarray(q, dtype=float)
        if q.shape != self._zeros.shape:
            return None
        if self._run(q, material, normal, *self._terms_at(q)) <= 0:
            return None
        binding = Binding.NONE
        if self.options.binding and self._scal[_S["n_bind"]] > 0:
            binding = self._word(float(self._bind[0]))[0]  # the core ranks the limits, largest first
        return SampleValue(self._v_max(), float(self._scal[_S["mass"]]), binding)

    def _run(self, q: np.ndarray, material: Material, normal: np.ndarray, J6: np.ndarray, M: np.ndarray,
             nle: np.ndarray) -> int:
        """The one core call of :meth:`solve` and :meth:`sample` (the limits packed again for a robot given new
        ones): the LP's rows (> 0), or <= 0 where the core does not handle or certify the case."""
        self._refresh_limits()
        num = self._num
        num[0], num[1], num[2] = material.stiffness, material.damping, material.max_penetration
        rows: int = self._core.solve(q, np.asarray(normal, dtype=float), J6, M, nle, self._lims, num,
                                     self._secondary, self.options.horizon, self._out, self._codes, self._work)
        return rows

    def _v_max(self) -> float:
        """zd_1 of the certified LP vertex, m/s (0 where it is the optimum: round-off may leave -1e-15)."""
        v = float(self._y[0])
        return 0.0 if v <= 1e-12 else v

    def _terms_at(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The tool Jacobian, mass matrix and nonlinear effects at ``q`` (qd = 0), as copies: a build solves
        many materials at one posture, so the last posture's terms are kept, keyed by the exact bytes of ``q``
        (the same inputs give the same terms: the answer still does not depend on earlier calls)."""
        key = q.tobytes()
        if self._terms_key != key:
            robot = self.robot
            model, data = robot.model, robot.data
            pin.computeAllTerms(model, data, q, self._zeros)
            pin.updateFramePlacements(model, data)
            J6 = pin.getFrameJacobian(model, data, robot.tool_id, pin.LOCAL_WORLD_ALIGNED)
            self._terms = (np.array(J6), np.array(data.M), np.array(data.nle))
            self._terms_key = key
        return self._terms

    def _binding(self, n_codes: int) -> tuple[Binding, str, dict[str, float]]:
        """The limit with the largest summed LP multiplier and the four largest, as
        :func:`impact.plan.planner._binding` ranks them: the core sums the multipliers by limit in the
        reference's order of additions and ranks the sums with a stable sort, as ``sorted(..., reverse=True)``
        does (ties keep the order in which the codes first appear, as the reference's dict does)."""
        if n_codes == 0:
            return Binding.NONE, "", {}
        top = min(n_codes, 4)
        rm = self._rows_max
        words = [self._word(c) for c in self._bind[:top].tolist()]
        sens = {w[1]: t for w, t in zip(words, self._bind[rm:rm + top].tolist())}
        return words[0][0], words[0][1], sens

    def _word(self, code: float) -> tuple[Binding, str]:
        """A limit code's kind and the reference's wording of it: a pure function of the code and the joint
        names, remembered per code (it changes no answer). The core hands codes over as floats (exact integers)."""
        word = self._words.get(code)
        if word is None:
            c = int(code)
            word = self._words[code] = (decode(c).kind, str(self._describe(c, self.robot.joint_names)))
        return word

    def _trajectory(self, rows: int, certified: bool) -> Trajectory:
        """The plan's trajectory (the core's block); if the core's QP answer was not certified, DAQP's on the
        same arrays, as in the reference, or the LP's vertex when DAQP fails too (as the reference)."""
        o, h = self.options, self.options.horizon
        if not certified:
            G, hv = self._G[:rows + 1], self._hv[:rows + 1]  # the LP's rows and the floor on zd_1 (set by the core)
            sol = solvers.solve(self._H, self._g, G, hv, solver="daqp")
            x = sol.x if sol.found and float((G @ sol.x - hv).max()) <= o.feasibility_tolerance else self._y
            self._core.trajectory(np.ascontiguousarray(x, dtype=float), h, o.dt, self._out)
        n1 = h + 1
        b = self._traj.copy()
        return Trajectory(t=b[:n1], z=b[n1:2 * n1], zd=b[2 * n1:3 * n1], zdd=b[3 * n1:3 * n1 + h],
                          f=b[3 * n1 + h:3 * n1 + 2 * h], u=b[3 * n1 + 2 * h:])
