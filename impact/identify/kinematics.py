"""Tool position, velocity and external force from joint states (robot model).

Option (b): ``p = FK(q)``, ``pdot = J_p(q) qd``. Option (c): the tool force from
the external joint torques, ``F = pinv(J_p^T) tau_ext`` (paper Sec. V-A).
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from impact.robot import RobotModel


def tool_motion(robot: RobotModel, q: np.ndarray, qd: np.ndarray | None,
                rotation_frame: int | None = None) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """Tool positions (N, 3) m, velocities ``J_p qd`` (N, 3) m/s, and rotations (N, 3, 3)
    of the frame ``rotation_frame`` (a model frame id), all in the base frame."""
    model, data, tool = robot.model, robot.model.createData(), robot.tool_id
    n = len(q)
    pos = np.empty((n, 3))
    vel = np.empty((n, 3)) if qd is not None else None
    rot = np.empty((n, 3, 3)) if rotation_frame is not None else None
    world = pin.LOCAL_WORLD_ALIGNED
    for i in range(n):
        if qd is not None:
            pin.forwardKinematics(model, data, q[i], qd[i])
            vel[i] = pin.getFrameVelocity(model, data, tool, world).linear  # type: ignore[index]
        else:
            pin.forwardKinematics(model, data, q[i])
        pos[i] = pin.updateFramePlacement(model, data, tool).translation
        if rotation_frame is not None:
            rot[i] = pin.updateFramePlacement(model, data, rotation_frame).rotation  # type: ignore[index]
    return pos, vel, rot


def force_from_torques(robot: RobotModel, q: np.ndarray, tau_ext: np.ndarray) -> np.ndarray:
    """``F = pinv(J_p^T) tau_ext`` (N, 3): the tool force that explains the external torques."""
    model, data, tool = robot.model, robot.model.createData(), robot.tool_id
    n = len(q)
    JT = np.empty((n, q.shape[1], 3))
    for i in range(n):
        J = pin.computeFrameJacobian(model, data, q[i], tool, pin.LOCAL_WORLD_ALIGNED)
        JT[i] = J[:3].T
    return np.einsum("nij,nj->ni", np.linalg.pinv(JT), tau_ext)
