"""The 1 kHz torque loop: read the state, check the limits, compute, send; stop cleanly on anything abnormal.

A task gives the reference of every cycle from the robot's own time and the measured tool state; the loop
ends when the task says so, when a software limit is exceeded, when the robot reports an error or a
reflex, or when libfranka raises. In every case the last command asks the motion to finish, the robot is
told to stop, and every cycle read so far is in the recorder.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np
from scipy.spatial.transform import Rotation

from impact.franka.connection import RobotLink, StateSample, describe_exception, sample
from impact.franka.control import CartesianImpedance, JointImpedance, ToolState
from impact.franka.recorder import Recorder
from impact.franka.safety import SafetyMonitor
from impact.pools import SignalInterrupt, stop_on_signals

OnCycle = Callable[[StateSample, ToolState, np.ndarray, CartesianImpedance], None]  # called after each command


@dataclass
class Reference:
    x_d: np.ndarray  # m
    v_d: np.ndarray  # m/s
    a_d: np.ndarray  # m/s^2
    f_ff: np.ndarray | None = None  # N, force the robot is to exert on the environment
    q_null: np.ndarray | None = None  # rad, posture target in the null space
    q_joint: tuple[np.ndarray, np.ndarray] | None = None  # (q_d, dq_d): a joint-space move instead
    free_axis: np.ndarray | None = None  # unit axis along which only a_d acts (no position/velocity feedback)
    qdd: np.ndarray | None = None  # rad/s^2: a joint acceleration commanded directly (braking)


class Task(Protocol):
    R_d: np.ndarray

    def reference(self, t: float, tool: ToolState, force: np.ndarray, q: np.ndarray) -> Reference | None:
        """The reference at robot time ``t`` (s); None when the task is complete."""


@dataclass
class RunOutcome:
    completed: bool
    reason: str  # why it ended
    duration: float  # s of robot time
    cycles: int
    largest: dict[str, float] = field(default_factory=dict)  # largest speed, force, penetration seen by the safety monitor


def run(link: RobotLink, controller: CartesianImpedance, task: Task, monitor: SafetyMonitor,
        recorder: Recorder, on_cycle: OnCycle | None = None) -> RunOutcome:
    """Run ``task`` in torque control until it completes or anything stops it (see the module doc)."""
    lib = link.lib
    reason, completed, t, cycles = "", False, 0.0, 0
    ctrl = None
    joint = JointImpedance(controller)
    with stop_on_signals():  # SIGTERM ends the motion like Ctrl-C: the robot stopped, every cycle logged
        try:
            ctrl = link.robot.start_torque_control()
            state, _ = ctrl.readOnce()
            t0 = float(state.time.to_sec())
            while True:
                s = sample(state, t0)
                t = s.time
                tool = controller.tool_state(s.q, s.dq)
                quat = Rotation.from_matrix(tool.rotation).as_quat()
                if s.errors:
                    recorder.add(t, s.q, s.dq, s.tau_J, s.wrench, tool.position, quat, np.zeros(7))
                    reason = f"the robot reports {', '.join(s.errors)}"
                    break
                why = monitor.check(t, tool.position, tool.velocity, s.wrench[:3])
                if why is not None:
                    recorder.add(t, s.q, s.dq, s.tau_J, s.wrench, tool.position, quat, np.zeros(7))
                    reason = f"software limit: {why}"
                    break
                ref = task.reference(t, tool, s.wrench[:3], s.q)
                if ref is None:
                    recorder.add(t, s.q, s.dq, s.tau_J, s.wrench, tool.position, quat, np.zeros(7))
                    completed, reason = True, "completed"
                    break
                if ref.qdd is not None:
                    tau = controller.joint_acceleration(s.q, s.dq, ref.qdd, s.wrench[:3])
                elif ref.q_joint is not None:
                    tau = joint.torque(s.q, s.dq, *ref.q_joint)
                else:
                    tau = controller.torque(s.q, s.dq, tool, ref.x_d, ref.v_d, ref.a_d, task.R_d, ref.f_ff, ref.q_null,
                                             ref.free_axis, s.wrench[:3])
                recorder.add(t, s.q, s.dq, s.tau_J, s.wrench, tool.position, quat, tau)
                if on_cycle is not None:
                    on_cycle(s, tool, tau, controller)
                ctrl.writeOnce(lib.Torques(tau.tolist()))
                cycles += 1
                state, _ = ctrl.readOnce()
        except KeyboardInterrupt as stop:  # Ctrl-C, or SIGTERM/SIGHUP (a process manager): stopped, log kept
            reason = f"stopped by {stop.signal_name}" if isinstance(stop, SignalInterrupt) else "interrupted (Ctrl-C)"
        except Exception as exc:  # noqa: BLE001 - libfranka's exceptions and anything else end the motion
            reason = describe_exception(exc)
        finally:
            _finish(ctrl, lib, controller)
            link.stop()
    return RunOutcome(completed, reason, t, cycles, dict(monitor.largest))


def _finish(ctrl: Any, lib: Any, controller: CartesianImpedance) -> None:  # pylibfranka's control and module
    """Ask the motion to finish with the last command, ramped one torque-rate step toward zero."""
    if ctrl is None:
        return
    try:
        last = controller.ramp_down()
        cmd = lib.Torques(last.tolist())
        cmd.motion_finished = True
        ctrl.writeOnce(cmd)
    except Exception:  # noqa: BLE001 - the motion may already have been aborted by the robot
        pass
