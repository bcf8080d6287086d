"""Vectorised forward kinematics and J_p qd against Pinocchio, and the torque-to-force map."""
from __future__ import annotations

import numpy as np

from impact.identify.kinematics import BatchKinematics, force_from_torques, tool_motion, tool_motion_pinocchio
from impact.robot.model import READY_POSE


def test_batch_kinematics_matches_pinocchio(robot):
    rng = np.random.default_rng(0)
    q = READY_POSE + 0.4 * rng.standard_normal((200, 7))
    qd = rng.standard_normal((200, 7))
    p, v, R = tool_motion(robot, q, qd, robot.tool_id, chunk=64)
    p0, v0, R0 = tool_motion_pinocchio(robot, q, qd, robot.tool_id)
    np.testing.assert_allclose(p, p0, atol=1e-12)
    np.testing.assert_allclose(v, v0, atol=1e-12)
    np.testing.assert_allclose(R, R0, atol=1e-12)
    # J_p qd against a finite difference of the positions along qd
    h = 1e-7
    p_h, _, _ = tool_motion(robot, q + h * qd, None)
    np.testing.assert_allclose((p_h - p) / h, v, atol=1e-5)
    assert BatchKinematics(robot).idx_q == list(range(7))


def test_force_from_external_torques_inverts_jacobian_transpose(robot):
    rng = np.random.default_rng(1)
    q = READY_POSE + 0.3 * rng.standard_normal((50, 7))
    F = rng.standard_normal((50, 3)) * 20
    tau = np.stack([robot.translational_jacobian(qi).T @ Fi for qi, Fi in zip(q, F)])
    np.testing.assert_allclose(force_from_torques(robot, q, tau), F, atol=1e-9)
