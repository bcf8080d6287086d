"""The IK speed tweaks of impact.robot.fastmath (cross product, inverse) give the same bits as plain numpy."""
from __future__ import annotations

import numpy as np

from impact.robot.fastmath import FAST, PLAIN, cross_fast, inv_fast
from impact.robot.ik import solve_ik
from impact.robot.model import READY_POSE


def test_cross_product_matches_numpy_bit_for_bit():
    rng = np.random.default_rng(7)
    # unit vectors (as the IK's tool axis and normal), wide magnitudes, and exact zeros/parallel pairs
    vectors = np.concatenate([rng.normal(size=(400, 3)), rng.normal(size=(100, 3)) * 10.0 ** rng.integers(-12, 12, (100, 1)),
                              np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])])
    pairs = rng.integers(0, len(vectors), (2000, 2))
    for i, j in pairs:
        a, b = vectors[i], vectors[j]
        assert np.array_equal(cross_fast(a, b), np.cross(a, b))
        assert np.array_equal(cross_fast(a, a), np.zeros(3))  # a x a = 0 exactly, as numpy


def test_inverse_matches_numpy_bit_for_bit(robot):
    assert inv_fast is not np.linalg.inv, "numpy's private inverse is gone here: remove the tweak (bench/ik.py)"
    rng = np.random.default_rng(3)
    for _ in range(300):  # damped J J^T as the IK forms it, at random postures, plus ill-conditioned ones
        J = robot.tool_jacobian(rng.uniform(robot.limits.q_min, robot.limits.q_max))
        damping = 10.0 ** rng.uniform(-4, -1)
        A = J @ J.T + damping**2 * np.eye(6)
        assert np.array_equal(inv_fast(A), np.linalg.inv(A))
        # and it is an inverse (independent of either implementation): A A^-1 = I to rounding
        assert np.abs(A @ inv_fast(A) - np.eye(6)).max() < 1e-8 * np.linalg.cond(A)


def test_ik_with_the_tweaks_equals_plain_numpy_ik(robot):
    normal = np.array([0.0, 0.0, -1.0])
    for position in ([0.45, 0.0, 0.3], [0.55, -0.15, 0.15], [0.38, 0.18, 0.42]):
        q_fast = solve_ik(robot, np.array(position), normal, READY_POSE, tol=1e-6, posture_gain=0.5, kernels=FAST)
        q_plain = solve_ik(robot, np.array(position), normal, READY_POSE, tol=1e-6, posture_gain=0.5, kernels=PLAIN)
        assert np.array_equal(q_fast, q_plain)
        # and it is an IK answer: the tool at the position (forward kinematics, independent of the IK loop)
        assert np.linalg.norm(robot.tool_position(q_fast) - position) < 1e-6
