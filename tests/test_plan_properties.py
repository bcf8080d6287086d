"""Properties of the planner: monotonicity, the paper's counts and numbers, bindings, robustness, pickling."""
from __future__ import annotations

import pickle
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from impact.errors import PlanError
from impact.material import Material
from impact.plan import Binding, PlanOptions, Planner, PlanStatus, plan_impact, plan_robust
from impact.plan.mpc import n_inequalities
from impact.robot import READY_POSE, RobotModel
from plan_reference import reference_lp

DICE = Material("dice", 1000.0, 20.0, 0.05)


@pytest.fixture(scope="module")
def planner(robot):
    return Planner(robot, PlanOptions())


def configurations(robot, n, seed):
    rng = np.random.default_rng(seed)
    lim = robot.limits
    out = []
    while len(out) < n:
        q = lim.q_min + (0.05 + 0.9 * rng.uniform(size=7)) * (lim.q_max - lim.q_min)
        if abs(robot.contact_jacobian(q, [0, 0, -1.0])).sum() > 0.05:
            out.append(q)
    return out


def test_more_penetration_never_lowers_velocity_and_zero_gives_zero(robot, planner):
    z_values = [0.0, 1e-4, 1e-3, 3e-3, 0.01, 0.02, 0.05, 0.1, 0.3]
    for q in configurations(robot, 8, 1):
        for k, d in ((1000.0, 20.0), (8000.0, 2.0)):
            v = [planner.solve(q, Material("m", k, d, z)).v_max for z in z_values]
            assert v[0] == 0.0
            assert np.all(np.diff(v) >= -1e-9), v
            assert v[-1] > 0


def test_tighter_torque_limits_never_raise_velocity(robot):
    scales = [1.0, 0.8, 0.6, 0.45, 0.3]
    planners = [Planner(RobotModel(limits=robot.limits.scaled(torque=s))) for s in scales]
    for q in configurations(robot, 8, 2):
        for mat in (DICE, Material("stiff", 20000.0, 50.0, 0.005)):
            v = [p.solve(q, mat).v_max for p in planners]
            assert np.all(np.diff(v) <= 1e-9), v


def test_torques_that_cannot_hold_gravity_give_zero_with_a_reason(robot):
    weak = Planner(RobotModel(limits=robot.limits.scaled(torque=0.1)))
    res = weak.solve(READY_POSE, DICE)
    assert res.status is PlanStatus.INFEASIBLE and res.v_max == 0.0 and res.binding is Binding.NONE
    terms = weak.robot.contact_terms(READY_POSE, [0, 0, -1.0])
    over = [f"panda_joint{j + 1} torque" for j in range(7) if abs(terms.h[j]) > weak.robot.limits.tau_max[j]]
    assert over and all(name in res.reason for name in over), res.reason
    ref = reference_lp(terms.J, terms.M, terms.h, robot.limits, 1000.0, 20.0, 0.05, tau_scale=0.1)
    assert ref.status == 2  # HiGHS agrees: infeasible


def test_paper_inequality_count_with_six_edges(robot, planner):
    """h = 20 and a 6-edge polygon: 4*21 + 6*20 = 204 inequalities (direct and Bretl-Lall alike)."""
    assert n_inequalities(20, 6) == 204
    rng = np.random.default_rng(0)
    lim = robot.limits
    for i in range(400):  # most exact polygons have 4 or 5 edges; find one with 6
        q = lim.q_min + (0.05 + 0.9 * rng.uniform(size=7)) * (lim.q_max - lim.q_min)
        normal = np.array([0, 0, -1.0]) if i % 2 else rng.normal(size=3)
        try:
            if planner.limits(q, normal).polygon.n_edges == 6:
                break
        except Exception:  # noqa: BLE001 - singular directions are skipped
            continue
    else:
        pytest.fail("no 6-edge polygon found")
    exact = planner.solve(q, DICE, normal=normal)
    assert exact.polygon.n_edges == 6 and exact.n_inequalities == 204
    bl = Planner(robot, PlanOptions(polygon="bretl-lall", polygon_max_vertices=6, polygon_tolerance=0.0))
    res = bl.solve(q, DICE, normal=normal)
    assert res.polygon.n_edges == 6 and res.n_inequalities == 204
    assert np.isclose(res.v_max, exact.v_max, rtol=1e-6)
    # stopped at six vertices on a 4-edge polygon, Bretl-Lall is exact too; on any polygon it is inner
    q4 = READY_POSE
    assert bl.solve(q4, DICE).v_max <= planner.solve(q4, DICE).v_max + 1e-9


def test_dice_from_a_bin_picking_pose_is_of_the_papers_order(robot, planner):
    """Paper: 0.898 m/s at contact with the dice (k ~ 1000 N/m, d ~ 20 N s/m, 5 cm)."""
    res = planner.solve(READY_POSE, DICE)
    print(f"dice at the ready pose: v_max = {res.v_max:.4f} m/s, binding {res.binding_detail}, "
          f"m = {res.effective_mass:.3f} kg")
    assert 0.75 < res.v_max < 1.05
    q_bin = robot.inverse_kinematics(np.array([0.5, 0.0, 0.25]), np.array([0, 0, -1.0]))
    res2 = planner.solve(q_bin, DICE)
    print(f"dice above a bin at (0.5, 0, 0.25) m: v_max = {res2.v_max:.4f} m/s, binding {res2.binding_detail}")
    assert 0.5 < res2.v_max < 1.2


def test_bindings_name_the_limit(robot, planner):
    q = READY_POSE
    tiny = planner.solve(q, Material("thin", 1000.0, 20.0, 0.002))
    assert tiny.binding is Binding.PENETRATION
    deep = planner.solve(q, Material("deep soft", 5.0, 0.0, 0.5))  # at the bound: z_max binds nothing
    assert deep.binding is Binding.VELOCITY
    assert np.isclose(deep.v_max, deep.velocity_bounds[1], rtol=1e-7)
    assert "velocity" in deep.binding_detail and "panda_joint" in deep.binding_detail
    weak = Planner(RobotModel(limits=robot.limits.scaled(torque=0.25))).solve(q, DICE)
    assert weak.binding is Binding.TORQUE and "torque" in weak.binding_detail
    # the binding limit matters: relaxing it raises the optimum
    looser = Planner(RobotModel(limits=robot.limits.scaled(torque=0.3))).solve(q, DICE)
    assert looser.v_max > weak.v_max


def test_secondary_objectives_keep_the_optimum(robot):
    q = READY_POSE
    mat = Material("foam", 3000.0, 30.0, 0.08)  # k z_max = 240 N: 60 N is reachable
    out = {}
    for sec in ("force", "effort", "none"):
        res = Planner(robot, PlanOptions(secondary=sec)).solve(q, mat)
        out[sec] = res
        assert res.trajectory.zd[0] >= res.v_max - 2e-7
    assert np.isclose(out["force"].v_max, out["effort"].v_max, rtol=1e-9)
    assert abs(out["force"].trajectory.f[-1] - 60.0) < 1.0  # the force plan settles at f_des
    u_force, u_effort = out["force"].trajectory.u, out["effort"].trajectory.u
    assert np.sum(u_effort**2) <= np.sum(u_force**2) * (1 + 1e-6)


def test_robust_takes_the_smallest_corner(robot, planner):
    mat = Material("learned", 1000.0, 20.0, 0.02, stiffness_ci95=(700.0, 1400.0), damping_ci95=(5.0, 35.0))
    res, label = plan_robust(planner, READY_POSE, mat)
    corners = [planner.solve(READY_POSE, Material("c", k, d, 0.02)).v_max
               for k in (700.0, 1400.0) for d in (5.0, 35.0)] + [planner.solve(READY_POSE, Material("c", 1050, 20, 0.02)).v_max]
    assert np.isclose(res.v_max, min(corners), rtol=1e-12)
    assert "stiffness" in label
    assert res.v_max <= planner.solve(READY_POSE, mat).v_max + 1e-12
    with pytest.raises(PlanError, match="interval"):
        plan_robust(planner, READY_POSE, DICE)


def _solve_in_worker(blob: bytes) -> float:
    planner = pickle.loads(blob)
    return planner.solve(READY_POSE, DICE).v_max


def test_planner_pickles_and_runs_in_a_worker(robot, planner):
    blob = pickle.dumps(planner)
    assert pickle.loads(blob).solve(READY_POSE, DICE).v_max == planner.solve(READY_POSE, DICE).v_max
    with ProcessPoolExecutor(max_workers=1) as pool:
        v = pool.submit(_solve_in_worker, blob).result()
    assert np.isclose(v, planner.solve(READY_POSE, DICE).v_max, rtol=1e-12)


def test_plan_impact_convenience(robot):
    res = plan_impact(robot, READY_POSE, DICE, normal=np.array([0, 0, -1.0]), options=PlanOptions(solver="piqp"))
    assert res.status is PlanStatus.OPTIMAL and res.v_max > 0.5


def test_between_samples_fine_keeps_the_bounds(robot, planner):
    """dt = 25 ms on 1000 N/m, 20 N s/m, 1 mm: the plan leaves z_max between samples; "fine" does not."""
    mat = Material("thin", 1000.0, 20.0, 0.001)
    rep = planner.with_options(between_samples="report").solve(READY_POSE, mat)
    fine = planner.with_options(between_samples="fine", substeps=10).solve(READY_POSE, mat)
    tight = planner.with_options(between_samples="tighten", substeps=10).solve(READY_POSE, mat)
    over = rep.between.excess["penetration z_max (m)"]
    print(f"dt 25 ms: v {rep.v_max:.4f} m/s, z exceeds z_max by {over * 1e3:.3f} mm between samples; "
          f"fine: v {fine.v_max:.4f} m/s (worst {fine.between.worst_relative:.2e}); tighten: v {tight.v_max:.4f}")
    assert over > 1e-4
    assert fine.v_max < rep.v_max and tight.v_max < rep.v_max
    # 10 sub-samples per step, checked on 50: what is left is small
    assert fine.between.excess["penetration z_max (m)"] < 0.02 * over


@pytest.mark.slow
def test_between_samples_example_of_the_issue(robot):
    """dt = 25 ms promises more speed than dt = 1 ms over the same 0.5 s horizon (issue: about 7 %)."""
    mat = Material("thin", 1000.0, 20.0, 0.001)
    coarse = Planner(robot, PlanOptions(secondary="none")).solve(READY_POSE, mat).v_max
    fine = Planner(robot, PlanOptions(horizon=500, dt=0.001, secondary="none", solver="piqp")).solve(READY_POSE, mat).v_max
    ratio = coarse / fine
    print(f"v(dt 25 ms) = {coarse:.4f} m/s, v(dt 1 ms) = {fine:.4f} m/s: {100 * (ratio - 1):.1f} % more")
    assert 1.02 < ratio < 1.12


def test_plan_result_contract_keyword_frozen_enum_and_json_spelling(robot):
    """PlanResult is built by keyword and frozen; status is a PlanStatus whose value is what --json prints;
    the back end used comes back in the result (the planner keeps no per-solve state)."""
    import dataclasses
    import json

    from impact.plan import PlanResult

    planner = Planner(robot, PlanOptions(secondary="none"))
    res = planner.solve(READY_POSE, DICE)
    assert res.status is PlanStatus.OPTIMAL and res.optimal and res.solver == "daqp"
    assert json.loads(json.dumps({"s": res.to_dict()["status"]}))["s"] == "optimal"
    assert not hasattr(planner, "_used")
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.v_max = 2.0  # type: ignore[misc]  # frozen: the assignment must fail
    with pytest.raises(TypeError):
        PlanResult(0.0, PlanStatus.OPTIMAL)  # type: ignore[misc]  # positional arguments are refused
    assert f"{PlanStatus.INFEASIBLE}" == "infeasible"
