"""The simulated robot: a Pinocchio arm pressing on a Kelvin-Voigt block.

:class:`Plant` is controller-agnostic. It holds the state ``(t, q, qd)`` and
advances it by one control period ``dt`` (default 1 ms) under a commanded
joint torque, held constant over the period (zero-order hold). Each step:

1. the command is clipped to ``+-tau_max`` of the robot's limits (a
   saturation counter per joint counts the clipped steps);
2. the contact is evaluated at the current state: tool position ``p`` and
   velocity ``v`` give ``z``, ``zd`` and the force ``-f n`` on the tool;
3. forward dynamics (ABA) with that force at the tool point:
   ``M qdd + h = tau - J_p^T f n`` (spec: ``M qdd + h = tau - J^T f``);
4. semi-implicit (symplectic) Euler: ``qd += dt qdd``, then ``q += dt qd``.

``substeps > 1`` repeats 2-4 with ``dt / substeps`` inside one period (the
torque is still held), for stiff materials or accurate energy checks.

``gravity_compensation=True`` makes the plant behave like Franka's torque
interface: the commanded torque excludes gravity, and the plant adds ``g(q)``
itself at every substep (then clips the sum). By default the command is the
whole joint torque.

Usage with any controller::

    plant = Plant(robot, block, q0)
    for _ in range(1000):
        tau = my_controller(plant.t, plant.q, plant.qd)
        result = plant.step(tau)   # result.contact.f, result.qdd, ...
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from impact.errors import InputError
from impact.robot.model import RobotModel
from impact.sim.contact import ContactState, KelvinVoigtBlock


@dataclass(frozen=True)
class ToolState:
    """Pose and velocity of the tool frame, base frame."""

    position: np.ndarray  # (3,) m
    rotation: np.ndarray  # (3, 3) tool frame axes in the base frame
    velocity: np.ndarray  # (3,) linear velocity of the tool point, m/s
    angular_velocity: np.ndarray  # (3,) rad/s


@dataclass(frozen=True)
class StepResult:
    """What happened during one control period, starting at time ``t``.

    ``q``, ``qd``, ``contact`` and ``tool`` are the state at the *start* of the
    period (where the force and ``qdd`` were evaluated), so that a sample
    ``(t, q, qd, f)`` is consistent; the plant then holds the state at ``t + dt``.
    With substeps, ``qdd``, ``contact``, ``tau_applied`` and ``saturated`` are
    those of the first substep (the saturation counter counts that one too).
    """

    t: float  # s, start of the period
    q: np.ndarray  # (n,) rad
    qd: np.ndarray  # (n,) rad/s
    qdd: np.ndarray  # (n,) rad/s^2
    tau_cmd: np.ndarray  # (n,) commanded torque, N m
    tau_applied: np.ndarray  # (n,) after clipping to +-tau_max (with g(q) if the plant adds it), N m
    saturated: np.ndarray  # (n,) bool: joint torque was clipped
    contact: ContactState  # ground truth z, zd, f and force on the tool
    tool: ToolState


class Plant:
    """The arm of a :class:`RobotModel` with an optional Kelvin-Voigt block."""

    def __init__(
        self,
        robot: RobotModel,
        block: KelvinVoigtBlock | None,
        q0: np.ndarray,
        qd0: np.ndarray | None = None,
        dt: float = 1e-3,
        t0: float = 0.0,
        substeps: int = 1,
        gravity_compensation: bool = False,
    ) -> None:
        if not np.isfinite(dt) or dt <= 0.0:
            raise InputError(f"time step dt = {dt} s must be positive")
        if substeps < 1:
            raise InputError(f"substeps = {substeps} must be at least 1")
        self.robot = robot
        self.block = block
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.gravity_compensation = bool(gravity_compensation)
        self._model = robot.model
        self._data = robot.model.createData()  # our own, the controller may use robot.data
        self._tool = robot.tool_id
        self._joint = robot.model.frames[robot.tool_id].parentJoint
        self._fext = pin.StdVec_Force()
        for _ in range(self._model.njoints):
            self._fext.append(pin.Force.Zero())
        self.tau_max = np.asarray(robot.limits.tau_max, dtype=float)
        self.saturation_count = np.zeros(robot.nq, dtype=np.int64)
        self.steps = 0
        self.reset(q0, qd0, t0)

    # -- state --------------------------------------------------------------
    def reset(self, q: np.ndarray, qd: np.ndarray | None = None, t: float = 0.0) -> None:
        """Set the state; the saturation counters restart from zero."""
        q = np.asarray(q, dtype=float).reshape(-1).copy()
        if q.shape != (self.robot.nq,):
            raise InputError(f"a configuration has {self.robot.nq} joint angles, got {q.size}")
        qd = np.zeros(self.robot.nq) if qd is None else np.asarray(qd, dtype=float).reshape(-1).copy()
        if qd.shape != q.shape:
            raise InputError(f"a joint velocity has {self.robot.nq} entries, got {qd.size}")
        self._q, self._qd, self._t, self._t_reset = q, qd, float(t), float(t)
        self.saturation_count[:] = 0
        self.steps = 0

    @property
    def t(self) -> float:
        """Simulated time, s."""
        return self._t

    @property
    def q(self) -> np.ndarray:
        """Joint angles, rad (a copy)."""
        q: np.ndarray = self._q.copy()
        return q

    @property
    def qd(self) -> np.ndarray:
        """Joint velocities, rad/s (a copy)."""
        qd: np.ndarray = self._qd.copy()
        return qd

    def tool_state(self, q: np.ndarray | None = None, qd: np.ndarray | None = None) -> ToolState:
        """Tool pose and velocity at ``(q, qd)`` (default: the current state)."""
        q = self._q if q is None else np.asarray(q, dtype=float)
        qd = self._qd if qd is None else np.asarray(qd, dtype=float)
        model, data = self._model, self._data
        pin.forwardKinematics(model, data, q, qd)
        oMf = pin.updateFramePlacement(model, data, self._tool)
        vel = pin.getFrameVelocity(model, data, self._tool, pin.LOCAL_WORLD_ALIGNED)
        return ToolState(oMf.translation.copy(), oMf.rotation.copy(), vel.linear.copy(), vel.angular.copy())

    def contact(self, q: np.ndarray | None = None, qd: np.ndarray | None = None) -> ContactState:
        """Ground-truth contact at ``(q, qd)`` (default: the current state)."""
        tool = self.tool_state(q, qd)
        return self._contact_at(tool)

    def _contact_at(self, tool: ToolState) -> ContactState:
        if self.block is None:
            return ContactState(z=-np.inf, zd=0.0, f=0.0, force=np.zeros(3))
        return self.block.evaluate(tool.position, tool.velocity)

    def kinetic_energy(self, q: np.ndarray | None = None, qd: np.ndarray | None = None) -> float:
        """``qd^T M(q) qd / 2``, J."""
        q = self._q if q is None else np.asarray(q, dtype=float)
        qd = self._qd if qd is None else np.asarray(qd, dtype=float)
        return float(pin.computeKineticEnergy(self._model, self._data, q, qd))

    # -- dynamics -----------------------------------------------------------
    def clip_torque(self, tau_cmd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``tau_cmd`` clipped to ``+-tau_max`` and the mask of clipped joints."""
        tau_cmd = np.asarray(tau_cmd, dtype=float).reshape(-1)
        if tau_cmd.shape != (self.robot.nq,):
            raise InputError(f"a torque command has {self.robot.nq} entries, got {tau_cmd.size}")
        if not np.all(np.isfinite(tau_cmd)):
            raise InputError(f"torque command {tau_cmd.tolist()} is not finite")
        applied = np.clip(tau_cmd, -self.tau_max, self.tau_max)
        return applied, applied != tau_cmd

    def acceleration(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, ToolState, ContactState]:
        """``qdd`` from ABA with the contact force at the tool (same as RobotModel.forward_dynamics)."""
        model, data = self._model, self._data
        pin.forwardKinematics(model, data, q, qd)
        oMf = pin.updateFramePlacement(model, data, self._tool)
        vel = pin.getFrameVelocity(model, data, self._tool, pin.LOCAL_WORLD_ALIGNED)
        tool = ToolState(oMf.translation.copy(), oMf.rotation.copy(), vel.linear.copy(), vel.angular.copy())
        contact = self._contact_at(tool)
        if contact.f > 0.0:
            oMj = data.oMi[self._joint]
            f_local = oMj.rotation.T @ contact.force
            r_local = oMj.rotation.T @ (tool.position - oMj.translation)
            moment = np.array([r_local[1] * f_local[2] - r_local[2] * f_local[1],
                               r_local[2] * f_local[0] - r_local[0] * f_local[2],
                               r_local[0] * f_local[1] - r_local[1] * f_local[0]])  # r x f
            self._fext[self._joint] = pin.Force(f_local, moment)
        else:
            self._fext[self._joint] = pin.Force.Zero()
        qdd = pin.aba(model, data, q, qd, tau, self._fext).copy()
        return qdd, tool, contact

    def step(self, tau_cmd: np.ndarray) -> StepResult:
        """Advance one period ``dt`` under ``tau_cmd`` (N m, held constant)."""
        tau, saturated = self.clip_torque(tau_cmd)
        h = self.dt / self.substeps
        t0, q0, qd0 = self._t, self._q.copy(), self._qd.copy()
        q, qd = self._q, self._qd
        first: tuple[np.ndarray, ToolState, ContactState] | None = None
        first_tau, first_sat = tau, saturated
        for _ in range(self.substeps):
            if self.gravity_compensation:
                g = pin.computeGeneralizedGravity(self._model, self._data, q)
                tau, saturated = self.clip_torque(np.asarray(tau_cmd, dtype=float) + g)
            qdd, tool, contact = self.acceleration(q, qd, tau)
            if first is None:
                first, first_tau, first_sat = (qdd, tool, contact), tau, saturated
            qd = qd + h * qdd  # velocity first ...
            q = q + h * qd  # ... then position with the new velocity (symplectic Euler)
        self._q, self._qd = q, qd
        self.saturation_count += first_sat
        self.steps += 1
        self._t = self._t_reset + self.steps * self.dt  # no drift from repeated sums
        assert first is not None  # substeps >= 1: the loop ran
        qdd, tool, contact = first
        return StepResult(t=t0, q=q0, qd=qd0, qdd=qdd, tau_cmd=np.asarray(tau_cmd, dtype=float).copy(),
                          tau_applied=first_tau, saturated=first_sat, contact=contact, tool=tool)
