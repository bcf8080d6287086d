"""Closed-loop impacts: the limits monitor, the controller's tracking, the violation counter, logs.

Simulations are short (about 1.5 s of sim time at 1 kHz) and start a few
centimetres above the surface, at a fixed speed limit or through the planner.
"""
from __future__ import annotations

import numpy as np
import pytest

from impact.material import Material
from impact.robot import PANDA_LIMITS
from impact.sim.closed_loop import ControllerConfig, FixedSpeedLimit, ImpactController, interval_of_rows
from impact.sim.contact import KelvinVoigtBlock
from impact.sim.experiment import approach_path, approach_start, run_impact
from impact.sim.sensors import SensorConfig
from impact.sim.limits_monitor import LimitsMonitor, combine

N = np.array([0.0, 0.0, -1.0])
DICE = Material("dice", 1000.0, 20.0, 0.05)
CONTACT = np.array([0.45, 0.0, 0.3])


# -- the limits monitor ---------------------------------------------------------
def test_monitor_matches_hand_computed_ratios():
    lim = PANDA_LIMITS
    dt = 1e-3
    t = np.arange(5) * dt
    q = np.tile((lim.q_min + lim.q_max) / 2, (5, 1))
    qd = np.zeros((5, 7))
    qd[2, 1] = 1.0875  # half of 2.175 rad/s on joint 2
    qd[3, 6] = -2.871  # 1.1 x 2.61 rad/s on joint 7
    qdd = np.zeros((5, 7))
    qdd[1, 0] = -7.5  # half of 15 rad/s^2 on joint 1
    tau = np.zeros((5, 7))
    tau[:, 4] = [0.0, 0.5, 1.0, 1.2, 13.2]  # joint 5: steps of 0.5, 0.5, 0.2, 12 N m per ms; 13.2 > 12 N m
    z = np.array([-0.1, 0.0, 0.01, 0.03, 0.02])
    report = LimitsMonitor.from_arrays(lim, dt, q, qd, qdd, tau, z, max_penetration=0.04)
    assert report.qd[1] == pytest.approx(0.5)
    assert report.qd[6] == pytest.approx(1.1)
    assert report.qdd[0] == pytest.approx(0.5)
    assert report.tau[4] == pytest.approx(13.2 / 12.0)
    assert report.tau_rate[4] == pytest.approx(12.0 / 1.0)  # 12 N m in 1 ms against 1000 N m/s
    assert report.penetration == pytest.approx(0.03 / 0.04)
    assert report.saturation_count.tolist() == [0, 0, 0, 0, 1, 0, 0]
    assert report.violated
    names = " ".join(report.violations)
    assert "qd (joint 7" in names and "tau (joint 5" in names and "tau_rate (joint 5" in names
    assert "penetration" not in names  # 0.75 of z_max is fine
    assert len(t) == report.samples


def test_monitor_counts_positions_outside_and_combines_runs():
    lim = PANDA_LIMITS
    q = np.tile((lim.q_min + lim.q_max) / 2, (3, 1))
    q[1, 3] = lim.q_max[3] + 0.01
    zeros = np.zeros((3, 7))
    a = LimitsMonitor.from_arrays(lim, 1e-3, q, zeros, zeros, zeros)
    assert a.position_violations[3] == 1 and a.violated
    b = LimitsMonitor.from_arrays(lim, 1e-3, q[[0]], zeros[[0]] + 0.1, zeros[[0]], zeros[[0]])
    both = combine([a, b])
    assert both.qd == pytest.approx(0.1 / lim.qd_max)
    assert both.position_violations[3] == 1 and both.samples == 4


def test_interval_of_rows_against_brute_force():
    rng = np.random.default_rng(3)
    for _ in range(20):
        a, b = rng.normal(size=5), rng.normal(size=5)
        lo, hi = -np.abs(rng.normal(size=5)) - 0.1, np.abs(rng.normal(size=5)) + 0.1
        x_lo, x_hi = interval_of_rows(a, b, lo, hi)
        xs = np.linspace(-20, 20, 40001)
        ok = np.all((a[None] * xs[:, None] + b[None] >= lo) & (a[None] * xs[:, None] + b[None] <= hi), axis=1)
        if ok.any():
            assert x_lo == pytest.approx(xs[ok].min(), abs=2e-3) and x_hi == pytest.approx(xs[ok].max(), abs=2e-3)
        else:
            assert x_lo > x_hi


# -- the approach path ------------------------------------------------------------
def test_approach_path_retraces_to_the_ik_contact_pose(robot):
    path = approach_path(robot, CONTACT, N, height=0.1)
    p0, p1 = robot.tool_position(path[0]), robot.tool_position(path[-1])
    assert p0 == pytest.approx(CONTACT, abs=1e-5)
    assert float(N @ (p0 - p1)) == pytest.approx(0.1, abs=1e-5)  # 0.1 m back along n
    # every step is the self-motion-free direction J+ (no component in the null space of J)
    for k in (0, len(path) // 2):
        J = robot.contact_jacobian(path[k], N)
        step = path[k + 1] - path[k]
        null = step - J * (J @ step) / (J @ J)
        assert np.linalg.norm(null) < 1e-3 * np.linalg.norm(step)


# -- closed-loop runs ---------------------------------------------------------------
def _run(robot, v, height=0.2, material=DICE, true_k=None, f_des=40.0, duration=1.2, sensing=SensorConfig(seed=1)):
    q_start, q_contact = approach_start(robot, CONTACT, N, height)
    block = KelvinVoigtBlock(true_k or material.stiffness, material.damping, surface=CONTACT, normal=N)
    ctl = ImpactController(robot, N, FixedSpeedLimit(v), material, ControllerConfig(f_des=f_des))
    return run_impact(robot, q_start, block, ctl, material.max_penetration, duration=duration,
                      settle_after_contact=0.6, sensing=sensing), q_contact


@pytest.fixture(scope="module")
def planner(robot):
    from impact.plan import PlanOptions, Planner

    return Planner(robot, PlanOptions())


@pytest.fixture(scope="module")
def v_max(robot, planner):
    _, q_contact = approach_start(robot, CONTACT, N, 0.2)
    v = planner.solve(q_contact, DICE, N).v_max
    assert 0.5 < v < 1.2  # the dice-like material from a bin-picking pose: of the paper's order (0.9 m/s)
    return v


@pytest.fixture(scope="module")
def safe_run(robot, v_max):
    return _run(robot, v_max)


def test_run_at_the_planned_speed_keeps_every_limit(safe_run, v_max):
    run, _ = safe_run
    assert run.contact_time is not None
    assert not run.limits.violated, run.limits.violations
    assert run.limits.penetration <= 1.0
    assert np.all(run.tau_applied == run.tau_sent)  # nothing was clipped by the plant
    # the velocity task reached the limit and hit at it, less the controller's speed margin (speed_factor)
    assert run.pre_impact_velocity == pytest.approx(ControllerConfig().speed_factor * v_max, rel=0.01)
    assert run.pre_impact_velocity <= v_max * 1.005


def test_three_times_the_safe_speed_is_reported_unsafe(robot, v_max):
    run, _ = _run(robot, 3.0 * v_max, height=0.3)
    # accelerating within the joint limits over 0.3 m it reaches 1.6 v_max: far above the safe speed
    assert run.pre_impact_velocity > 1.5 * v_max
    assert run.limits.violated
    assert run.limits.penetration > 1.0 or np.max(run.limits.tau) > 1.0


def test_contact_time_and_pre_impact_velocity_agree_with_the_recorded_log(robot, safe_run, tmp_path):
    import pandas as pd

    from impact.sim.recording import write_run_log

    run, _ = safe_run
    out = tmp_path / "run.csv"
    summary = write_run_log(run, robot, out, "csv", seed=2)
    assert summary.bytes > 0
    df = pd.read_csv(out)
    wrench = df[df.stream == "wrench"]
    f = -wrench[["force_x_N", "force_y_N", "force_z_N"]].to_numpy() @ N  # material on tool is -f n
    t_force = wrench.time_s.to_numpy()
    first = t_force[np.flatnonzero(f > 2.0)[0]]
    assert abs(first - run.contact_time) <= 2.5e-3  # the force stream runs at 500 Hz
    # pre-impact speed from the logged joint stream: zd = J(q) qd at the sample where the tool reached the surface
    joints = df[df.stream == "joint"]
    k = int(np.argmin(np.abs(joints.time_s.to_numpy() - run.touch_time)))
    q = joints[[f"q{j}_rad" for j in range(1, 8)]].to_numpy()[k]
    qd = joints[[f"qd{j}_rad_s" for j in range(1, 8)]].to_numpy()[k]
    zd_log = float(robot.contact_jacobian(q, N) @ qd)
    assert zd_log == pytest.approx(run.pre_impact_velocity, abs=0.01)  # velocity noise 2e-3 rad/s per joint
    assert run.touch_time <= run.contact_time <= run.touch_time + 2.5e-3


def test_force_controller_reaches_its_reference_and_the_true_material_may_differ(robot, v_max):
    run, _ = _run(robot, 0.8 * v_max, true_k=1.2 * DICE.stiffness, f_des=30.0, duration=1.5,
                  sensing=SensorConfig.ideal())
    assert run.contact_time is not None and not run.limits.violated, run.limits.violations
    assert np.mean(run.f_true[-50:]) == pytest.approx(30.0, abs=1.0)
    # the steady penetration follows the true stiffness, not the planned one
    assert np.mean(run.z[-50:]) == pytest.approx(30.0 / (1.2 * DICE.stiffness), rel=0.05)


def test_planner_speed_limit_every_cycle_tracks_the_optimum(robot, planner):
    from impact.sim.closed_loop import PlannerSpeedLimit

    q_start, _ = approach_start(robot, CONTACT, N, 0.2)
    limit = PlannerSpeedLimit(planner, DICE, N, every=1)
    block = KelvinVoigtBlock(DICE.stiffness, DICE.damping, surface=CONTACT, normal=N)
    ctl = ImpactController(robot, N, limit, DICE, ControllerConfig(f_des=40.0))
    run = run_impact(robot, q_start, block, ctl, DICE.max_penetration, duration=0.8, settle_after_contact=0.15,
                     sensing=SensorConfig.ideal())
    assert limit.solves == run.detection_index  # one solve per approach cycle, none in contact
    assert run.touch_index is not None
    optimum = planner.solve(run.q[run.touch_index], DICE, N).v_max
    # the paper's goal: the pre-impact velocity within 5 % of the optimum at the contact pose (here: the speed margin)
    assert run.pre_impact_velocity == pytest.approx(ControllerConfig().speed_factor * optimum, rel=0.01)
    assert run.pre_impact_velocity <= optimum * 1.005
    assert not run.limits.violated, run.limits.violations


def test_impact_cli_json_figure_and_errors(cli, tmp_path):
    import json

    from impact.material import MaterialDocument, write_material

    write_material(tmp_path / "dice.toml", MaterialDocument(DICE))
    plot = tmp_path / "fig4.png"
    res = cli("simulate", "impact", "--material", str(tmp_path / "dice.toml"), "--contact", "0.45,0,0.3",
              "--height", "0.06", "--settle", "0.1", "--replan-every", "10", "--no-baseline", "--f-des", "30",
              "--plot", str(plot), "--json")
    assert res.exit_code == 0, res.stderr
    d = json.loads(res.stdout)
    run = d["run"]
    assert run["contact_time_s"] is not None and run["touch_time_s"] <= run["contact_time_s"]
    assert 0 < run["pre_impact_velocity_m_s"] <= d["planner_optimum_at_contact_m_s"] * 1.005
    assert set(run["limits"]["largest"]) >= {"qd", "qdd", "tau", "tau_rate", "penetration"}
    assert plot.stat().st_size > 10_000
    again = cli("simulate", "impact", "--material", str(tmp_path / "dice.toml"), "--plot", str(plot))
    assert again.exit_code == 2 and "exists" in again.stderr  # no overwrite without --force
    none = cli("simulate", "impact")
    assert none.exit_code == 2 and "--table" in none.stderr and "Traceback" not in none.stderr


# -- arriving in the table node's configuration ------------------------------------
def test_jacobian_rate_matches_finite_differences(robot):
    from impact.sim.closed_loop import contact_jacobian_rate

    rng = np.random.default_rng(5)
    q = approach_path(robot, CONTACT, N, height=0.05)[-1]
    qd = rng.normal(0.0, 0.5, 7)
    h = 1e-6
    fd = (robot.contact_jacobian(q + h * qd, N) - robot.contact_jacobian(q - h * qd, N)) / (2 * h)
    np.testing.assert_allclose(contact_jacobian_rate(robot, q, qd, N), fd, atol=1e-7)


def test_approach_arrives_in_the_node_configuration_with_no_self_motion(robot):
    """With the Ndot qd feed-forward and the pull onto the planned path, the touch happens in the IK node's
    configuration at the touch point (independently recomputed), with N qd ~ 0; without them it drifts."""
    from impact.sim.experiment import NodePosture, planned_approach, posture_gap, self_motion

    posture = NodePosture()
    q_start, q_contact, path = planned_approach(robot, CONTACT, N, 0.25, posture)
    gaps = {}
    aim = 0.97  # the approach speed (0.97 x 0.6 m/s) this drift was measured at, before the default aim became 0.95
    for name, config, ref in (("held", ControllerConfig(f_des=30.0, speed_factor=aim), path),
                              ("free", ControllerConfig(f_des=30.0, null_feedforward=False, posture_gain=0.0,
                                                        speed_factor=aim), None)):
        block = KelvinVoigtBlock(DICE.stiffness, DICE.damping, surface=CONTACT, normal=N)
        ctl = ImpactController(robot, N, FixedSpeedLimit(0.6), DICE, config, posture_path=ref)
        run = run_impact(robot, q_start, block, ctl, DICE.max_penetration, duration=1.2, settle_after_contact=0.05,
                         sensing=SensorConfig(seed=3))
        i = run.touch_index
        gap = posture_gap(robot, run.q[i], N, posture)
        # the recomputed node configuration is the IK solution at the touch position
        q_node = robot.inverse_kinematics(np.array(gap["position_m"]), N, tol=1e-6, posture_gain=0.5)
        assert np.linalg.norm(run.q[i] - q_node) == pytest.approx(gap["joint_distance_rad"], abs=1e-5)
        gaps[name] = gap["joint_distance_rad"]
        if name == "held":
            assert self_motion(robot, run.q[i], run.qd[i], N) < 0.02  # rad/s, against ~1 rad/s of joint speed
            assert gap["effective_mass_kg"] == pytest.approx(gap["node_effective_mass_kg"], rel=0.01)
    assert gaps["held"] < 3e-3
    assert gaps["free"] > 2.0 * gaps["held"]


def test_posture_path_interpolates_its_rows(robot):
    from impact.sim.experiment import planned_approach

    _, q_contact, path = planned_approach(robot, CONTACT, N, 0.01)
    np.testing.assert_allclose(path.at(CONTACT), q_contact)
    np.testing.assert_allclose(path.at(CONTACT + 0.5 * path.step * N * -1.0), 0.5 * (path.q[0] + path.q[1]))
    np.testing.assert_allclose(path.at(CONTACT + N), q_contact)  # inside the material: the contact posture
    np.testing.assert_allclose(path.at(CONTACT - 5.0 * N), path.q[-1])  # above the start: the start posture
