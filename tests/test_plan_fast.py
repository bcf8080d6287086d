"""The fast path (PlanOptions(core="fast"), impact/plan/fast.py and its compiled core) against the reference path
and against the independent LP of tests/plan_reference.py (scipy HiGHS over every joint row at every step)."""
from __future__ import annotations

import pickle

import numpy as np
import pytest
from scipy.optimize import linprog

from impact.errors import ModelError, PlanError
from impact.material import Material
from impact.plan import PlanOptions, Planner, PlanStatus
from impact.plan import fast
from impact.robot import READY_POSE, RobotModel
from plan_reference import trajectory_violation
from test_plan_lp import N_CASES, random_cases

if not fast.available():  # a broken build must fail loudly, not skip
    raise ImportError("impact.plan._fastcore is not built: pip install -e . compiles it")

DICE = Material("dice", 1000.0, 20.0, 0.05)


@pytest.fixture(scope="module")
def cases(robot):
    return random_cases(robot, N_CASES)  # the 200-case correctness set of test_plan_lp.py


def _planners(robot, f_max, store, **kw):
    key = (f_max, tuple(sorted(kw.items())))
    if key not in store:
        store[key] = (Planner(robot, PlanOptions(force_max=f_max, **kw)),
                      Planner(robot, PlanOptions(force_max=f_max, core="fast", **kw)))
    return store[key]


def test_fast_path_agrees_with_the_reference_and_the_independent_lp(robot, cases):
    """On the 200 cases: v_max within 1e-9 (relative) of the reference path and of HiGHS over the rows as written,
    never above HiGHS's optimum beyond that, the same status and binding limit; most cases certified by the
    fast path itself (not handed back to the reference)."""
    store: dict = {}
    certified = worst_ref = worst_highs = 0.0
    for q, normal, mat, f_max, terms, ref in cases:
        plain, quick = _planners(robot, f_max, store)
        a, b = plain.solve(q, mat, normal=normal), quick.solve(q, mat, normal=normal)
        assert b.status is a.status
        if ref.status == 2:
            assert b.status is PlanStatus.INFEASIBLE and b.v_max == 0.0
            continue
        certified += b.solver == fast.SOLVER_LABEL
        scale = max(abs(a.v_max), 1e-3)
        worst_ref = max(worst_ref, abs(b.v_max - a.v_max) / scale)
        worst_highs = max(worst_highs, abs(b.v_max - max(ref.v, 0.0)) / scale)
        assert b.v_max <= max(ref.v, 0.0) + 1e-9 * scale, (b.v_max, ref.v)
        assert abs(b.v_max - a.v_max) <= 1e-9 * scale, (b.v_max, a.v_max)
        assert b.binding is a.binding and b.binding_detail == a.binding_detail
        assert b.effective_mass == pytest.approx(a.effective_mass, rel=1e-12)
        assert b.velocity_bounds == pytest.approx(a.velocity_bounds, rel=1e-12)
        assert b.n_inequalities == a.n_inequalities
        np.testing.assert_allclose(b.polygon.vertices, a.polygon.vertices, rtol=1e-9, atol=1e-9)
        assert b.polygon.codes.tolist() == a.polygon.codes.tolist()
    n_feasible = sum(ref.status == 0 for *_, ref in cases)
    print(f"fast path: {certified:.0f} of {n_feasible} feasible cases certified by the core; worst relative "
          f"difference {worst_ref:.1e} to the reference path, {worst_highs:.1e} to HiGHS")
    assert worst_highs <= 1e-9
    assert certified >= 0.9 * n_feasible


def test_fast_path_trajectory_keeps_every_limit_and_matches_the_reference_plan(robot, cases):
    """The secondary QP (DAQP, as in the reference) on the core's rows: every plan keeps every joint limit
    (checked on the rows written independently) and has the reference plan's force cost to 1e-6 except on a
    few ill-conditioned QPs, where DAQP's own answer moves with round-off of the rows (measured: 2 of 200
    cases, -7.5 % and +1.2 %; the QP's Hessian is regularised at 1e-8 only, see docs/plan.md)."""
    store: dict = {}
    worst: dict[str, float] = {}
    differ, n = [], 0
    for q, normal, mat, f_max, terms, ref in cases:
        if ref.status != 0:
            continue
        plain, quick = _planners(robot, f_max, store)
        a, b = plain.solve(q, mat, normal=normal), quick.solve(q, mat, normal=normal)
        viol = trajectory_violation(b.trajectory, terms.J, terms.M, terms.h, robot.limits, mat.stiffness,
                                    mat.damping, mat.max_penetration, ref.A, ref.B, f_max)
        for key, v in viol.items():
            worst[key] = max(worst.get(key, 0.0), v)
        assert b.trajectory.zd[0] >= b.v_max - 2e-7
        cost_a, cost_b = (float(np.sum((60.0 - r.trajectory.f) ** 2)) for r in (a, b))
        if abs(cost_b - cost_a) > 1e-6 * max(cost_a, 1.0):
            differ.append((cost_b - cost_a) / cost_a)
        n += 1
    for key, v in worst.items():
        assert v <= 1e-6, (key, v)
    print(f"secondary plans: {len(differ)} of {n} differ in force cost by more than 1e-6: {differ}")
    assert len(differ) <= 0.03 * n and all(abs(r) < 0.15 for r in differ)


def _lp_certificate(G, hv, y, lam, feas_tol):
    """The LP certificate written independently of the core (numpy): rows kept, multipliers >= 0,
    G^T lam = e_0 and no duality gap, to the core's tolerances."""
    if not (float((G @ y - hv).max()) <= feas_tol and float(lam.min()) >= -fast.CERTIFY_TOL):
        return False
    r = lam @ G
    r[0] -= 1.0
    gap = float(hv @ lam) - float(y[0])
    return float(np.abs(r).max()) <= fast.CERTIFY_TOL and abs(gap) <= fast.CERTIFY_TOL * max(1.0, abs(float(y[0])))


def _kkt(H, g, G, hv, x, lam, feas_tol):
    """The QP's KKT conditions written independently of the core (numpy)."""
    slack = hv - G @ x
    if not (float(-slack.min()) <= feas_tol and float(lam.min()) >= -fast.CERTIFY_TOL):
        return False
    grad = H @ x + g + lam @ G
    return float(np.abs(grad).max()) <= fast.KKT_TOL and abs(float(lam @ slack)) <= fast.KKT_TOL


def test_fast_path_certificate_and_lp_against_highs_on_its_own_rows(robot, cases):
    """The core's simplex vertex on its own rows equals HiGHS on the same rows and passes the certificate
    written independently here; the core's certificate refuses a perturbed answer or multipliers (so they
    would go to the reference path), as the independent one does."""
    quick = Planner(robot, PlanOptions(core="fast", secondary="none"))
    core = quick._fast
    checked = 0
    for q, normal, mat, f_max, terms, ref in cases[:40]:
        if ref.status != 0 or f_max is not None:
            continue
        res = quick.solve(q, mat, normal=normal)
        if res.solver != fast.SOLVER_LABEL:
            continue
        rows = int(core._scal[8])  # the LP's rows (eq. 15 less the eliminated terminal rows)
        h = core._G.shape[1]
        G, hv = core._G[:rows].copy(), core._hv[:rows].copy()
        y, lam = core._y.copy(), core._lam[:rows].copy()
        assert _lp_certificate(G, hv, y, lam, 1e-7) and core._core.certify(G, hv, rows, h, y, lam, 1e-7)
        c = np.zeros(G.shape[1])
        c[0] = -1.0
        sol = linprog(c, A_ub=G, b_ub=hv, bounds=(None, None), method="highs",
                      options={"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10})
        assert sol.status == 0
        assert y[0] == pytest.approx(sol.x[0], rel=1e-9, abs=1e-12)
        above = y.copy()
        above[0] += 1e-6  # a speed above the optimum breaks a row or the duality gap
        assert not core._core.certify(G, hv, rows, h, above, lam, 1e-7) and not _lp_certificate(G, hv, above, lam, 1e-7)
        skewed = lam.copy()
        skewed[np.argmax(lam)] *= 0.5  # multipliers that no longer prove optimality
        assert not core._core.certify(G, hv, rows, h, y, skewed, 1e-7)
        negative = lam.copy()
        negative[np.argmin(lam)] = -1e-6  # a negative multiplier proves nothing
        assert not core._core.certify(G, hv, rows, h, y, negative, 1e-7)
        nan = y.copy()
        nan[3] = np.nan
        assert not core._core.certify(G, hv, rows, h, nan, lam, 1e-7)
        # the core's simplex on the rows taken one by one (no structure) finds the same certified optimum
        y2, lam2, work = np.zeros(h), np.zeros(rows), np.zeros(core._work.size)
        assert core._core.lp(G, hv, rows, h, y2, lam2, work, 1e-7) >= 0
        assert y2[0] == pytest.approx(y[0], rel=1e-9, abs=1e-12) and _lp_certificate(G, hv, y2, lam2, 1e-7)
        checked += 1
    assert checked >= 15


def test_a_tampered_answer_is_refused_and_the_reference_answers(robot, cases):
    """The core certifies its LP answer before using it: a vertex moved off the optimum (the test hook adds
    to zd_1 before the certificate) is refused, and the planner answers with the reference path's plan."""
    quick = Planner(robot, PlanOptions(core="fast"))
    plain = Planner(robot, PlanOptions())
    n = 0
    for q, normal, mat, f_max, terms, ref in cases[:20]:
        if ref.status != 0 or f_max is not None:
            continue
        assert quick.solve(q, mat, normal=normal).solver == fast.SOLVER_LABEL
        for step in (1e-6, -1e-6):  # above the optimum breaks a row or the gap; below leaves a duality gap
            quick._fast._num[8] = step
            try:
                assert quick._fast.solve(q, mat, normal) is None
                b = quick.solve(q, mat, normal=normal)
            finally:
                quick._fast._num[8] = 0.0
            a = plain.solve(q, mat, normal=normal)
            assert b.solver == a.solver == "daqp" and b.v_max == a.v_max
        n += 1
    assert n >= 8


def test_core_reads_the_inertia_matrix_in_either_memory_order(robot):
    """Pinocchio's M is a Fortran-ordered view; a C-ordered copy gives the same plan to the last bit."""
    import pinocchio as pin

    quick = Planner(robot, PlanOptions(core="fast"))
    core = quick._fast
    q = np.array(READY_POSE)
    core.solve(q, DICE, np.array([0.0, 0.0, -1.0]))
    first = core._out.copy()
    pin.computeAllTerms(robot.model, robot.data, q, np.zeros(robot.nq))
    J6 = pin.getFrameJacobian(robot.model, robot.data, robot.tool_id, pin.LOCAL_WORLD_ALIGNED)
    assert robot.data.M.flags["F_CONTIGUOUS"] and not robot.data.M.flags["C_CONTIGUOUS"]
    rows = core._core.solve(q, np.array([0.0, 0.0, -1.0]), J6, np.ascontiguousarray(robot.data.M), robot.data.nle,
                            core._lims, core._num, 1, 20, core._out, core._codes, core._work)
    assert rows > 0
    lay = core._lay
    np.testing.assert_array_equal(core._out[lay["poly"]:lay["total"]], first[lay["poly"]:lay["total"]])


def test_cases_outside_the_core_go_to_the_reference_path(robot):
    """qd != 0, an infeasible configuration, a soft spring (ZOH series branch) and unsupported options are
    answered by the reference path (its solver label), with the reference's numbers."""
    quick = Planner(robot, PlanOptions(core="fast", secondary="none"))
    plain = Planner(robot, PlanOptions(secondary="none"))
    q = np.array(READY_POSE)
    qd = np.array([0.0, 0.3, 0.0, -0.2, 0.0, 0.1, 0.0])
    a, b = plain.solve(q, DICE, qd=qd), quick.solve(q, DICE, qd=qd)
    assert b.solver == "daqp" and b.v_max == a.v_max
    soft = Material("soft", 1e-3, 0.0, 0.05)  # k/m dt^2 < 1e-4: the reference's augmented exponential
    a, b = plain.solve(q, soft), quick.solve(q, soft)
    assert b.solver == "daqp" and b.v_max == a.v_max
    weak = RobotModel(limits=robot.limits.scaled(torque=0.1))  # cannot hold gravity: infeasible, with a reason
    a = Planner(weak, PlanOptions(secondary="none")).solve(q, DICE)
    b = Planner(weak, PlanOptions(core="fast", secondary="none")).solve(q, DICE)
    assert b.status is a.status is PlanStatus.INFEASIBLE and b.v_max == 0.0 and b.reason == a.reason
    assert "torque" in b.reason
    for options in (PlanOptions(core="fast", between_samples="report"), PlanOptions(core="fast", cartesian=True),
                    PlanOptions(core="fast", polygon="bretl-lall"), PlanOptions(core="fast", solver="piqp")):
        assert Planner(robot, options)._fast is None
    with pytest.raises(PlanError, match="core"):
        PlanOptions(core="compiled")


def test_fast_planner_pickles_and_answers_the_same(robot):
    """Sent to a worker process, a fast planner rebuilds its buffers and gives the same plan."""
    quick = Planner(robot, PlanOptions(core="fast"))
    again = pickle.loads(pickle.dumps(quick))
    a, b = quick.solve(np.array(READY_POSE), DICE), again.solve(np.array(READY_POSE), DICE)
    assert a.solver == b.solver == fast.SOLVER_LABEL
    assert a.v_max == b.v_max and a.binding_detail == b.binding_detail
    np.testing.assert_array_equal(a.trajectory.zd, b.trajectory.zd)
    assert a.v_max == pytest.approx(0.892, abs=1e-3)  # docs/plan.md: the dice at the ready pose


def test_effort_secondary_matches_the_reference(robot, cases):
    """The effort objective (sum u_i^2) written by the core gives the reference's plan cost."""
    store: dict = {}
    n = 0
    for q, normal, mat, f_max, terms, ref in cases[:30]:
        if ref.status != 0:
            continue
        plain, quick = _planners(robot, f_max, store, secondary="effort")
        a, b = plain.solve(q, mat, normal=normal), quick.solve(q, mat, normal=normal)
        assert abs(b.v_max - a.v_max) <= 1e-9 * max(a.v_max, 1e-3)
        cost_a, cost_b = (float(np.sum(r.trajectory.u ** 2)) for r in (a, b))
        assert cost_b == pytest.approx(cost_a, rel=1e-6, abs=1e-9)
        n += 1
    assert n >= 20


def test_core_qp_is_certified_and_gives_daqps_optimum(robot, cases):
    """The secondary QP by Goldfarb-Idnani in the core: KKT-certified on most cases (by the core and by the
    independent check here), with DAQP's objective (DAQP on the same arrays) where both are certain; a
    perturbed answer fails the core's KKT check."""
    from impact.plan import solvers

    quick = Planner(robot, PlanOptions(core="fast"))
    core = quick._fast
    certified = total = 0
    worst = 0.0
    for q, normal, mat, f_max, terms, ref in cases[:60]:
        if ref.status != 0 or f_max is not None:
            continue
        res = quick.solve(q, mat, normal=normal)
        if res.solver != fast.SOLVER_LABEL:
            continue
        rows = int(core._scal[8])
        G, hv = core._G[:rows + 1].copy(), core._hv[:rows + 1].copy()  # the LP's rows and the floor on zd_1
        H, g = core._H.copy(), core._g.copy()
        n = G.shape[1]
        x, lam, work = np.zeros(n), np.zeros(rows + 1), np.zeros(core._work.size)
        total += 1
        if core._core.qp(H, g, G, hv, rows + 1, n, x, lam, work) < 0 or not core._core.kkt(H, g, G, hv, rows + 1, n,
                                                                                          x, lam, 1e-7):
            continue
        assert _kkt(H, g, G, hv, x, lam, 1e-7)
        np.testing.assert_allclose(core._x, x, rtol=1e-9, atol=1e-12)  # the core's plan: this QP, rows by structure
        certified += 1
        sol = solvers.solve(H, g, G, hv, solver="daqp")
        assert sol.found
        obj_gi, obj_daqp = (0.5 * v @ H @ v + g @ v for v in (x, sol.x))
        if float((G @ sol.x - hv).max()) <= 1e-10:  # DAQP's answer feasible to round-off: it cannot be lower
            assert obj_gi <= obj_daqp + 1e-9 * max(1.0, abs(obj_daqp))
        worst = max(worst, abs(obj_gi - obj_daqp) / max(1.0, abs(obj_daqp)))
        moved = x.copy()
        moved[1] += 1e-4  # off the optimum: stationarity or a row breaks
        assert not core._core.kkt(H, g, G, hv, rows + 1, n, moved, lam, 1e-7) and not _kkt(H, g, G, hv, moved, lam, 1e-7)
    print(f"core QP: {certified} of {total} certified; worst relative objective difference to DAQP {worst:.1e}")
    assert certified >= 0.9 * total and total >= 25
    assert worst <= 1e-6


def test_an_uncertified_qp_answer_is_replaced_by_daqps(robot):
    """When the core's QP answer fails its KKT check, the plan is DAQP's on the same arrays (as the
    reference's secondary step): the trajectory follows DAQP's answer and has the reference plan's cost."""
    from impact.plan import solvers

    quick = Planner(robot, PlanOptions(core="fast"))
    core = quick._fast
    q = np.array(READY_POSE)
    own = quick.solve(q, DICE)
    assert own.solver == fast.SOLVER_LABEL and core._scal[13] == 1.0  # certified by the core itself
    rows = int(core._scal[8])
    traj = core._trajectory(rows, False)  # as if the KKT check had failed
    sol = solvers.solve(core._H, core._g, core._G[:rows + 1], core._hv[:rows + 1], solver="daqp")
    assert sol.found
    np.testing.assert_allclose(traj.u[:-1], sol.x[1:] / 0.025, rtol=1e-12, atol=1e-12)
    assert traj.zd[0] == pytest.approx(sol.x[0], rel=1e-12)
    ref = Planner(robot, PlanOptions()).solve(q, DICE)
    cost, cost_ref, cost_own = (float(np.sum((60.0 - t.f) ** 2)) for t in (traj, ref.trajectory, own.trajectory))
    assert cost == pytest.approx(cost_ref, rel=1e-6) and cost_own == pytest.approx(cost_ref, rel=1e-6)


def test_core_ranking_of_the_binding_limits_is_the_references_on_the_same_multipliers(robot, cases):
    """The core sums the LP multipliers by limit and ranks the sums (a stable sort in C); the reference's own
    aggregation (planner._binding: a dict in order of first appearance, Python's sorted) over the same
    multipliers and limit codes gives the same binding limit, wording and four largest sensitivities, bit for bit."""
    from types import SimpleNamespace

    from impact.plan.planner import _binding

    store: dict = {}
    checked = ties = 0
    for q, normal, mat, f_max, _terms, ref in cases:
        if ref.status == 2:
            continue
        quick = _planners(robot, f_max, store)[1]
        b = quick.solve(q, mat, normal=normal)
        if b.solver != fast.SOLVER_LABEL:
            continue
        fp = quick._fast
        rows = int(fp._scal[fast._S["rows"]])
        lam = fp._lam[:rows].copy()
        lp = SimpleNamespace(G=fp._G[:rows], codes=fp._codes[:rows].copy())
        kind, detail, sens = _binding(lp, fp._y.copy(), lam, robot.joint_names)
        assert (b.binding, b.binding_detail) == (kind, detail)
        assert list(b.sensitivities.items()) == list(sens.items())
        checked += 1
        ties += len(set(sens.values())) < len(sens)
    assert checked >= 150, checked
    print(f"ranking checked on {checked} certified cases ({ties} with equal sums)")


def test_the_dual_clean_up_certifies_vertices_the_ratio_test_left_a_little_outside(robot):
    """bench/plan.py's 1000 random configurations and materials: on 15 of them the primal simplex ends on an
    optimal basis whose vertex passes a row by 6e-11 to 1e-5 (Harris's ratio test lets rows be passed by its
    tolerance); dual simplex steps then take the violated rows in, keeping the multipliers >= 0, until the
    certificate holds. Every case is certified by the core and agrees with the reference path (DAQP) to 1e-9."""
    rng = np.random.default_rng(0)  # bench/plan.py's cases(robot, 1000): the same draws
    lim = robot.limits
    ref, quick = Planner(robot, PlanOptions()), Planner(robot, PlanOptions(core="fast"))
    n = certified = 0
    worst = 0.0
    while n < 1000:
        q = lim.q_min + (0.02 + 0.96 * rng.uniform(size=7)) * (lim.q_max - lim.q_min)
        try:
            robot.contact_terms(q, np.array([0.0, 0.0, -1.0]))
        except ModelError:  # no contact direction there: bench/plan.py draws again
            continue
        mat = Material("bench", 10 ** rng.uniform(2, 4.5), rng.uniform(0, 60), 10 ** rng.uniform(-3, -1.2))
        n += 1
        b = quick.solve(q, mat)
        certified += b.solver == fast.SOLVER_LABEL
        a = ref.solve(q, mat)
        worst = max(worst, abs(b.v_max - a.v_max) / max(abs(a.v_max), 1e-3))
    print(f"dual clean-up: {certified} of {n} certified by the core; worst relative difference {worst:.1e}")
    assert certified == n
    assert worst <= 1e-9


def test_bad_inputs_never_get_an_answer_from_the_core(robot):
    """NaN or out-of-range joint angles and a normal without direction: the core answers nothing (None), and the
    planner then raises the reference path's error; no speed comes out of the fast path for them."""
    quick = Planner(robot, PlanOptions(core="fast"))
    normal = np.array([0.0, 0.0, -1.0])
    assert quick._fast.solve(READY_POSE, DICE, normal).solver == fast.SOLVER_LABEL  # the good case is the core's
    nan_q = READY_POSE.copy()
    nan_q[1] = np.nan
    high_q = READY_POSE.copy()
    high_q[0] = robot.limits.q_max[0] + 0.01
    for q, message in ((nan_q, "not finite"), (high_q, "outside the joint limits")):
        assert quick._fast.solve(q, DICE, normal) is None
        assert quick._fast.sample(q, DICE, normal) is None
        with pytest.raises(ModelError, match=message):
            quick.solve(q, DICE, normal=normal)
    for bad_normal in (np.zeros(3), np.array([np.nan, 0.0, 1.0])):
        assert quick._fast.solve(READY_POSE, DICE, bad_normal) is None
        assert quick._fast.sample(READY_POSE, DICE, bad_normal) is None
