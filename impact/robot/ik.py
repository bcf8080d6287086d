"""Inverse kinematics: tool at a position, approach axis (tool z) along ``n``.

Five task coordinates (3 position, 2 for the axis direction) on a 7-joint arm
leave two degrees of redundancy, resolved toward a reference posture ``q_ref``
in the Jacobian's null space. Damped least squares; iterates stay inside the
joint position limits (with a small margin); a few deterministic restarts.
"""
from __future__ import annotations

from collections.abc import Iterator
from typing import TYPE_CHECKING

import numpy as np

from impact.errors import UnreachableError
from impact.robot.fastmath import FAST, IKKernels
from impact.robot.vectors import unit

if TYPE_CHECKING:  # for the annotations only: impact.robot.model imports this module (a cycle at run time)
    from impact.robot.model import RobotModel


def _task(model: "RobotModel", q: np.ndarray, target: np.ndarray, n: np.ndarray,
          eye3: np.ndarray, k: IKKernels) -> tuple[np.ndarray, np.ndarray]:
    """Task error (position; axis error perpendicular to the tool axis) and its Jacobian."""
    rotation, translation, J6 = model.tool_pose_and_jacobian(q)
    z = rotation[:, 2]
    e = np.empty(6)
    e[:3] = target - translation
    e[3:] = k.cross(z, n)  # rotating z toward n about z x n
    # Angular velocity about the tool axis does not change the axis: drop it.
    P = eye3 - np.outer(z, z)
    Jt = np.empty((6, J6.shape[1]))
    Jt[:3] = J6[:3]
    Jt[3:] = P @ J6[3:]
    return e, Jt


def _errors(model: "RobotModel", q: np.ndarray, target: np.ndarray, n: np.ndarray,
            k: IKKernels) -> tuple[float, float]:
    """Position error (m) and axis error (the norm of z x n) at ``q``."""
    pose = model.forward_kinematics(q)
    return k.norm(target - pose.translation), k.norm(k.cross(pose.rotation[:, 2], n))


def _descend(model: "RobotModel", q0: np.ndarray, target: np.ndarray, n: np.ndarray, q_ref: np.ndarray,
             iterations: int, tol: float, posture_gain: float, k: IKKernels) -> tuple[np.ndarray, float, float]:
    low = model.limits.q_min + 1e-3
    high = model.limits.q_max - 1e-3
    eye3, eye6, eye_n = np.eye(3), np.eye(6), np.eye(model.nq)
    q = k.clip(q0, low, high)
    for _ in range(iterations):
        e, Jt = _task(model, q, target, n, eye3, k)
        pos_err, ax_err = k.norm(e[:3]), k.norm(e[3:])
        damping = 1e-4 + 0.05 * min(1.0, pos_err + ax_err)
        JJt = Jt @ Jt.T + damping**2 * eye6
        pinv = Jt.T @ k.inv(JJt)  # damped least squares, J^T (J J^T + l^2 I)^-1
        step = pinv @ e
        null = eye_n - pinv @ Jt
        step += null @ (posture_gain * (q_ref - q))
        scale = min(1.0, 0.5 / max(1e-12, float(np.abs(step).max())))
        q = k.clip(q + scale * step, low, high)
        if pos_err < tol and ax_err < tol and k.norm(null @ (q_ref - q)) < 1e-5:
            break
    pos_err, ax_err = _errors(model, q, target, n, k)
    return q, pos_err, ax_err


def _seeds(q_ref: np.ndarray, restarts: int, nq: int) -> Iterator[np.ndarray]:
    """``q_ref``, then ``restarts`` fixed random perturbations of it (drawn only when a restart is needed)."""
    yield q_ref
    rng = np.random.default_rng(0)
    for _ in range(restarts):
        yield q_ref + rng.normal(0.0, 0.5, nq)


def solve_ik(model: "RobotModel", position: np.ndarray, normal: np.ndarray, q_ref: np.ndarray,
             tol: float = 1e-6, iterations: int = 400, restarts: int = 6, posture_gain: float = 0.2,
             kernels: IKKernels = FAST) -> np.ndarray:
    """A configuration with the tool at ``position`` (m) and its z axis along ``normal``.

    ``kernels``: the small-array operations (:mod:`impact.robot.fastmath`; ``bench/ik.py`` compares them).

    Raises :class:`UnreachableError` with the closest distance reached when no
    configuration inside the joint limits meets ``tol`` (m, and rad for the axis).
    """
    target = np.asarray(position, dtype=float).reshape(3)
    n = unit(normal)
    q_ref = np.asarray(q_ref, dtype=float)
    best = (np.inf, np.inf, q_ref)
    for seed in _seeds(q_ref, restarts, model.nq):
        q, pos_err, ax_err = _descend(model, seed, target, n, q_ref, iterations, tol, posture_gain, kernels)
        if pos_err < tol and ax_err < tol:
            # Polish the posture toward q_ref while holding the task.
            return q
        if pos_err + ax_err < best[0] + best[1]:
            best = (pos_err, ax_err, q)
    raise UnreachableError(
        f"the tool cannot reach {target.round(4).tolist()} m with its axis along {n.round(3).tolist()} "
        f"inside the joint limits: the closest reached is {best[0]:.4f} m away "
        f"(axis off by {np.degrees(best[1]):.2f} deg); choose a target nearer the robot",
        distance=best[0],
    )
