"""LP and QP back ends, all through qpsolvers, with the settings that pass the tests.

Shipped back ends (each runs inside the correctness tests, see tests/test_plan_lp.py):

* ``daqp`` — dual active-set, dense; the fastest here (default for table builds);
* ``piqp`` — interior point, tight tolerances;
* ``highs`` — HiGHS through qpsolvers (simplex for the LP, its QP solver for the QP).

Not shipped: OSQP (too inaccurate for the LP), proxsuite (declares these problems
infeasible at the primal-infeasibility tolerance that qpsolvers lets us set).
"""
from __future__ import annotations

import functools
import os
import sys
import warnings
from dataclasses import dataclass
from typing import Any

import daqp
import numpy as np

from impact.errors import PlanError

BACKENDS = ("daqp", "piqp", "highs")

# Settings per back end: tight tolerances, an answer above the optimum is a safety defect.
_SETTINGS: dict[str, dict[str, Any]] = {
    # primal_tol below 1e-9 makes DAQP cycle on long horizons; dual_tol 1e-10 removes early stops
    # up to 7e-7 below the optimum seen at the default.
    "daqp": {"primal_tol": 1e-8, "dual_tol": 1e-10, "iter_limit": 100000},
    "piqp": {"eps_abs": 1e-10, "eps_rel": 1e-10, "eps_duality_gap_abs": 1e-10, "eps_duality_gap_rel": 1e-10},
    # HiGHS's QP solver can stall on the (degenerate) secondary QP: bound its effort; the planner then
    # falls back to piqp for that QP (the LP optimum is unaffected).
    "highs": {"output_flag": False, "primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10,
              "qp_iteration_limit": 5000},
}


@dataclass
class Solved:
    """A back end's answer: primal ``x`` (None when not solved) and multipliers of ``G x <= h``."""

    x: np.ndarray | None
    z: np.ndarray | None  # >= 0, one per inequality row
    y: np.ndarray | None  # one per equality row
    found: bool


@functools.cache  # once per process: the banner comes with the first model only
def _silence_highs_banner() -> None:
    """HiGHS prints a banner on stdout when its first model is created; that would spoil --json."""
    import highspy  # a non-default back end's library: loaded when first used (as qpsolvers below)

    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 1)
            h = highspy.Highs()  # type: ignore[no-untyped-call]  # highspy has no type information
            h.setOptionValue("output_flag", False)
            del h
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def check_backend(name: str) -> str:
    if name not in BACKENDS:
        raise PlanError(f"unknown solver {name!r}; choose one of {', '.join(BACKENDS)}")
    return name


def solve(H: np.ndarray | None, g: np.ndarray, G: np.ndarray, h: np.ndarray, A: np.ndarray | None = None,
          b: np.ndarray | None = None, lb: np.ndarray | None = None, ub: np.ndarray | None = None,
          solver: str = "daqp", via_qpsolvers: bool = False) -> Solved:
    """``min 1/2 x'Hx + g'x`` s.t. ``G x <= h``, ``A x = b``, ``lb <= x <= ub`` (``H=None``: an LP).

    An inequality-only problem for ``daqp`` goes straight to ``daqp.solve`` with the very
    arrays that qpsolvers' DAQP interface would build (one-sided rows, lower bounds -1e30)
    and the same settings, which saves about 30 us per call; ``via_qpsolvers=True`` takes
    the qpsolvers route (the benchmark compares both).
    """
    check_backend(solver)
    if solver == "daqp" and not via_qpsolvers and A is None and lb is None and ub is None:
        return _daqp_direct(H, g, G, h)
    # qpsolvers (about 0.2-0.3 s to import, measured with -X importtime) serves the non-default back ends
    # only: the default DAQP route above and the fast path never load it
    from qpsolvers import Problem, solve_problem

    n = g.size
    P = np.zeros((n, n)) if H is None else H
    if solver == "highs":
        import scipy.sparse as sp  # with qpsolvers, for HiGHS only

        _silence_highs_banner()
        P, G = sp.csc_matrix(P), sp.csc_matrix(G)
        A = sp.csc_matrix(A) if A is not None else None
    problem = Problem(P, g, G, h, A, b, lb, ub)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        settings = dict(_SETTINGS[solver])
        if solver == "highs" and H is not None:
            settings["time_limit"] = 0.5 + 1e-4 * G.shape[0]  # s: bounds the QP's effort only
        sol = solve_problem(problem, solver=solver, **settings)
    if not sol.found or sol.x is None or not np.all(np.isfinite(sol.x)):
        return Solved(None, None, None, False)
    z = None if sol.z is None else np.asarray(sol.z, float)
    y = None if sol.y is None else np.asarray(sol.y, float)
    return Solved(np.asarray(sol.x, float), z, y, True)


def _daqp_direct(H: np.ndarray | None, g: np.ndarray, G: np.ndarray, h: np.ndarray) -> Solved:
    m, n = G.shape
    P = np.zeros((n, n)) if H is None else np.ascontiguousarray(H, dtype=float)
    blower = np.empty(m)
    blower.fill(-1e30)  # one-sided rows, as qpsolvers passes them
    # np.intc is ctypes' c_int (what qpsolvers passes), without the ctypes dtype lookup per call
    x, _, exitflag, info = daqp.solve(P, np.ascontiguousarray(g, dtype=float), np.ascontiguousarray(G, dtype=float),
                                      np.ascontiguousarray(h, dtype=float), blower, np.zeros(m, dtype=np.intc),
                                      **_SETTINGS["daqp"])
    if exitflag <= 0 or not np.all(np.isfinite(x)):
        return Solved(None, None, None, False)
    return Solved(np.asarray(x, float), np.asarray(info["lam"], float), None, True)


def solve_lp(c: np.ndarray, G: np.ndarray, h: np.ndarray, A: np.ndarray | None = None, b: np.ndarray | None = None,
             lb: np.ndarray | None = None, ub: np.ndarray | None = None, solver: str = "daqp") -> np.ndarray | None:
    """The primal solution of an LP, or None."""
    return solve(None, c, G, h, A, b, lb, ub, solver).x
