"""Impedance controllers with gravity compensation, for the simulated arm.

:class:`CartesianImpedance` is a Franka-style Cartesian impedance law:

    tau = h(q, qd) + J^T w + N^T tau_null
    w   = [K_p (p_ref - p) + D_p (v_ref - v) ;  K_o e_o - D_o omega]
    e_o = log3(R_ref R^T)          (orientation error, base frame)
    tau_null = K_n (q_null - q) - D_n qd,   N = I - J^T pinv(J^T)

with ``J`` the 6 x n frame Jacobian of the tool (base-frame aligned) and ``h``
gravity plus Coriolis (set ``coriolis=False`` for gravity only). It tracks a
tool position reference (in practice one moving along ``n``) while holding the
tool orientation and a null-space posture. The controller does not know about
the material: any contact force is a disturbance it resists with ``K_p``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from impact.robot.model import RobotModel


@dataclass(frozen=True)
class ImpedanceGains:
    """Stiffness and damping of the Cartesian impedance (high gains by default)."""

    translational_stiffness: float = 5000.0  # N/m
    translational_damping: float = 250.0  # N s/m (about critical for a 3 kg apparent mass)
    rotational_stiffness: float = 200.0  # N m/rad
    rotational_damping: float = 10.0  # N m s/rad
    nullspace_stiffness: float = 20.0  # N m/rad
    nullspace_damping: float = 4.0  # N m s/rad


class CartesianImpedance:
    """Cartesian impedance with gravity (and Coriolis) compensation and a null-space posture."""

    def __init__(self, robot: RobotModel, rotation_ref: np.ndarray, q_null: np.ndarray,
                 gains: ImpedanceGains = ImpedanceGains(), coriolis: bool = True) -> None:
        self.robot = robot
        self.rotation_ref = np.asarray(rotation_ref, dtype=float).reshape(3, 3)
        self.q_null = np.asarray(q_null, dtype=float).reshape(robot.nq)
        self.gains = gains
        self.coriolis = coriolis
        self._model = robot.model
        self._data = robot.model.createData()
        self._tool = robot.tool_id

    def torque(self, q: np.ndarray, qd: np.ndarray, p_ref: np.ndarray,
               v_ref: np.ndarray | None = None) -> np.ndarray:
        """Joint torque (N m) that pulls the tool toward ``p_ref`` (m) moving at ``v_ref`` (m/s)."""
        model, data, g = self._model, self._data, self.gains
        pin.computeJointJacobians(model, data, q)
        oMf = pin.updateFramePlacement(model, data, self._tool)
        J = pin.getFrameJacobian(model, data, self._tool, pin.LOCAL_WORLD_ALIGNED)
        twist = J @ qd
        v_ref = np.zeros(3) if v_ref is None else np.asarray(v_ref, dtype=float)
        force = g.translational_stiffness * (np.asarray(p_ref, dtype=float) - oMf.translation) \
            + g.translational_damping * (v_ref - twist[:3])
        e_o = pin.log3(self.rotation_ref @ oMf.rotation.T)
        moment = g.rotational_stiffness * e_o - g.rotational_damping * twist[3:]
        tau_task = J.T @ np.concatenate([force, moment])
        # Null-space posture, projected so that it produces no tool wrench (static projector).
        tau_posture = g.nullspace_stiffness * (self.q_null - q) - g.nullspace_damping * qd
        # pinv(J^T) = (J J^T)^-1 J for the full-rank 6 x n Jacobian (cheaper than an SVD)
        projector = np.eye(model.nv) - J.T @ np.linalg.solve(J @ J.T, J)
        if self.coriolis:
            comp = pin.nonLinearEffects(model, data, q, qd)
        else:
            comp = pin.computeGeneralizedGravity(model, data, q)
        tau: np.ndarray = comp + tau_task + projector @ tau_posture
        return tau


class GravityCompensation:
    """``tau = g(q)``: the arm floats; only external forces move it."""

    def __init__(self, robot: RobotModel) -> None:
        self._model = robot.model
        self._data = robot.model.createData()

    def torque(self, q: np.ndarray, qd: np.ndarray | None = None) -> np.ndarray:
        g: np.ndarray = pin.computeGeneralizedGravity(self._model, self._data, np.asarray(q, dtype=float)).copy()
        return g
