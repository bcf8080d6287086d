"""Inverse kinematics: tool at a position, approach axis (tool z) along ``n``.

Five task coordinates (3 position, 2 for the axis direction) on a 7-joint arm
leave two degrees of redundancy, resolved toward a reference posture ``q_ref``
in the Jacobian's null space. Damped least squares; iterates stay inside the
joint position limits (with a small margin); a few deterministic restarts.
"""
from __future__ import annotations

import math
from collections.abc import Iterator
from typing import TYPE_CHECKING

import numpy as np

from impact.errors import UnreachableError

if TYPE_CHECKING:
    from impact.robot.model import RobotModel


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` of two 3-vectors: the products and differences of ``np.cross``, without its overhead."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _fast_inverse():
    """The gufunc behind ``np.linalg.inv`` without its type checks (~9 us of ~11 us a call here).

    numpy's private module may move or change between releases: it is used only if it is
    there and gives exactly ``np.linalg.inv``'s answer on a probe matrix; otherwise the public
    function serves.
    """
    try:
        from numpy.linalg import _umath_linalg

        def inverse(a: np.ndarray) -> np.ndarray:
            return _umath_linalg.inv(a, signature="d->d")

        probe = np.array([[4.0, 1.0], [1.0, 3.0]])
        if np.array_equal(inverse(probe), np.linalg.inv(probe)):
            return inverse
    except Exception:  # noqa: BLE001 - any failure of the private path means: use the public one
        pass
    return np.linalg.inv


_inv = _fast_inverse()


def _clip(q: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """``np.clip(q, low, high)`` for ``low <= high`` (NaN propagates as there), without its wrapper's overhead."""
    return np.minimum(np.maximum(q, low), high)


def _norm(v: np.ndarray) -> float:
    """Euclidean norm, as ``np.linalg.norm`` computes it (sqrt of the dot product)."""
    return math.sqrt(float(v.dot(v)))


def _task(model: "RobotModel", q: np.ndarray, target: np.ndarray, n: np.ndarray,
          eye3: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Task error (position; axis error perpendicular to the tool axis) and its Jacobian."""
    rotation, translation, J6 = model.tool_pose_and_jacobian(q)
    z = rotation[:, 2]
    e = np.empty(6)
    e[:3] = target - translation
    e[3:] = _cross(z, n)  # rotating z toward n about z x n
    # Angular velocity about the tool axis does not change the axis: drop it.
    P = eye3 - np.outer(z, z)
    Jt = np.empty((6, J6.shape[1]))
    Jt[:3] = J6[:3]
    Jt[3:] = P @ J6[3:]
    return e, Jt


def _errors(model: "RobotModel", q: np.ndarray, target: np.ndarray, n: np.ndarray) -> tuple[float, float]:
    """Position error (m) and axis error (the norm of z x n) at ``q``."""
    pose = model.forward_kinematics(q)
    return _norm(target - pose.translation), _norm(_cross(pose.rotation[:, 2], n))


def _descend(model: "RobotModel", q0: np.ndarray, target: np.ndarray, n: np.ndarray, q_ref: np.ndarray,
             iterations: int, tol: float, posture_gain: float) -> tuple[np.ndarray, float, float]:
    low = model.limits.q_min + 1e-3
    high = model.limits.q_max - 1e-3
    eye3, eye6, eye_n = np.eye(3), np.eye(6), np.eye(model.nq)
    q = _clip(q0, low, high)
    for _ in range(iterations):
        e, Jt = _task(model, q, target, n, eye3)
        pos_err, ax_err = _norm(e[:3]), _norm(e[3:])
        damping = 1e-4 + 0.05 * min(1.0, pos_err + ax_err)
        JJt = Jt @ Jt.T + damping**2 * eye6
        pinv = Jt.T @ _inv(JJt)
        step = pinv @ e
        null = eye_n - pinv @ Jt
        step += null @ (posture_gain * (q_ref - q))
        scale = min(1.0, 0.5 / max(1e-12, float(np.abs(step).max())))
        q = _clip(q + scale * step, low, high)
        if pos_err < tol and ax_err < tol and _norm(null @ (q_ref - q)) < 1e-5:
            break
    pos_err, ax_err = _errors(model, q, target, n)
    return q, pos_err, ax_err


def _seeds(q_ref: np.ndarray, restarts: int, nq: int) -> Iterator[np.ndarray]:
    """``q_ref``, then ``restarts`` fixed random perturbations of it (drawn only when a restart is needed)."""
    yield q_ref
    rng = np.random.default_rng(0)
    for _ in range(restarts):
        yield q_ref + rng.normal(0.0, 0.5, nq)


def solve_ik(model: "RobotModel", position: np.ndarray, normal: np.ndarray, q_ref: np.ndarray,
             tol: float = 1e-6, iterations: int = 400, restarts: int = 6, posture_gain: float = 0.2) -> np.ndarray:
    """A configuration with the tool at ``position`` (m) and its z axis along ``normal``.

    Raises :class:`UnreachableError` with the closest distance reached when no
    configuration inside the joint limits meets ``tol`` (m, and rad for the axis).
    """
    from impact.robot.model import unit

    target = np.asarray(position, dtype=float).reshape(3)
    n = unit(normal)
    q_ref = np.asarray(q_ref, dtype=float)
    best = (np.inf, np.inf, q_ref)
    for seed in _seeds(q_ref, restarts, model.nq):
        q, pos_err, ax_err = _descend(model, seed, target, n, q_ref, iterations, tol, posture_gain)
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
