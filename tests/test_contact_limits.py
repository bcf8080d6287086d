"""Contact-space limits: velocity bounds (eq. 10), the polygon (eqs. 12-13), the ZOH model."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import linprog

from impact.errors import ModelError, PlanError
from impact.plan.discretize import discretize, zoh
from impact.plan.polygon import Eq12Support, bretl_lall, direct_polygon, joint_rows, polygon_by_crossings
from impact.plan.velocity_bounds import (
    interval_bounds,
    nullspace_projector,
    velocity_bounds_closed_form,
    velocity_bounds_lp,
)


def random_terms(robot, n, seed, qd=False):
    rng = np.random.default_rng(seed)
    lim = robot.limits
    out = []
    while len(out) < n:
        q = lim.q_min + (0.02 + 0.96 * rng.uniform(size=7)) * (lim.q_max - lim.q_min)
        normal = np.array([0, 0, -1.0]) if rng.uniform() < 0.6 else rng.normal(size=3)
        v = rng.normal(size=7) * 0.5 if qd else None
        try:
            out.append(robot.contact_terms(q, normal, v))
        except ModelError:
            pass
    return out


def test_zoh_equals_scipy_expm():
    rng = np.random.default_rng(3)
    for _ in range(300):
        k, d, m = 10 ** rng.uniform(0, 5.5), rng.choice([0.0, rng.uniform(0, 300)]), rng.uniform(0.3, 20)
        dt = 10 ** rng.uniform(-4.5, -1)
        Mc = np.zeros((3, 3))
        Mc[:2, :2] = [[0, 1], [-k / m, -d / m]]
        Mc[1, 2] = 1
        E = expm(Mc * dt)
        Phi, Gam = zoh(k, d, m, dt)
        assert np.allclose(Phi, E[:2, :2], rtol=1e-9, atol=1e-12 * np.abs(E[:2, :2]).max())
        assert np.allclose(Gam, E[:2, 2], rtol=1e-9, atol=0)


def test_discrete_acceleration_matches_appendix():
    """C s + D u equals (zd_{i+1} - zd_i)/dt for random states and inputs."""
    rng = np.random.default_rng(4)
    model = discretize(1000.0, 20.0, 3.0, 0.025)
    for _ in range(20):
        s, u = rng.normal(size=2), rng.normal()
        s_next = model.A @ s + model.B * u
        assert np.isclose(model.C @ s + model.D * u, (s_next[1] - s[1]) / model.dt, rtol=1e-12, atol=1e-12)


def test_velocity_bounds_lp_equals_closed_form(robot):
    """Eq. 10 by HiGHS over qd equals the closed form with qd0 = 0 (and the interval form)."""
    for t in random_terms(robot, 60, 11):
        lo_lp, hi_lp = velocity_bounds_lp(t.J, robot.limits.qd_max)
        lo_cf, hi_cf = velocity_bounds_closed_form(t.J, robot.limits.qd_max)
        lo_iv, hi_iv, _, _ = interval_bounds(t.J, robot.limits.qd_max)
        assert np.isclose(hi_lp, hi_cf, rtol=1e-8) and np.isclose(lo_lp, lo_cf, rtol=1e-8)
        assert np.isclose(hi_iv, hi_cf, rtol=1e-12) and np.isclose(lo_iv, lo_cf, rtol=1e-12)


def test_velocity_bounds_with_self_motion_reference(robot):
    """With qd0 in the null space, the interval form equals the LP of eq. 10."""
    rng = np.random.default_rng(12)
    for t in random_terms(robot, 30, 12):
        N = nullspace_projector(t.J)
        qd0 = N @ rng.normal(size=7) * 0.3
        if np.any(np.abs(qd0) >= robot.limits.qd_max):
            continue
        lo_lp, hi_lp = velocity_bounds_lp(t.J, robot.limits.qd_max, qd0)
        lo_iv, hi_iv, _, _ = interval_bounds(t.J, robot.limits.qd_max, qd0)
        assert np.isclose(hi_lp, hi_iv, rtol=1e-7, atol=1e-9) and np.isclose(lo_lp, lo_iv, rtol=1e-7, atol=1e-9)


def _hausdorff(A, B, scale):
    A, B = A / scale, B / scale
    D = np.linalg.norm(A[:, None] - B[None], axis=2)
    return max(D.min(axis=1).max(), D.min(axis=0).max())


def _area(V):
    x, y = V[:, 0], V[:, 1]
    return 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


@pytest.mark.parametrize("lp", ["highs", "daqp"])
def test_bretl_lall_equals_direct_polygon(robot, lp):
    """qdd0 = 0: the iterative projection (repeated LPs of eq. 12) finds the polygon of the joint rows."""
    lim = robot.limits
    for i, t in enumerate(random_terms(robot, 25 if lp == "highs" else 60, 13, qd=True)):
        f_max = 80.0 if i % 4 == 0 else None
        rows = joint_rows(t.J, t.M, t.h, t.jdot_qd, lim.qdd_max, lim.tau_max, None, f_max)
        direct = direct_polygon(rows)
        sup = Eq12Support(t.J, t.M, t.h, t.jdot_qd, lim.qdd_max, lim.tau_max, None, f_max, lp=lp)
        bl = bretl_lall(sup, area_tol=1e-9, rows=rows)
        if direct.empty:
            assert bl.empty
            continue
        scale = np.array(bl.scale)
        assert direct.vertices.shape == bl.vertices.shape
        assert _hausdorff(direct.vertices, bl.vertices, scale) < 1e-6
        assert np.isclose(_area(direct.vertices), _area(bl.vertices), rtol=1e-6)
        assert bl.area_gap <= 1e-9
        # every vertex satisfies every joint row; the half-planes hold every vertex
        assert np.all(direct.vertices @ rows.G.T - rows.g <= 1e-7 * (1 + np.abs(rows.g)))
        assert direct.contains(bl.vertices, 1e-7) and bl.contains(direct.vertices, 1e-7)


def test_clipping_equals_crossings(robot):
    """The two direct constructions (box clipping, pairwise crossings) give one polygon, edge by edge."""
    lim = robot.limits
    n_checked = 0
    for i, t in enumerate(random_terms(robot, 300, 18, qd=True)):
        f_max = [None, 80.0, 5.0][i % 3]
        for scale in (1.0, 0.3):  # weak torques make thin or empty polygons
            rows = joint_rows(t.J, t.M, t.h, t.jdot_qd, lim.qdd_max, lim.tau_max * scale, None, f_max)
            a, b = direct_polygon(rows), polygon_by_crossings(rows)
            assert a.empty == b.empty
            if a.empty:
                continue
            n_checked += 1
            assert a.vertices.shape == b.vertices.shape
            shift = int(np.argmin(np.linalg.norm(b.vertices - a.vertices[0], axis=1)))
            bv, bc = np.roll(b.vertices, -shift, axis=0), np.roll(b.codes, -shift)
            assert np.allclose(a.vertices, bv, rtol=1e-9, atol=1e-9 * np.abs(bv).max())
            assert np.array_equal(a.codes, bc)
    assert n_checked > 300


def test_bretl_lall_with_six_vertices_is_inner(robot):
    """Stopped at six vertices (the paper's count), the polygon lies inside the exact one."""
    lim = robot.limits
    for t in random_terms(robot, 20, 14):
        rows = joint_rows(t.J, t.M, t.h, t.jdot_qd, lim.qdd_max, lim.tau_max)
        exact = direct_polygon(rows)
        sup = Eq12Support(t.J, t.M, t.h, t.jdot_qd, lim.qdd_max, lim.tau_max, lp="daqp")
        six = bretl_lall(sup, area_tol=0.0, max_vertices=6, rows=rows)
        assert six.vertices.shape[0] <= 6
        assert exact.contains(six.vertices, 1e-7)
        assert _area(six.vertices) <= _area(exact.vertices) * (1 + 1e-9)


def test_polygon_matches_joint_rows_by_sampling(robot):
    """Points inside the polygon satisfy the joint limits with some qdd (LP over eq. 12), points outside do not."""
    lim = robot.limits
    rng = np.random.default_rng(15)
    t = random_terms(robot, 1, 16)[0]
    rows = joint_rows(t.J, t.M, t.h, t.jdot_qd, lim.qdd_max, lim.tau_max)
    poly = direct_polygon(rows)
    lo, hi = poly.vertices.min(axis=0), poly.vertices.max(axis=0)
    N = nullspace_projector(t.J)
    for _ in range(60):
        x = lo + rng.uniform(-0.2, 1.2, 2) * (hi - lo)
        # feasibility of (zdd, f) = x in the original variables: qdd with N qdd = 0, J qdd = zdd
        A_eq = np.vstack([N, t.J])
        b_eq = np.r_[np.zeros(7), x[0]]
        G = np.vstack([t.M, -t.M])
        g = np.r_[lim.tau_max - t.h - t.J * x[1], lim.tau_max + t.h + t.J * x[1]]
        res = linprog(np.zeros(7), A_ub=G, b_ub=g, A_eq=A_eq, b_eq=b_eq,
                      bounds=list(zip(-lim.qdd_max, lim.qdd_max)), method="highs")
        feasible = res.status == 0 and x[1] >= 0
        margin = np.min((poly.p - poly.P @ x) / np.linalg.norm(poly.P * poly.scale, axis=1))
        if abs(margin) > 1e-6:
            assert feasible == (margin > 0), (x, margin)


def test_inconsistent_self_motion_reference_is_refused(robot):
    from impact.plan.velocity_bounds import consistent_reference

    t = random_terms(robot, 1, 17)[0]
    with pytest.raises(PlanError, match="null"):
        consistent_reference(t.J, t.J * 1.0, "qd0")
