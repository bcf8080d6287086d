"""The planner: model terms -> contact-space limits -> eq. 15 LP -> secondary QP.

:class:`Planner` builds the casadi structure of eq. 15 once (per horizon) and
re-solves it with the numbers of each configuration and material. It is cheap
to create one per worker process, and it pickles (the casadi part is rebuilt).
"""
from __future__ import annotations

import time
from typing import Any
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np
from scipy.optimize import nnls

from impact.errors import PlanError
from impact.material import Material
from impact.plan import fast, solvers
from impact.plan.between_samples import evaluate, substep_rows
from impact.plan.binding import Binding, LimitSource, decode, encode
from impact.plan.discretize import discretize
from impact.plan.mpc import Eq15Structure, LinearProgram, Prediction, assemble, primary_objective, secondary_problem
from impact.plan.polygon import Eq12Support, JointRows, Polygon, bretl_lall, direct_polygon, joint_rows
from impact.plan.result import PlanResult, PlanStatus, Trajectory
from impact.robot import ContactTerms, RobotModel
from impact.plan.velocity_bounds import consistent_reference, interval_bounds, pinv_row

DEFAULT_NORMAL = np.array([0.0, 0.0, -1.0])
SECONDARY = ("force", "effort", "none")
BETWEEN = ("off", "report", "fine", "tighten")
POLYGON_METHODS = ("direct", "bretl-lall")
CORES = ("reference", "fast")


@dataclass(frozen=True)
class PlanOptions:
    """Settings of the planner (SI units)."""

    horizon: int = 20  # h, steps
    dt: float = 0.025  # s, sample time of the plan
    f_des: float = 60.0  # N, target force of the secondary objective "force"
    secondary: str = "force"  # "force": min sum (f_des - f_i)^2 | "effort": min sum u_i^2 | "none"
    force_max: float | None = None  # N, optional bound f <= f_max in the polygon
    solver: str = "daqp"  # qpsolvers back end: "daqp" | "piqp" | "highs"
    via_qpsolvers: bool = False  # daqp: through qpsolvers' interface instead of the direct call (same answer)
    between_samples: str = "off"  # "off" | "report" (evaluate) | "fine" (constrain sub-samples) | "tighten"
    substeps: int = 10  # sub-samples per step for "fine"/"tighten"
    evaluation_substeps: int = 50  # points per step of the continuous-time evaluation
    polygon: str = "direct"  # "direct" (exact, from the joint rows) | "bretl-lall" (repeated LPs of eq. 12)
    polygon_tolerance: float = 1e-6  # Bretl-Lall stop: outer minus inner area, axes scaled to unit extent
    polygon_max_vertices: int | None = None  # Bretl-Lall: stop at this many vertices (paper: 6)
    polygon_lp: str = "daqp"  # LP back end of Bretl-Lall's support queries ("highs" = scipy's HiGHS)
    optimum_tolerance: float = 1e-7  # m/s: the secondary QP keeps zd_1 >= v_max - this
    feasibility_tolerance: float = 1e-7  # normalised rows: a solver answer violating more is refused
    cartesian: bool = False  # also map the Cartesian tool velocity/acceleration limits
    binding: bool = True  # find which limit binds (from the LP multipliers)
    core: str = "reference"  # "reference" (plain Python/numpy) | "fast" (impact.plan.fast, compiled, certified)

    def __post_init__(self) -> None:
        if self.horizon < 1:
            raise PlanError(f"horizon must be at least 1 step, got {self.horizon}")
        if not (np.isfinite(self.dt) and self.dt > 0):
            raise PlanError(f"dt must be a positive number of seconds, got {self.dt}")
        if self.secondary not in SECONDARY:
            raise PlanError(f"secondary must be one of {', '.join(SECONDARY)}, got {self.secondary!r}")
        if self.between_samples not in BETWEEN:
            raise PlanError(f"between_samples must be one of {', '.join(BETWEEN)}, got {self.between_samples!r}")
        if self.polygon not in POLYGON_METHODS:
            raise PlanError(f"polygon must be one of {', '.join(POLYGON_METHODS)}, got {self.polygon!r}")
        if self.force_max is not None and not self.force_max >= 0:
            raise PlanError(f"force_max must be >= 0 N, got {self.force_max}")
        if self.substeps < 1 or self.evaluation_substeps < 1:
            raise PlanError("substeps must be at least 1")
        solvers.check_backend(self.solver)
        if self.core not in CORES:
            raise PlanError(f"core must be one of {', '.join(CORES)}, got {self.core!r}")


@dataclass(frozen=True)
class ContactLimits:
    """The material-independent part of a solve: model terms and contact-space limits."""

    terms: ContactTerms
    velocity_bounds: tuple[float, float]  # (zd_min, zd_max), m/s
    velocity_sources: tuple[LimitSource, LimitSource]  # the joints that set them
    rows: JointRows  # the joint limits as half-planes in (zdd, f)
    polygon: Polygon
    timings: dict[str, float]


class Planner:
    """Plans the safe pre-impact velocity of one robot (see module docstring)."""

    def __init__(self, robot: RobotModel, options: PlanOptions | None = None) -> None:
        self.robot = robot
        self.options = options or PlanOptions()
        self._structure = Eq15Structure(self.options.horizon)
        self._fast = _fast_path(robot, self.options)

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state.pop("_structure")
        state.pop("_fast", None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._structure = Eq15Structure(self.options.horizon)
        self._fast = _fast_path(self.robot, self.options)

    def with_options(self, **changes: Any) -> "Planner":
        """A planner with some options changed (rebuilds the structure only if the horizon changes)."""
        new = Planner.__new__(Planner)
        new.robot = self.robot
        new.options = replace(self.options, **changes)
        new._structure = self._structure if new.options.horizon == self.options.horizon else Eq15Structure(
            new.options.horizon)
        new._fast = _fast_path(self.robot, new.options)
        return new

    # -- stages ---------------------------------------------------------------
    def limits(self, q: np.ndarray, normal: np.ndarray = DEFAULT_NORMAL, qd: np.ndarray | None = None,
               qd0: np.ndarray | None = None, qdd0: np.ndarray | None = None) -> "ContactLimits":
        """Contact-space limits at ``(q, qd)`` along ``normal``: velocity bounds and the polygon.

        They do not depend on the material: compute them once and pass them to :meth:`solve`
        (``limits=``) for several materials at one configuration.
        """
        o, robot = self.options, self.robot
        t0 = time.perf_counter()
        lim = robot.limits
        q_arr = np.asarray(q, dtype=float)
        if not (q_arr.shape == lim.q_min.shape and ((q_arr >= lim.q_min) & (q_arr <= lim.q_max)).all()):
            q_arr = robot.check_configuration(q)  # the slow path says what is wrong (NaN fails above)
        terms = robot.contact_terms(q_arr, normal, qd)
        t1 = time.perf_counter()
        J = terms.J
        qd0 = None if qd0 is None else consistent_reference(J, qd0, "qd0")
        qdd0 = None if qdd0 is None else consistent_reference(J, qdd0, "qdd0")
        zd_min, zd_max, j_lo, j_hi = interval_bounds(J, lim.qd_max, qd0)
        vel_src = (decode(encode(Binding.VELOCITY, j_lo, -1)), decode(encode(Binding.VELOCITY, j_hi, 1)))
        zdd_abs = None
        if o.cartesian and lim.cartesian is not None:
            J6 = robot.tool_jacobian(q_arr)
            c = pinv_row(J)
            lin, ang = float(np.linalg.norm(J6[:3] @ c)), float(np.linalg.norm(J6[3:] @ c))
            cart = lim.cartesian
            v_cart = min(cart.velocity / lin, cart.angular_velocity / max(ang, 1e-12))
            if v_cart < zd_max:
                zd_max = v_cart
                vel_src = (vel_src[0], LimitSource(Binding.CARTESIAN, -1, 1))
            if v_cart < -zd_min:
                zd_min = -v_cart
                vel_src = (LimitSource(Binding.CARTESIAN, -1, -1), vel_src[1])
            zdd_abs = min(cart.acceleration / lin, cart.angular_acceleration / max(ang, 1e-12))
        rows = joint_rows(J, terms.M, terms.h, terms.jdot_qd, lim.qdd_max, lim.tau_max, qdd0, o.force_max, zdd_abs)
        if o.polygon == "direct":
            polygon = direct_polygon(rows)
        else:
            support = Eq12Support(J, terms.M, terms.h, terms.jdot_qd, lim.qdd_max, lim.tau_max, qdd0, o.force_max,
                                  lp=o.polygon_lp)
            polygon = bretl_lall(support, o.polygon_tolerance, o.polygon_max_vertices, rows=rows)
        t2 = time.perf_counter()
        return ContactLimits(terms, (zd_min, zd_max), vel_src, rows, polygon,
                             {"model_terms": t1 - t0, "polygon": t2 - t1})

    def solve(self, q: np.ndarray, material: Material, normal: np.ndarray = DEFAULT_NORMAL,
              qd: np.ndarray | None = None, qd0: np.ndarray | None = None,
              qdd0: np.ndarray | None = None, limits: "ContactLimits | None" = None) -> PlanResult:
        """Maximum safe pre-impact velocity at ``q`` (rad) for ``material`` along ``normal``.

        ``limits`` (from :meth:`limits` at the same ``q``, ``normal``, ``qd``) skips their computation.
        """
        o = self.options
        if self._fast is not None and limits is None and qd0 is None and qdd0 is None and (qd is None or not np.any(qd)):
            fast = self._fast.solve(q, material, normal)
            if fast is not None:  # certified; otherwise the reference path below answers
                return fast
        clock = time.perf_counter
        t0 = clock()
        cl = limits if limits is not None else self.limits(q, normal, qd, qd0, qdd0)
        terms, (zd_min, zd_max), vel_src, rows, polygon = cl.terms, cl.velocity_bounds, cl.velocity_sources, \
            cl.rows, cl.polygon
        t1 = clock()
        timings = dict(cl.timings) if limits is None else {"model_terms": 0.0, "polygon": 0.0}
        m = terms.effective_mass
        k, d, z_max = material.stiffness, material.damping, material.max_penetration

        def infeasible(reason: str, n_ineq: int = 0, solver: str = o.solver) -> PlanResult:
            return PlanResult(v_max=0.0, status=PlanStatus.INFEASIBLE, reason=reason, binding=Binding.NONE,
                              binding_detail="none (infeasible)", effective_mass=m, polygon=polygon, trajectory=None,
                              velocity_bounds=(zd_min, zd_max), n_inequalities=n_ineq, solver=solver,
                              material=material, timings=timings)

        if polygon.empty:
            return infeasible(_empty_polygon_reason(terms, self.robot))
        if not (zd_min <= 0.0 <= zd_max):
            return infeasible("the self-motion reference qd0 already violates a joint velocity limit")

        pred = self._structure.predict(discretize(k, d, m, o.dt), k, d)
        extra = None
        if o.between_samples == "fine":
            extra = substep_rows(pred, k, d, m, o.substeps, z_max, zd_min, zd_max, polygon, vel_src)
        lp = assemble(pred, z_max, zd_min, zd_max, polygon, vel_src, extra)
        t2 = clock()
        timings["assembly"] = t2 - t1
        y, z_dual, used = (None, None, o.solver) if lp.contradiction else self._primary(lp)
        t3 = clock()
        timings["lp"] = t3 - t2
        if y is None:
            return infeasible(_infeasible_reason(rows, terms, self.robot, o), lp.n_inequalities, used)

        if o.between_samples == "tighten":
            y, z_dual, lp, used = self._tighten(y, lp, pred, k, d, m, z_max, zd_min, zd_max, polygon, vel_src, rows)
            if y is None:
                return infeasible("no plan keeps the limits between samples after tightening", lp.n_inequalities,
                                  used)

        return self._optimal(lp, pred, y, z_dual, used, material, cl, timings, (t0, t3))

    def _optimal(self, lp: LinearProgram, pred: Prediction, y: np.ndarray, z_dual: np.ndarray | None, used: str,
                 material: Material, cl: "ContactLimits", timings: dict[str, float], clocks: tuple[float, float]
                 ) -> PlanResult:
        """The plan of an optimal LP answer ``y``: its binding limit, the secondary QP, the between-sample check.

        ``clocks``: when the solve started and when its LP ended (the binding's timing counts from there).
        """
        o, clock = self.options, time.perf_counter
        k, d, z_max = material.stiffness, material.damping, material.max_penetration
        m, (zd_min, zd_max) = cl.terms.effective_mass, cl.velocity_bounds
        t0, t3 = clocks
        v = float(y[0])
        if v <= 1e-12:  # zd_1 = 0 is the optimum (round-off may leave -1e-15)
            v = 0.0
        binding, detail = Binding.NONE, ""
        sens: dict[str, float] = {}
        if o.binding:
            binding, detail, sens = _binding(lp, y, z_dual, self.robot.joint_names)
        t4 = clock()
        timings["binding"] = t4 - t3
        y_plan = y
        if o.secondary != "none":
            y2 = self._secondary(lp, pred, y[0])
            if y2 is not None:
                y_plan = y2
        x_plan = lp.T @ y_plan
        t5 = clock()
        timings["qp"] = t5 - t4
        between = None
        if o.between_samples != "off":
            between = evaluate(x_plan, pred, k, d, m, z_max, zd_min, zd_max, cl.rows, self.robot.joint_names,
                               o.evaluation_substeps)
        timings["between"] = clock() - t5
        timings["total"] = clock() - t0
        return PlanResult(v_max=v, status=PlanStatus.OPTIMAL, reason="", binding=binding, binding_detail=detail,
                          effective_mass=m, polygon=cl.polygon, trajectory=_trajectory(pred, x_plan),
                          velocity_bounds=(zd_min, zd_max), n_inequalities=lp.n_inequalities, solver=used,
                          material=material, between=between, timings=timings, sensitivities=sens)

    # -- the two optimisations -------------------------------------------------
    def _violation(self, G: np.ndarray, hv: np.ndarray, y: np.ndarray) -> float:
        """Largest excess of ``G y <= hv`` (0 when every row holds)."""
        return max(float((G @ y - hv).max()), 0.0)

    def _primary(self, lp: LinearProgram) -> tuple[np.ndarray | None, np.ndarray | None, str]:
        """``max zd_1`` (an LP): ``(y, multipliers, back end used)``; an answer that is refused (violates a
        row by more than the feasibility tolerance) or a failure is re-solved with HiGHS before giving up."""
        c = primary_objective(lp)
        tol = self.options.feasibility_tolerance
        used = self.options.solver
        sol = solvers.solve(None, c, lp.G, lp.hv, solver=used, via_qpsolvers=self.options.via_qpsolvers)
        refused = not sol.found or sol.x is None or self._violation(lp.G, lp.hv, sol.x) > tol
        if refused and used != "highs":
            sol = solvers.solve(None, c, lp.G, lp.hv, solver="highs")
            used = f"{used} (confirmed by highs)"
            refused = not sol.found or sol.x is None or self._violation(lp.G, lp.hv, sol.x) > tol
        if refused:
            return None, None, used
        return sol.x, sol.z, used

    def _secondary(self, lp: LinearProgram, pred: Prediction, v: float) -> np.ndarray | None:
        """Lexicographic step: keep ``zd_1 >= v - optimum_tolerance``, minimise the secondary cost."""
        o = self.options
        H, g, G, hv = secondary_problem(lp, pred, o.secondary, o.f_des, v - o.optimum_tolerance)
        sol = solvers.solve(H, g, G, hv, solver=o.solver, via_qpsolvers=o.via_qpsolvers)
        if not sol.found and o.solver == "highs":
            sol = solvers.solve(H, g, G, hv, solver="piqp")
        if not sol.found or sol.x is None:
            return None
        return sol.x if self._violation(G, hv, sol.x) <= o.feasibility_tolerance else None

    def _tighten(self, y: np.ndarray, lp: LinearProgram, pred: Prediction, k: float, d: float, m: float, z_max: float,
                 zd_min: float, zd_max: float, polygon: Polygon, vel_src: tuple[LimitSource, LimitSource],
                 rows: JointRows, rounds: int = 4
                 ) -> tuple[np.ndarray | None, np.ndarray | None, LinearProgram, str]:
        """Shrink the bounds by the excess measured between samples, re-solve, until none is left."""
        o = self.options
        zm, lo, hi, p = z_max, zd_min, zd_max, polygon.p.copy()
        z_dual, used = None, o.solver
        for _ in range(rounds):
            ev = evaluate(lp.T @ y, pred, k, d, m, z_max, zd_min, zd_max, rows, self.robot.joint_names, o.substeps)
            if ev.safe:
                break
            zm = max(0.0, zm - ev.excess["penetration z_max (m)"])
            hi = max(0.0, hi - ev.excess["velocity zd_max (m/s)"])
            lo = min(0.0, lo + ev.excess["velocity zd_min (m/s)"])
            # polygon: push each edge in by the worst distance of the continuous (zdd, f) outside it
            X = np.stack([ev.zdd, ev.f], axis=1)
            p = p - np.maximum(0.0, (X @ polygon.P.T - polygon.p).max(axis=0))
            lp = assemble(pred, zm, lo, hi, replace(polygon, p=p), vel_src)
            y_new, z_dual, used = self._primary(lp)
            if y_new is None:
                return None, None, lp, used
            y = y_new
        if z_dual is None:  # the first answer was safe between samples: solve once for its multipliers
            y_last, z_dual, used = self._primary(lp)
            return y_last, z_dual, lp, used
        return y, z_dual, lp, used


def _fast_path(robot: RobotModel, options: PlanOptions) -> fast.FastPath | None:
    """The fast path of ``options.core == "fast"`` for these options, or None (reference path only)."""
    if options.core != "fast" or not fast.handles(options):
        return None
    if not fast.available():
        raise PlanError("core='fast' needs the compiled planner core, which is not built; reinstall the package "
                        "(pip install -e .) or use core='reference'")
    return fast.FastPath(robot, options)


def _trajectory(pred: Prediction, x: np.ndarray) -> Trajectory:
    h = pred.horizon
    return Trajectory(t=np.arange(h + 1) * pred.dt, z=pred.Z @ x, zd=pred.ZD @ x, zdd=pred.ZDD @ x, f=pred.F @ x,
                      u=pred.inputs(x))


def _binding(lp: LinearProgram, y: np.ndarray, z: np.ndarray | None, joint_names: tuple[str, ...]
             ) -> tuple[Binding, str, dict[str, float]]:
    """The limit with the largest summed multiplier of ``max zd_1`` (rows normalised in m/s units)."""
    if z is None or z.shape[0] != lp.G.shape[0]:
        z = _multipliers(lp, y)
    active = np.flatnonzero(z > 0.0)
    totals: dict[int, float] = {}
    for code, lam in zip(lp.codes[active].tolist(), z[active].tolist()):
        totals[code] = totals.get(code, 0.0) + lam
    if not totals:
        return Binding.NONE, "", {}
    ranked = sorted(totals, key=lambda c: totals[c], reverse=True)
    sens = {_describe(c, joint_names): totals[c] for c in ranked[:4]}  # the four largest
    return decode(ranked[0]).kind, _describe(ranked[0], joint_names), sens


@lru_cache(maxsize=1024)
def _describe(code: int, joint_names: tuple[str, ...]) -> str:
    return decode(code).describe(joint_names)


def _multipliers(lp: LinearProgram, y: np.ndarray) -> np.ndarray:
    """KKT multipliers of the active rows by non-negative least squares (when a back end gives none)."""
    act = np.flatnonzero(lp.G @ y - lp.hv >= -1e-8)
    c = np.zeros(lp.G.shape[1])
    c[0] = 1.0  # gradient of zd_1 = G_act^T lam
    sol, _ = nnls(lp.G[act].T, c)
    z = np.zeros(lp.G.shape[0])
    z[act] = sol
    return z


def _empty_polygon_reason(terms: ContactTerms, robot: RobotModel) -> str:
    lim = robot.limits
    over = [f"{robot.joint_names[j]} needs {terms.h[j]:.1f} N m against gravity, limit {lim.tau_max[j]:.1f}"
            for j in range(robot.nq) if abs(terms.h[j]) > lim.tau_max[j]]
    detail = "; ".join(over) if over else "the acceleration and torque limits exclude each other"
    return f"no joint acceleration and contact force satisfy the limits at this configuration ({detail})"


def _infeasible_reason(rows: JointRows, terms: ContactTerms, robot: RobotModel, o: PlanOptions) -> str:
    rest = -rows.g  # zdd = 0, f = 0: holding still, no contact force
    bad = [rows.sources[i].describe(robot.joint_names) for i in np.flatnonzero(rest > 1e-9)]
    if bad:
        return "the arm cannot even be held still without contact force: " + ", ".join(sorted(set(bad)))
    return (f"no penetration plan over the {o.horizon * o.dt:.3f} s horizon keeps every limit "
            "(a longer horizon or a smaller dt may help)")
