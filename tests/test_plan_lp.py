"""The planner's optimum against an independent LP (scipy HiGHS), for every shipped back end."""
from __future__ import annotations

import numpy as np
import pytest

from impact.errors import ModelError
from impact.material import Material
from impact.plan import PlanOptions, Planner, PlanStatus
from impact.plan.solvers import BACKENDS
from plan_reference import reference_lp, trajectory_violation

N_CASES = 200


def random_cases(robot, n: int, seed: int = 7):
    """Random configurations, normals and materials, with the independent optimum of each."""
    rng = np.random.default_rng(seed)
    lim = robot.limits
    span = lim.q_max - lim.q_min
    cases = []
    while len(cases) < n:
        q = lim.q_min + 0.01 * span + rng.uniform(0, 0.98, lim.n) * span
        if rng.uniform() < 0.75:
            normal = np.array([0.0, 0.0, -1.0])
        else:
            normal = rng.normal(size=3)
            normal /= np.linalg.norm(normal)
        k = 10 ** rng.uniform(1.7, 4.7)
        d = 0.0 if rng.uniform() < 0.1 else rng.uniform(0.0, 100.0)
        z_max = 10 ** rng.uniform(-3.3, -1.1)
        f_max = None if rng.uniform() < 0.8 else rng.uniform(5.0, 150.0)
        try:
            terms = robot.contact_terms(q, normal)
        except ModelError:
            continue
        if np.linalg.norm(terms.J) < 1e-3:  # nearly singular along n: skip, tested elsewhere
            continue
        ref = reference_lp(terms.J, terms.M, terms.h, lim, k, d, z_max, f_max=f_max)
        cases.append((q, normal, Material("random", k, d, z_max), f_max, terms, ref))
    return cases


@pytest.fixture(scope="module")
def cases(robot):
    return random_cases(robot, N_CASES)


@pytest.mark.parametrize("solver", BACKENDS)
def test_optimum_equals_independent_lp(robot, cases, solver):
    """|v - v_ref| <= 1e-6 v_ref on every case; infeasible exactly where HiGHS says so."""
    planners = {}
    worst, n_feasible = 0.0, 0
    for q, normal, mat, f_max, terms, ref in cases:
        if f_max not in planners:
            # HiGHS's QP is slow; the optimum is the LP's, so its secondary QP is skipped here
            planners[f_max] = Planner(robot, PlanOptions(solver=solver, force_max=f_max,
                                                         secondary="none" if solver == "highs" else "force"))
        res = planners[f_max].solve(q, mat, normal=normal)
        if ref.status == 2:
            assert res.status is PlanStatus.INFEASIBLE and res.v_max == 0.0
            continue
        assert ref.status == 0
        assert res.status is PlanStatus.OPTIMAL, res.reason
        n_feasible += 1
        err = abs(res.v_max - max(ref.v, 0.0)) / max(abs(ref.v), 1e-3)
        worst = max(worst, err)
        assert err <= 1e-6, (solver, res.v_max, ref.v, mat)
    assert n_feasible >= 0.9 * len(cases)
    print(f"{solver}: {n_feasible} feasible of {len(cases)}, worst relative error {worst:.2e}")


def test_planned_trajectory_keeps_every_constraint(robot, cases):
    """The secondary QP's trajectory (force objective, daqp) keeps every joint limit at the samples."""
    planners = {}
    worst: dict[str, float] = {}
    for q, normal, mat, f_max, terms, ref in cases:
        if ref.status != 0:
            continue
        pl = planners.setdefault(f_max, Planner(robot, PlanOptions(force_max=f_max)))
        res = pl.solve(q, mat, normal=normal)
        viol = trajectory_violation(res.trajectory, terms.J, terms.M, terms.h, robot.limits, mat.stiffness,
                                    mat.damping, mat.max_penetration, ref.A, ref.B, f_max)
        for key, v in viol.items():
            worst[key] = max(worst.get(key, 0.0), v)
        assert res.trajectory.zd[0] >= res.v_max - 2e-7
    for key, v in worst.items():
        assert v <= 1e-6, (key, v)


def test_with_current_joint_velocity(robot):
    """qd != 0: Coriolis terms in h and Jdot qd in the polygon, against the independent LP."""
    rng = np.random.default_rng(11)
    lim = robot.limits
    planner = Planner(robot, PlanOptions(secondary="none"))
    n = 0
    while n < 40:
        q = lim.q_min + (0.05 + 0.9 * rng.uniform(size=7)) * (lim.q_max - lim.q_min)
        qd = rng.normal(size=7) * 0.6
        mat = Material("m", 10 ** rng.uniform(2, 4), rng.uniform(0, 50), 10 ** rng.uniform(-3, -1.3))
        try:
            t = robot.contact_terms(q, [0, 0, -1.0], qd)
        except ModelError:
            continue
        assert t.jdot_qd != 0.0
        ref = reference_lp(t.J, t.M, t.h, lim, mat.stiffness, mat.damping, mat.max_penetration, jdot_qd=t.jdot_qd)
        res = planner.solve(q, mat, qd=qd)
        if ref.status == 2:
            assert res.status is PlanStatus.INFEASIBLE
        else:
            assert abs(res.v_max - max(ref.v, 0.0)) <= 1e-6 * max(abs(ref.v), 1e-3), (res.v_max, ref.v)
        n += 1
