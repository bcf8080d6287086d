"""Cartesian impedance law in torque control, on the project's robot model (operational space).

The robot compensates gravity itself (libfranka's torque interface), so the command is
``tau = J^T Lambda (a_d + Kd (v_d - v) + Kp (x_d - x)) + C(q, qd) qd + J_p^T f_ff + N (-D_n qd)``
with ``Lambda = (J M^-1 J^T)^-1`` (6 x 6, translation and rotation of the tool frame), the Coriolis and
centrifugal torques ``C qd = h - g``, a force feedforward ``f_ff`` (N, base frame: the force the robot is
to exert on its environment) and joint damping in the null space ``N = I - J^T Jbar^T`` (and, when given, a posture stiffness toward ``q_null`` there). The command is
then limited to a torque rate (N m per cycle), to the joint torque limits, and so that the commanded joint
acceleration ``M^-1 (tau - C qd - J_p^T f)`` (what the command makes the arm do given the measured contact
force ``f`` the robot exerts on the environment) stays within a fraction of its limit.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.optimize import linprog

from impact.robot.model import RobotModel


@dataclass(frozen=True)
class ImpedanceGains:
    omega: float = 30.0  # rad/s, natural frequency of the translational error dynamics
    zeta: float = 1.0  # damping ratio
    omega_rot: float = 20.0  # rad/s, orientation
    null_damping: float = 1.0  # N m s/rad
    null_stiffness: float = 20.0  # N m/rad toward a posture target in the null space (when one is given)
    tau_rate_fraction: float = 0.8  # of the limits' torque rate
    accel_fraction: float = 0.95  # of the joint acceleration limits, for the commanded acceleration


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
        self.qdd_bound = np.asarray(robot.limits.qdd_max, float) * gains.accel_fraction
        self.commanded_acceleration = np.zeros(robot.nq)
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
               a_d: np.ndarray, R_d: np.ndarray, f_ff: np.ndarray | None = None,
               q_null: np.ndarray | None = None, free_axis: np.ndarray | None = None,
               force_on_env: np.ndarray | None = None) -> np.ndarray:
        """The command for this cycle (call :meth:`tool_state` first, with the same ``q, dq``)."""
        model, data = self.robot.model, self.robot.data
        M = np.triu(data.M) + np.triu(data.M, 1).T
        J = self._J
        Minv_JT = np.linalg.solve(M, J.T)
        Lam = np.linalg.inv(J @ Minv_JT + 1e-6 * np.eye(6))
        e_p = x_d - tool.position
        e_v = v_d - tool.velocity
        if free_axis is not None:  # along this axis only the feedforward a_d acts (e.g. braking at a set rate)
            e_p = e_p - free_axis * float(free_axis @ e_p)
            e_v = e_v - free_axis * float(free_axis @ e_v)
        e_r = pin.log3(R_d @ tool.rotation.T)
        acc = np.concatenate([a_d + self.kd * e_v + self.kp * e_p,
                              -self.dr * tool.angular_velocity + self.kr * e_r])
        g = pin.computeGeneralizedGravity(model, data, q)
        coriolis = data.nle - g
        tau = J.T @ (Lam @ acc) + coriolis
        if f_ff is not None:
            tau = tau + J[:3].T @ f_ff
        Jbar = Minv_JT @ Lam
        null = np.eye(self.robot.nq) - J.T @ Jbar.T
        posture = -self.gains.null_damping * dq
        if q_null is not None:
            posture = posture + self.gains.null_stiffness * (q_null - q)
        tau = tau + null @ posture
        bias = coriolis if force_on_env is None else coriolis + J[:3].T @ force_on_env
        return self.limit(tau, M, bias)

    def joint_acceleration(self, q: np.ndarray, dq: np.ndarray, qdd: np.ndarray,
                           force_on_env: np.ndarray | None = None) -> np.ndarray:
        """``tau = M qdd + C qd + J_p^T f``: a joint acceleration commanded directly (after :meth:`tool_state`),
        the measured contact force ``f`` (the robot's on the environment, N, base frame) compensated."""
        data = self.robot.data
        M = np.triu(data.M) + np.triu(data.M, 1).T
        bias = data.nle - pin.computeGeneralizedGravity(self.robot.model, data, q)
        if force_on_env is not None:
            bias = bias + self._J[:3].T @ force_on_env
        return self.limit(M @ qdd + bias, M, bias)

    def limit(self, tau: np.ndarray, M: np.ndarray | None = None, bias: np.ndarray | None = None) -> np.ndarray:
        """The torque to send for a requested ``tau``.

        With ``M`` and the bias ``C qd + J_p^T f`` (f: the measured force the robot exerts on the environment)
        the request's joint acceleration ``qdd* = M^-1 (tau - bias)`` is the commanded acceleration (what the
        law asks of the arm, as in :mod:`impact.sim.closed_loop`); beyond ``accel_fraction`` of its limit it is
        scaled down (the request keeps its direction). Then the torque is clipped to its limits and moved at
        most one torque-rate step from the last command.
        """
        if M is not None and bias is not None:
            qdd = np.linalg.solve(M, tau - bias)
            ratio = float(np.max(np.abs(qdd) / self.qdd_bound))
            if ratio > 1.0:
                qdd = qdd / ratio
                tau = M @ qdd + bias
            self.commanded_acceleration = qdd
        tau = np.clip(tau, -self.tau_max, self.tau_max)
        last = self._last
        if last is not None:
            tau = last + np.clip(tau - last, -self.max_step, self.max_step)
        self._last = tau.copy()
        return tau

    def ramp_down(self) -> np.ndarray:
        """A command closer to zero by one torque-rate step (used before the motion ends)."""
        last = np.zeros(self.robot.nq) if self._last is None else self._last
        return self.limit(last - np.clip(last, -self.max_step, self.max_step))


class JointImpedance:
    """Joint-space PD on a moving target (gravity compensated by the robot): ``tau = Kp (q_d - q) + Kd (dq_d - dq)
    + C qd``, rate- and torque-limited like :class:`CartesianImpedance` (whose limiter it shares)."""

    KP = np.array([600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0])  # N m/rad
    KD = np.array([50.0, 50.0, 50.0, 50.0, 30.0, 25.0, 15.0])  # N m s/rad

    def __init__(self, cartesian: CartesianImpedance) -> None:
        self.cartesian = cartesian

    def torque(self, q: np.ndarray, dq: np.ndarray, q_d: np.ndarray, dq_d: np.ndarray) -> np.ndarray:
        robot = self.cartesian.robot
        coriolis = robot.bias(q, dq) - robot.gravity(q)
        tau = self.KP * (q_d - q) + self.KD * (dq_d - dq) + coriolis
        return self.cartesian.limit(tau, robot.mass_matrix(q), coriolis)


def braking_direction(robot: RobotModel, q: np.ndarray, normal: np.ndarray, fraction: float = 0.8
                      ) -> tuple[float, np.ndarray]:
    """The largest deceleration of the tool point along ``-normal`` (m/s^2) with the joint accelerations and
    the inertial torques ``M qdd`` within ``fraction`` of their limits, and the joint accelerations that give
    it (rad/s^2): the LP ``max a: n^T J_p qdd = -a, |qdd| <= f qdd_max, |M qdd| <= f tau_max`` at ``q``, the
    contact direction alone, as the planner maps the limits (lateral motion and orientation are free for the
    few tens of ms of braking). Solved once, before moving."""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    Jn = n @ robot.translational_jacobian(q)
    M = robot.mass_matrix(q)
    lim = fraction * np.asarray(robot.limits.qdd_max, float)
    tmax = fraction * np.asarray(robot.limits.tau_max, float)
    c = np.r_[-1.0, np.zeros(robot.nq)]
    A_eq = np.r_[1.0, Jn].reshape(1, -1)  # n^T J_p qdd + a = 0
    A_ub = np.r_[np.c_[np.zeros((robot.nq, 1)), M], np.c_[np.zeros((robot.nq, 1)), -M]]
    b_ub = np.r_[tmax, tmax]
    res = linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=np.zeros(1),
                  bounds=[(0.0, None)] + [(-v, v) for v in lim], method="highs")
    if res.status != 0 or res.x[0] <= 0:
        return 0.0, np.zeros(robot.nq)
    return float(res.x[0]), np.asarray(res.x[1:], float)


def braking_acceleration(robot: RobotModel, q: np.ndarray, normal: np.ndarray, fraction: float = 0.8) -> float:
    """Largest acceleration along ``normal`` (m/s^2) that the impedance law may command at ``q`` with every
    joint's acceleration ``Jbar n a`` (the law's dynamically consistent mapping) and torque ``J^T Lambda n a``
    within ``fraction`` of its limit."""
    M = robot.mass_matrix(q)
    J = robot.tool_jacobian(q)
    Minv_JT = np.linalg.solve(M, J.T)
    Lam = np.linalg.inv(J @ Minv_JT + 1e-6 * np.eye(6))
    u = np.concatenate([normal, np.zeros(3)])
    qdd = Minv_JT @ (Lam @ u)  # per unit acceleration along n
    tau = J.T @ (Lam @ u)
    with np.errstate(divide="ignore"):
        a_q = np.min(np.asarray(robot.limits.qdd_max) / np.abs(qdd))
        a_t = np.min(np.asarray(robot.limits.tau_max) / np.abs(tau))
    return float(fraction * min(a_q, a_t))
