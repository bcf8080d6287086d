"""Robot model against independent computations."""
from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from impact.errors import ModelError, UnreachableError
from impact.robot import READY_POSE, Payload, RobotModel

N_DOWN = np.array([0.0, 0.0, -1.0])


def random_configurations(robot, count, seed=1):
    rng = np.random.default_rng(seed)
    lo, hi = robot.limits.q_min, robot.limits.q_max
    return [lo + (hi - lo) * rng.uniform(0.1, 0.9, robot.nq) for _ in range(count)]


def dh_forward_kinematics(q):
    """Franka's published (modified, Craig) DH parameters, flange, hand and TCP offsets."""
    a = [0, 0, 0, 0.0825, -0.0825, 0, 0.088]
    d = [0.333, 0, 0.316, 0, 0.384, 0, 0]
    alpha = [0, -np.pi / 2, np.pi / 2, np.pi / 2, -np.pi / 2, np.pi / 2, np.pi / 2]

    def rx(t):
        c, s = np.cos(t), np.sin(t)
        return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])

    def rz(t):
        c, s = np.cos(t), np.sin(t)
        return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])

    def tr(x, y, z):
        T = np.eye(4)
        T[:3, 3] = [x, y, z]
        return T

    T = np.eye(4)
    for i in range(7):
        T = T @ rx(alpha[i]) @ tr(a[i], 0, 0) @ rz(q[i]) @ tr(0, 0, d[i])
    return T @ tr(0, 0, 0.107) @ rz(-np.pi / 4) @ tr(0, 0, 0.1034)


@pytest.mark.parametrize("index", range(4))
def test_forward_kinematics_matches_franka_dh(robot, index):
    q = READY_POSE if index == 0 else random_configurations(robot, 4, seed=7)[index]
    T = dh_forward_kinematics(q)
    pose = robot.forward_kinematics(q)
    np.testing.assert_allclose(pose.translation, T[:3, 3], atol=1e-9)
    np.testing.assert_allclose(pose.rotation, T[:3, :3], atol=1e-9)


def test_ready_pose_points_down(robot):
    pose = robot.forward_kinematics(READY_POSE)
    np.testing.assert_allclose(pose.rotation[:, 2], N_DOWN, atol=1e-12)
    # 0.088 m (link 7 offset) ... the TCP sits 0.307 m ahead and 0.487 m up at the ready pose.
    np.testing.assert_allclose(pose.translation, [0.30689, 0.0, 0.48688], atol=1e-5)


def test_links_carry_identified_masses(robot):
    masses = [robot.model.inertias[i].mass for i in range(1, robot.model.njoints)]
    assert min(masses) > 0.5 and sum(masses) > 15.0


def test_jacobian_matches_finite_differences(robot):
    for q in random_configurations(robot, 5):
        Jp = robot.translational_jacobian(q)
        eps = 1e-6
        fd = np.column_stack([
            (robot.tool_position(q + eps * e) - robot.tool_position(q - eps * e)) / (2 * eps) for e in np.eye(7)
        ])
        np.testing.assert_allclose(Jp, fd, atol=1e-8)
        n = np.array([0.3, -0.2, -0.9])
        np.testing.assert_allclose(robot.contact_jacobian(q, n), (n / np.linalg.norm(n)) @ fd, atol=1e-8)


def test_jdot_qd_matches_finite_differences(robot):
    rng = np.random.default_rng(3)
    for q in random_configurations(robot, 5):
        qd = rng.uniform(-1.5, 1.5, 7)
        eps = 1e-6
        Jdot = (robot.translational_jacobian(q + eps * qd) - robot.translational_jacobian(q - eps * qd)) / (2 * eps)
        np.testing.assert_allclose(robot.tool_bias_acceleration(q, qd), Jdot @ qd, atol=1e-6)
        terms = robot.contact_terms(q, N_DOWN, qd)
        assert terms.jdot_qd == pytest.approx(N_DOWN @ Jdot @ qd, abs=1e-6)


def test_effective_mass_equals_aba_response_to_unit_force(robot):
    """A unit force along n at the tool accelerates it by 1/m along n (from rest, gravity balanced)."""
    for q in random_configurations(robot, 6):
        n = np.array([0.2, 0.1, -1.0])
        n /= np.linalg.norm(n)
        g = robot.gravity(q)
        qd = np.zeros(7)
        qdd = robot.forward_dynamics(q, qd, g, tool_force=n)
        acc_along_n = n @ robot.translational_jacobian(q) @ qdd
        assert robot.effective_mass(q, n) == pytest.approx(1.0 / acc_along_n, rel=1e-9)
        # and equals the operational-space inertia from Pinocchio's own M^-1
        Minv = pin.computeMinverse(robot.model, robot.data, q)
        Minv = np.triu(Minv) + np.triu(Minv, 1).T
        J = robot.contact_jacobian(q, n)
        assert robot.contact_terms(q, n).effective_mass == pytest.approx(1.0 / (J @ Minv @ J), rel=1e-9)


def test_payload_adds_point_mass_inertia(robot):
    """A 1 kg point mass at the TCP adds exactly m_p J_p^T J_p to M, and at least m_p along n."""
    heavy = RobotModel(payload=Payload(1.0))
    for q in [READY_POSE, *random_configurations(robot, 3)]:
        Jp = robot.translational_jacobian(q)
        np.testing.assert_allclose(heavy.mass_matrix(q), robot.mass_matrix(q) + Jp.T @ Jp, atol=1e-10)
        assert heavy.effective_mass(q, N_DOWN) >= robot.effective_mass(q, N_DOWN) + 1.0 - 1e-9


def test_ik_round_trips_at_random_reachable_targets(robot):
    rng = np.random.default_rng(11)
    for _ in range(12):
        target = np.array([rng.uniform(0.3, 0.6), rng.uniform(-0.3, 0.3), rng.uniform(0.1, 0.5)])
        q = robot.inverse_kinematics(target, N_DOWN)
        pose = robot.forward_kinematics(q)
        np.testing.assert_allclose(pose.translation, target, atol=1e-6)
        np.testing.assert_allclose(pose.rotation[:, 2], N_DOWN, atol=1e-6)
        assert np.all(q >= robot.limits.q_min) and np.all(q <= robot.limits.q_max)


def test_ik_tilted_normal(robot):
    n = np.array([0.0, 0.5, -1.0])
    n /= np.linalg.norm(n)
    q = robot.inverse_kinematics([0.45, 0.0, 0.3], n)
    np.testing.assert_allclose(robot.forward_kinematics(q).rotation[:, 2], n, atol=1e-6)


def test_ik_unreachable_reports_distance(robot):
    with pytest.raises(UnreachableError) as info:
        robot.inverse_kinematics([1.6, 0.0, 0.3], N_DOWN)
    assert info.value.distance > 0.5
    assert "closest reached" in str(info.value)


def test_unknown_tool_frame_lists_frames():
    with pytest.raises(ModelError, match="panda_hand_tcp"):
        RobotModel(tool_frame="no_such_frame")


def test_configuration_outside_limits(robot):
    q = READY_POSE.copy()
    q[3] = 0.5
    with pytest.raises(ModelError, match="panda_joint4"):
        robot.check_configuration(q)
