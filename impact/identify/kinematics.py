"""Tool position, velocity and external force from joint states (robot model).

Option (b): ``p = FK(q)``, ``pdot = J_p(q) qd``. Option (c): the tool force from
the external joint torques, ``F = pinv(J_p^T) tau_ext`` (paper Sec. V-A).

For a serial chain of revolute joints, :class:`BatchKinematics` evaluates the
forward kinematics of many samples at once with numpy, from the placements
and axes of the Pinocchio model (``T = prod_i M_i Rot(a_i, q_i)``,
``J_p qd = sum_i qd_i a_i x (p - o_i)``, axes and origins in the base frame):
:func:`tool_motion` by one array per matrix entry (:func:`column_motion`), the stacked
products (:meth:`BatchKinematics.motion`, :func:`tool_motion_stacked`) and Pinocchio
(:func:`tool_motion_pinocchio`) kept as its references; other models go through Pinocchio
sample by sample.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import TypeAlias

import numpy as np
import pinocchio as pin

from impact.robot import RobotModel

_AXES = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0), "JointModelRZ": (0.0, 0.0, 1.0)}


def _rotations(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations by ``angle`` about the unit ``axis`` (Rodrigues)."""
    x, y, z = axis
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.asarray(np.eye(3) + s * K + (1.0 - c) * (K @ K))


def _rotate(R: np.ndarray, axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """``R @ Rot(axis, angle)`` for stacks; column arithmetic when the axis is x, y or z."""
    k = int(np.argmax(np.abs(axis)))
    if abs(axis[k]) != 1.0:
        return np.asarray(R @ _rotations(axis, angle))
    i, j = [(1, 2), (2, 0), (0, 1)][k]  # Rot_k mixes columns i and j
    s = np.sign(axis[k]) * np.sin(angle)[:, None]
    c = np.cos(angle)[:, None]
    out = np.empty((len(angle), 3, 3))
    out[:, :, k] = R[:, :, k]
    out[:, :, i] = c * R[:, :, i] + s * R[:, :, j]
    out[:, :, j] = c * R[:, :, j] - s * R[:, :, i]
    return out


class BatchKinematics:
    """Vectorised forward kinematics of a chain of revolute joints (None when not such a chain)."""

    def __init__(self, robot: RobotModel) -> None:
        model = robot.model
        self.placements = []
        self.axes = []
        for i in range(1, model.njoints):
            joint = model.joints[i]
            name = joint.shortname()
            if model.parents[i] != i - 1 or joint.nq != 1:
                raise ValueError("not a serial chain of one-dof joints")
            if name in _AXES:
                axis = np.array(_AXES[name])
            elif name == "JointModelRevoluteUnaligned":
                axis = np.asarray(joint.extract().axis, dtype=float)
            else:
                raise ValueError(f"joint type {name} is not revolute")
            M = model.jointPlacements[i]
            self.placements.append((M.rotation.copy(), M.translation.copy()))
            self.axes.append(axis / np.linalg.norm(axis))
        self.idx_q = [model.joints[i].idx_q for i in range(1, model.njoints)]
        self.frame_parent = model.frames[robot.tool_id].parentJoint
        if self.frame_parent != model.njoints - 1:
            raise ValueError("the tool frame is not on the last joint")
        fp = model.frames[robot.tool_id].placement
        self.tool = (fp.rotation.copy(), fp.translation.copy())

    def frames(self, q: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray], np.ndarray, np.ndarray]:
        """Joint axes and origins in the base frame (per joint, (N, 3)), tool rotation and position."""
        n = len(q)
        R = np.broadcast_to(np.eye(3), (n, 3, 3))
        p = np.zeros((n, 3))
        axes, origins = [], []
        for (Mr, Mt), axis, iq in zip(self.placements, self.axes, self.idx_q):
            p = p + R @ Mt  # joint origin
            R = R @ Mr
            axes.append(R @ axis)
            origins.append(p)
            R = _rotate(R, axis, q[:, iq])
        Tr, Tt = self.tool
        return axes, origins, R @ Tr, p + R @ Tt

    def motion(self, q: np.ndarray, qd: np.ndarray | None) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
        """Tool positions (N, 3), velocities ``J_p qd`` (N, 3) and rotations (N, 3, 3)."""
        axes, origins, R_tool, p_tool = self.frames(q)
        vel = None
        if qd is not None:
            vel = np.zeros_like(p_tool)
            for a, o, iq in zip(axes, origins, self.idx_q):
                vel += qd[:, iq, None] * np.cross(a, p_tool - o)
        return p_tool, vel, R_tool


# The column form: one 1-D array per entry of a rotation or a vector (a number while it is the same for
# every sample), explicit multiply-adds instead of stacked 3x3 products and np.cross: about four times
# faster on long streams. A placement's zero entries add no term. The sums run in another order than the
# stacked products', so the two agree to rounding, not bit for bit (tests/test_identify_kinematics_columns.py).
Entry: TypeAlias = "np.ndarray | float"
Vec: TypeAlias = "list[Entry]"  # 3 entries
Mat: TypeAlias = "list[list[Entry]]"  # 3 rows of 3 entries


def _dot(row: Vec, v: np.ndarray) -> Entry:
    """``sum_m row[m] v[m]`` with ``v`` constant; a zero of ``v`` adds no term."""
    acc: Entry = 0.0
    for x, c in zip(row, v):
        if c == 0.0:
            continue
        term = x if c == 1.0 else x * c
        acc = term if isinstance(acc, float) and acc == 0.0 else acc + term
    return acc


def _times_const(R: Mat, M: np.ndarray) -> Mat:
    """``R @ M`` with ``M`` a constant 3x3 matrix."""
    return [[_dot(R[i], M[:, j]) for j in range(3)] for i in range(3)]


def _apply(R: Mat, v: np.ndarray) -> Vec:
    """``R @ v`` with ``v`` a constant 3-vector."""
    return [_dot(R[i], v) for i in range(3)]


def _turn(R: Mat, axis: np.ndarray, angle: np.ndarray) -> Mat:
    """``R @ Rot(axis, angle)``: two columns mixed when the axis is x, y or z, else Rodrigues' 3x3."""
    s, c = np.sin(angle), np.cos(angle)
    k = int(np.argmax(np.abs(axis)))
    if abs(axis[k]) == 1.0:
        i, j = [(1, 2), (2, 0), (0, 1)][k]  # Rot_k mixes columns i and j
        if axis[k] < 0:
            s = -s
        out = [list(row) for row in R]
        for r in range(3):
            out[r][i] = c * R[r][i] + s * R[r][j]
            out[r][j] = c * R[r][j] - s * R[r][i]
        return out
    x, y, z = axis
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    KK = K @ K
    one_c = 1.0 - c
    rot = [[(1.0 if m == j else 0.0) + s * K[m, j] + one_c * KK[m, j] for j in range(3)] for m in range(3)]
    return [[R[i][0] * rot[0][j] + R[i][1] * rot[1][j] + R[i][2] * rot[2][j] for j in range(3)] for i in range(3)]


def _full(x: Entry, n: int) -> np.ndarray:
    return x if isinstance(x, np.ndarray) else np.full(n, float(x))


def column_motion(batch: BatchKinematics, q: np.ndarray, qd: np.ndarray | None, with_rotation: bool,
                  pos: np.ndarray, vel: np.ndarray | None, rot: np.ndarray | None) -> None:
    """The tool's positions (N, 3) and velocities ``J_p qd`` (N, 3) of the joint samples ``q`` and ``qd``
    (N, nq), and its rotations (N, 3, 3) when ``with_rotation``, written into ``pos``, ``vel``, ``rot``."""
    n = len(q)
    R: Mat = [[1.0 if i == j else 0.0 for j in range(3)] for i in range(3)]
    p: Vec = [0.0, 0.0, 0.0]
    axes, origins = [], []
    for (Mr, Mt), axis, iq in zip(batch.placements, batch.axes, batch.idx_q):
        d = _apply(R, Mt)
        p = [p[i] + d[i] for i in range(3)]  # joint origin
        R = _times_const(R, Mr)
        axes.append(_apply(R, axis))
        origins.append(p)
        R = _turn(R, axis, q[:, iq])
    Tr, Tt = batch.tool
    d = _apply(R, Tt)
    tip = [p[i] + d[i] for i in range(3)]
    for i in range(3):
        pos[:, i] = tip[i]
    if rot is not None and with_rotation:
        Rt = _times_const(R, Tr)
        for i in range(3):
            for j in range(3):
                rot[:, i, j] = Rt[i][j]
    if vel is None or qd is None:
        return
    v: Vec = [0.0, 0.0, 0.0]
    for a, o, iq in zip(axes, origins, batch.idx_q):
        w = [tip[i] - o[i] for i in range(3)]
        rate = qd[:, iq]
        v = [v[0] + rate * (a[1] * w[2] - a[2] * w[1]),
             v[1] + rate * (a[2] * w[0] - a[0] * w[2]),
             v[2] + rate * (a[0] * w[1] - a[1] * w[0])]
    for i in range(3):
        vel[:, i] = _full(v[i], n)


def _batch(robot: RobotModel) -> BatchKinematics | None:
    try:
        return BatchKinematics(robot)
    except ValueError:
        return None


Motion = tuple[np.ndarray, "np.ndarray | None", "np.ndarray | None"]
_Fill = Callable[[BatchKinematics, np.ndarray, "np.ndarray | None", bool, np.ndarray, "np.ndarray | None",
                  "np.ndarray | None"], None]


def _stacked(batch: BatchKinematics, q: np.ndarray, qd: np.ndarray | None, with_rotation: bool,
             pos: np.ndarray, vel: np.ndarray | None, rot: np.ndarray | None) -> None:
    """:meth:`BatchKinematics.motion` written into the given arrays (the reference of ``column_motion``)."""
    p, v, R = batch.motion(q, qd)
    pos[:] = p
    if vel is not None:
        vel[:] = v
    if rot is not None and with_rotation:
        rot[:] = R


def tool_motion(robot: RobotModel, q: np.ndarray, qd: np.ndarray | None,
                rotation_frame: int | None = None, chunk: int = 8192, rows: np.ndarray | None = None,
                fill: _Fill = column_motion) -> Motion:
    """Tool positions (N, 3) m, velocities ``J_p qd`` (N, 3) m/s, and rotations (N, 3, 3)
    of the frame ``rotation_frame`` (a model frame id), all in the base frame; at the samples
    ``rows`` of ``q`` and ``qd`` when given (taken chunk by chunk: no full copies). A revolute
    chain's samples go through ``fill`` (:func:`column_motion`; :func:`tool_motion_stacked`: the
    stacked products), any other model through Pinocchio."""
    batch = _batch(robot) if rotation_frame in (None, robot.tool_id) else None
    if batch is None and rows is not None:
        return tool_motion_pinocchio(robot, q[rows], None if qd is None else qd[rows], rotation_frame)
    if batch is not None:
        n = len(q) if rows is None else len(rows)
        pos = np.empty((n, 3))
        vel = np.empty((n, 3)) if qd is not None else None
        rot = np.empty((n, 3, 3)) if rotation_frame is not None else None
        for s in range(0, n, chunk):  # bounded temporaries
            sl = slice(s, s + chunk)
            src = sl if rows is None else rows[sl]
            fill(batch, q[src], None if qd is None else qd[src], rot is not None, pos[sl],
                 None if vel is None else vel[sl], None if rot is None else rot[sl])
        return pos, vel, rot
    return tool_motion_pinocchio(robot, q, qd, rotation_frame)


def tool_motion_stacked(robot: RobotModel, q: np.ndarray, qd: np.ndarray | None,
                        rotation_frame: int | None = None, chunk: int = 20000, rows: np.ndarray | None = None
                        ) -> Motion:
    """:func:`tool_motion` through the stacked 3x3 products of :meth:`BatchKinematics.motion` (the
    reference of the column form: the same values to rounding)."""
    return tool_motion(robot, q, qd, rotation_frame, chunk, rows, fill=_stacked)


def tool_motion_pinocchio(robot: RobotModel, q: np.ndarray, qd: np.ndarray | None,
                          rotation_frame: int | None = None) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """The same as :func:`tool_motion`, one sample at a time with Pinocchio."""
    model, data, tool = robot.model, robot.model.createData(), robot.tool_id
    n = len(q)
    pos = np.empty((n, 3))
    vel = np.empty((n, 3)) if qd is not None else None
    rot = np.empty((n, 3, 3)) if rotation_frame is not None else None
    world = pin.LOCAL_WORLD_ALIGNED
    for i in range(n):
        if qd is not None:
            pin.forwardKinematics(model, data, q[i], qd[i])
            vel[i] = pin.getFrameVelocity(model, data, tool, world).linear  # type: ignore[index]  # vel is an array when qd is given
        else:
            pin.forwardKinematics(model, data, q[i])
        pos[i] = pin.updateFramePlacement(model, data, tool).translation
        if rotation_frame is not None:
            rot[i] = pin.updateFramePlacement(model, data, rotation_frame).rotation  # type: ignore[index]  # rot is an array when rotation_frame is given
    return pos, vel, rot


def force_from_torques(robot: RobotModel, q: np.ndarray, tau_ext: np.ndarray) -> np.ndarray:
    """``F = pinv(J_p^T) tau_ext`` (N, 3): the tool force that explains the external torques."""
    batch = _batch(robot)
    n = len(q)
    JT = np.empty((n, q.shape[1], 3))
    if batch is not None:
        axes, origins, _, p_tool = batch.frames(q)
        for a, o, iq in zip(axes, origins, batch.idx_q):
            JT[:, iq, :] = np.cross(a, p_tool - o)  # column iq of J_p
    else:
        model, data, tool = robot.model, robot.model.createData(), robot.tool_id
        for i in range(n):
            J = pin.computeFrameJacobian(model, data, q[i], tool, pin.LOCAL_WORLD_ALIGNED)
            JT[i] = J[:3].T
    return np.asarray(np.einsum("nij,nj->ni", np.linalg.pinv(JT), tau_ext))
