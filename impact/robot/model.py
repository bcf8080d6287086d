"""Rigid-body model of the arm (Pinocchio), with the contact-space quantities.

Conventions (``shared/spec/model.md``): base-frame positions; ``n`` the unit
normal into the material; ``J = n^T J_p`` the 1 x n contact Jacobian; ``M qdd +
h = tau - J^T f``; effective mass ``m = (J M^-1 J^T)^-1``.

A :class:`RobotModel` owns its Pinocchio ``Data``: it is cheap to build one per
process or thread, and none is shared.
"""
from __future__ import annotations

from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from impact.errors import ModelError
from impact.robot.ik import solve_ik
from impact.robot.limits import PANDA_LIMITS, JointLimits
from impact.robot.vectors import unit as unit  # re-exported: importable from here, as before

READY_POSE = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])
DEFAULT_TOOL_FRAME = "panda_hand_tcp"
DEFAULT_NORMAL = np.array([0.0, 0.0, -1.0])
_PANDA_URDF_IN_PACKAGE = "cmeel.prefix/share/example-robot-data/robots/panda_description/urdf/panda.urdf"


def panda_urdf_path() -> Path:
    """Path of the Panda URDF shipped by the ``example-robot-data`` package."""
    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        raise ModelError("the example-robot-data package is not installed; run `pip install example-robot-data`") from None
    path = Path(str(dist.locate_file(_PANDA_URDF_IN_PACKAGE)))
    if not path.is_file():
        raise ModelError(
            f"example-robot-data {dist.version} has no {_PANDA_URDF_IN_PACKAGE}; install a release >= 4.1"
        )
    return path


@dataclass(frozen=True)
class Payload:
    """An extra rigid load fixed to the tool frame."""

    mass: float  # kg
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m, in the tool frame


@dataclass(frozen=True)
class ContactTerms:
    """Everything the planner needs at one configuration, along one normal."""

    q: np.ndarray
    qd: np.ndarray
    normal: np.ndarray  # unit, into the material
    position: np.ndarray  # tool position, m, base frame
    J: np.ndarray  # (n,) contact Jacobian n^T J_p, m/rad
    M: np.ndarray  # (n, n) joint-space inertia
    h: np.ndarray  # (n,) gravity + Coriolis + centrifugal, N m
    jdot_qd: float  # n^T Jdot_p qd, m/s^2
    effective_mass: float  # kg


class RobotModel:
    """A fixed-base arm with one tool frame, and its hardware limits."""

    def __init__(
        self,
        urdf: Path | str | None = None,
        tool_frame: str = DEFAULT_TOOL_FRAME,
        limits: JointLimits = PANDA_LIMITS,
        payload: Payload | None = None,
        tool_offset: tuple[float, float, float] = (0.0, 0.0, 0.0),
        tool_transform: np.ndarray | None = None,
        tool_name: str | None = None,
        armature: tuple[float, ...] | None = None,
    ) -> None:
        """``tool_transform`` (4 x 4, m) places a new frame ``tool_name`` relative to ``tool_frame``
        (libfranka's ``F_T_EE`` when ``tool_frame`` is the flange); that new frame is then the tool.
        ``armature`` (kg m^2, one per joint) adds the rotors' reflected inertia to ``M``'s diagonal."""
        urdf_path = Path(urdf) if urdf is not None else panda_urdf_path()
        if not urdf_path.is_file():
            raise ModelError(f"URDF file {urdf_path} not found")
        try:
            full = pin.buildModelFromUrdf(str(urdf_path))
        except Exception as exc:  # Pinocchio raises plain RuntimeError/ValueError
            raise ModelError(f"cannot build a model from {urdf_path}: {exc}") from None
        self.urdf_path = urdf_path
        self.model = self._reduce(full, limits)
        self.limits = limits
        self.joint_names = tuple(self.model.names[1:])
        if self.joint_names != tuple(limits.joint_names):
            raise ModelError(
                f"joint order of {urdf_path.name} {list(self.joint_names)} differs from the limits' {list(limits.joint_names)}"
            )
        self._check_inertias()
        if armature is not None:
            arm = np.asarray(armature, dtype=float).reshape(-1)
            if arm.shape != (self.model.nv,) or not np.all(np.isfinite(arm)) or np.any(arm < 0):
                raise ModelError(f"armature needs {self.model.nv} finite non-negative values, kg m^2; got {arm.tolist()}")
            self.model.armature = arm
        self.tool_frame = tool_frame
        self.tool_id = self._tool_frame_id(tool_frame, tool_offset)
        if tool_transform is not None:
            self.tool_id = self._add_tool_transform(self.tool_id, np.asarray(tool_transform, dtype=float),
                                                    tool_name or f"{tool_frame}_ee")
            self.tool_frame = self.model.frames[self.tool_id].name
        if payload is not None:
            self._add_payload(payload)
        self.data = self.model.createData()
        self.nq = self.model.nq
        self._upper = np.triu(np.ones((self.nq, self.nq), dtype=bool))  # mask of CRBA's filled triangle

    # -- construction -------------------------------------------------------
    @staticmethod
    def _reduce(full: pin.Model, limits: JointLimits) -> pin.Model:
        """Lock every joint that the limits do not name (the Panda's fingers)."""
        missing = [n for n in limits.joint_names if not full.existJointName(n)]
        if missing:
            raise ModelError(f"the URDF has no joint(s) {', '.join(missing)}; joints there: {', '.join(full.names[1:])}")
        keep = set(limits.joint_names)
        lock = [full.getJointId(n) for n in full.names[1:] if n not in keep]
        if not lock:
            return full
        return pin.buildReducedModel(full, lock, pin.neutral(full))

    def _check_inertias(self) -> None:
        masses = [self.model.inertias[i].mass for i in range(1, self.model.njoints)]
        if min(masses) <= 0.0:
            raise ModelError(
                f"{self.urdf_path.name} has links without mass (masses {np.round(masses, 3).tolist()} kg); "
                "use an example-robot-data release that carries the identified inertial parameters"
            )

    def _tool_frame_id(self, name: str, offset: tuple[float, float, float]) -> int:
        if not self.model.existFrame(name):
            frames = sorted({f.name for f in self.model.frames if f.name != "universe"})
            raise ModelError(f"unknown tool frame {name!r}; frames of the model: {', '.join(frames)}")
        fid = self.model.getFrameId(name)
        if np.allclose(offset, 0.0):
            return int(fid)
        parent = self.model.frames[fid]
        placement = parent.placement * pin.SE3(np.eye(3), np.asarray(offset, dtype=float))
        frame = pin.Frame(f"{name}_offset", parent.parentJoint, fid, placement, pin.FrameType.OP_FRAME)
        return int(self.model.addFrame(frame))

    def _add_tool_transform(self, parent_id: int, T: np.ndarray, name: str) -> int:
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise ModelError(f"the tool transform must be a finite 4 x 4 matrix, got shape {T.shape}")
        R = T[:3, :3]
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0 or not np.allclose(T[3], [0, 0, 0, 1]):
            raise ModelError("the tool transform is not a rigid transform (its rotation must be orthonormal, "
                             "its last row 0 0 0 1)")
        if self.model.existFrame(name):
            raise ModelError(f"the model already has a frame {name!r}; name the tool frame differently")
        parent = self.model.frames[parent_id]
        placement = parent.placement * pin.SE3(R, T[:3, 3])
        return int(self.model.addFrame(pin.Frame(name, parent.parentJoint, parent_id, placement, pin.FrameType.OP_FRAME)))

    def _add_payload(self, payload: Payload) -> None:
        if payload.mass < 0:
            raise ModelError(f"payload mass {payload.mass} kg is negative")
        frame = self.model.frames[self.tool_id]
        load = pin.Inertia(payload.mass, np.asarray(payload.com, dtype=float), np.zeros((3, 3)))
        joint = frame.parentJoint
        self.model.inertias[joint] = self.model.inertias[joint] + frame.placement.act(load)

    # -- kinematics ---------------------------------------------------------
    def check_configuration(self, q: np.ndarray) -> np.ndarray:
        """``q`` as a float array of the right size, inside the joint position limits."""
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.shape != (self.nq,):
            raise ModelError(f"a configuration has {self.nq} joint angles, got {q.size}")
        if not np.all(np.isfinite(q)):
            raise ModelError(f"configuration {q.tolist()} is not finite")
        low, high = self.limits.q_min, self.limits.q_max
        bad = [i for i in range(self.nq) if not low[i] <= q[i] <= high[i]]
        if bad:
            detail = "; ".join(f"{self.joint_names[i]} = {q[i]:.4f} rad not in [{low[i]}, {high[i]}]" for i in bad)
            raise ModelError(f"configuration outside the joint limits: {detail}")
        return q

    def forward_kinematics(self, q: np.ndarray) -> pin.SE3:
        """Pose of the tool frame in the base frame."""
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return self.data.oMf[self.tool_id].copy()

    def tool_position(self, q: np.ndarray) -> np.ndarray:
        out: np.ndarray = self.forward_kinematics(q).translation.copy()
        return out

    def tool_jacobian(self, q: np.ndarray) -> np.ndarray:
        """6 x n frame Jacobian, base-frame aligned: rows [linear; angular]."""
        q = np.asarray(q, dtype=float)
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        out: np.ndarray = pin.getFrameJacobian(self.model, self.data, self.tool_id, pin.LOCAL_WORLD_ALIGNED).copy()
        return out

    def tool_pose_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Tool rotation (3 x 3), position (3,) and 6 x n Jacobian from one Pinocchio pass.

        The same bits as :meth:`forward_kinematics` and :meth:`tool_jacobian`, which each make their own pass.
        """
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, np.asarray(q, dtype=float))
        pin.updateFramePlacements(model, data)
        pose = data.oMf[self.tool_id]
        J6 = pin.getFrameJacobian(model, data, self.tool_id, pin.LOCAL_WORLD_ALIGNED)
        return pose.rotation.copy(), pose.translation.copy(), J6

    def translational_jacobian(self, q: np.ndarray) -> np.ndarray:
        """``J_p``: 3 x n translational Jacobian of the tool point."""
        return self.tool_jacobian(q)[:3]

    def contact_jacobian(self, q: np.ndarray, normal: np.ndarray) -> np.ndarray:
        """``J = n^T J_p`` (1 x n, returned flat)."""
        out: np.ndarray = unit(normal) @ self.translational_jacobian(q)
        return out

    # -- dynamics -----------------------------------------------------------
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia ``M(q)`` (symmetric)."""
        M = pin.crba(self.model, self.data, np.asarray(q, dtype=float))
        out: np.ndarray = np.triu(M) + np.triu(M, 1).T
        return out

    def bias(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """``h(q, qd)``: gravity, Coriolis and centrifugal torques."""
        out: np.ndarray = pin.nonLinearEffects(self.model, self.data, np.asarray(q, float), np.asarray(qd, float)).copy()
        return out

    def gravity(self, q: np.ndarray) -> np.ndarray:
        out: np.ndarray = pin.computeGeneralizedGravity(self.model, self.data, np.asarray(q, dtype=float)).copy()
        return out

    def tool_bias_acceleration(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """``Jdot_p qd``: classical acceleration of the tool point at ``qdd = 0``."""
        q, qd = np.asarray(q, float), np.asarray(qd, float)
        pin.forwardKinematics(self.model, self.data, q, qd, np.zeros(self.nq))
        pin.updateFramePlacements(self.model, self.data)
        acc = pin.getFrameClassicalAcceleration(self.model, self.data, self.tool_id, pin.LOCAL_WORLD_ALIGNED)
        out: np.ndarray = acc.linear.copy()
        return out

    def effective_mass(self, q: np.ndarray, normal: np.ndarray) -> float:
        """Apparent mass along ``n``: ``m = (J M^-1 J^T)^-1``."""
        J = self.contact_jacobian(q, normal)
        M = self.mass_matrix(q)
        return float(1.0 / (J @ np.linalg.solve(M, J)))

    def contact_terms(self, q: np.ndarray, normal: np.ndarray, qd: np.ndarray | None = None) -> ContactTerms:
        """Model terms at ``(q, qd)`` along ``normal``, computed in one pass.

        Hot path of the planner: one Pinocchio pass (CRBA, RNEA, Jacobians) and the symmetric
        ``M`` from CRBA's upper triangle by one masked select. (Pinocchio's sparse Cholesky
        solve would be ~4 us faster than ``np.linalg.solve`` but changes ``m`` in the last
        bits, which moves the near-flat secondary QP's plan by up to ~5e-6 relative.)
        """
        q = np.asarray(q, dtype=float)
        moving = qd is not None and bool(np.asarray(qd).any())
        qd = np.zeros(self.nq) if qd is None else np.asarray(qd, dtype=float)
        n = unit(normal)
        model, data = self.model, self.data
        pin.computeAllTerms(model, data, q, qd)
        pin.updateFramePlacements(model, data)
        J = n.dot(pin.getFrameJacobian(model, data, self.tool_id, pin.LOCAL_WORLD_ALIGNED)[:3])
        M = np.where(self._upper, data.M, data.M.T)  # CRBA fills the upper triangle
        h = data.nle.copy()
        position = data.oMf[self.tool_id].translation.copy()
        jdot_qd = float(n.dot(self.tool_bias_acceleration(q, qd))) if moving else 0.0
        jmj = float(J @ np.linalg.solve(M, J))  # J M^-1 J^T
        if jmj <= 1e-12 or float(J.dot(J)) < 1e-18:
            raise ModelError(
                f"the tool cannot move along n = {n.round(4).tolist()} at this configuration (singular contact Jacobian); "
                "choose another pose or normal"
            )
        return ContactTerms(q=q, qd=qd, normal=n, position=position, J=J, M=M, h=h, jdot_qd=jdot_qd,
                            effective_mass=1.0 / jmj)

    def forward_dynamics(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray,
                         tool_force: np.ndarray | None = None) -> np.ndarray:
        """``qdd`` from ABA, with an optional force (N, base frame) applied at the tool point."""
        q, qd, tau = (np.asarray(a, dtype=float) for a in (q, qd, tau))
        if tool_force is None or not np.any(tool_force):
            out: np.ndarray = pin.aba(self.model, self.data, q, qd, tau).copy()
            return out
        pin.framesForwardKinematics(self.model, self.data, q)
        frame = self.model.frames[self.tool_id]
        joint = frame.parentJoint
        oMj = self.data.oMi[joint]
        p_tool = self.data.oMf[self.tool_id].translation
        f_world = np.asarray(tool_force, dtype=float)
        # Force at the tool point, expressed in the joint frame about its origin.
        f_local = oMj.rotation.T @ f_world
        r_local = oMj.rotation.T @ (p_tool - oMj.translation)
        fext = [pin.Force.Zero() for _ in range(self.model.njoints)]
        fext[joint] = pin.Force(f_local, np.cross(r_local, f_local))
        out = pin.aba(self.model, self.data, q, qd, tau, fext).copy()
        return out

    def inverse_kinematics(self, position: np.ndarray, normal: np.ndarray = DEFAULT_NORMAL,
                           q_ref: np.ndarray | None = None, **options: Any) -> np.ndarray:
        """Joint angles that put the tool at ``position`` with its approach axis along ``normal``.

        See :func:`impact.robot.ik.solve_ik` for the method and options.
        """
        return solve_ik(self, position, normal, READY_POSE if q_ref is None else q_ref, **options)
