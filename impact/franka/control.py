"""Cartesian impedance law in torque control, on the project's robot model (operational space).

The robot compensates gravity itself (libfranka's torque interface), so the command is
``tau = J^T Lambda (a_d + Kd (v_d - v) + Kp (x_d - x)) + C(q, qd) qd + J_p^T f_ff + N (-D_n qd)``
with ``Lambda = (J M^-1 J^T)^-1`` (6 x 6, translation and rotation of the tool frame), the Coriolis and
centrifugal torques ``C qd = h - g``, a force feedforward ``f_ff`` (N, base frame: the force the robot is
to exert on its environment) and joint damping in the null space ``N = I - J^T Jbar^T``. The command is
then limited to a torque rate (N m per cycle) and to the joint torque limits.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from impact.robot.model import RobotModel


@dataclass(frozen=True)
class ImpedanceGains:
    omega: float = 30.0  # rad/s, natural frequency of the translational error dynamics
    zeta: float = 1.0  # damping ratio
    omega_rot: float = 20.0  # rad/s, orientation
    null_damping: float = 1.0  # N m s/rad
    tau_rate_fraction: float = 0.8  # of the limits' torque rate


@dataclass(frozen=True)
class ToolState:
    position: np.ndarray  # m
    rotation: np.ndarray  # 3 x 3
    velocity: np.ndarray  # m/s
    angular_velocity: np.ndarray  # rad/s


class CartesianImpedance:
    def __init__(self, robot: RobotModel, gains: ImpedanceGains = ImpedanceGains(), dt: float = 1e-3) -> None:
        self.robot = robot
        self.gains = gains
        self.kp = gains.omega ** 2
        self.kd = 2 * gains.zeta * gains.omega
        self.kr = gains.omega_rot ** 2
        self.dr = 2 * gains.zeta * gains.omega_rot
        self.max_step = gains.tau_rate_fraction * robot.limits.tau_rate_max * dt  # N m per cycle
        self.tau_max = np.asarray(robot.limits.tau_max, float) * 0.95
        self._last: np.ndarray | None = None
        self._J = np.zeros((6, robot.nq))

    def tool_state(self, q: np.ndarray, dq: np.ndarray) -> ToolState:
        """Tool pose and twist (base frame) at the measured state; also updates the model's terms."""
        model, data = self.robot.model, self.robot.data
        pin.computeAllTerms(model, data, q, dq)
        pin.updateFramePlacements(model, data)
        pose = data.oMf[self.robot.tool_id]
        self._J = pin.getFrameJacobian(model, data, self.robot.tool_id, pin.LOCAL_WORLD_ALIGNED)
        twist = self._J @ dq
        return ToolState(pose.translation.copy(), pose.rotation.copy(), twist[:3], twist[3:])

    def torque(self, q: np.ndarray, dq: np.ndarray, tool: ToolState, x_d: np.ndarray, v_d: np.ndarray,
               a_d: np.ndarray, R_d: np.ndarray, f_ff: np.ndarray | None = None) -> np.ndarray:
        """The command for this cycle (call :meth:`tool_state` first, with the same ``q, dq``)."""
        model, data = self.robot.model, self.robot.data
        M = np.triu(data.M) + np.triu(data.M, 1).T
        J = self._J
        Minv_JT = np.linalg.solve(M, J.T)
        Lam = np.linalg.inv(J @ Minv_JT + 1e-6 * np.eye(6))
        e_p = x_d - tool.position
        e_r = pin.log3(R_d @ tool.rotation.T)
        acc = np.concatenate([a_d + self.kd * (v_d - tool.velocity) + self.kp * e_p,
                              -self.dr * tool.angular_velocity + self.kr * e_r])
        g = pin.computeGeneralizedGravity(model, data, q)
        coriolis = data.nle - g
        tau = J.T @ (Lam @ acc) + coriolis
        if f_ff is not None:
            tau = tau + J[:3].T @ f_ff
        Jbar = Minv_JT @ Lam
        null = np.eye(self.robot.nq) - J.T @ Jbar.T
        tau = tau + null @ (-self.gains.null_damping * dq)
        tau = self.limit(tau)
        self.commanded_acceleration = np.linalg.solve(M, tau - coriolis)  # rad/s^2, what the command asks of the arm
        return tau

    def limit(self, tau: np.ndarray) -> np.ndarray:
        if self._last is not None:
            tau = self._last + np.clip(tau - self._last, -self.max_step, self.max_step)
        tau = np.clip(tau, -self.tau_max, self.tau_max)
        self._last = tau.copy()
        return tau

    def ramp_down(self) -> np.ndarray:
        """A command closer to zero by one torque-rate step (used before the motion ends)."""
        last = np.zeros(self.robot.nq) if self._last is None else self._last
        return self.limit(last - np.clip(last, -self.max_step, self.max_step))
