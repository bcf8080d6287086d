"""Connecting to the robot through pylibfranka, and reading its state into plain arrays.

Force sign: ``O_F_ext_hat_K`` is libfranka's estimate of the wrench the robot exerts on its environment,
in the base frame O (N, N m): pressing down on a table gives ``O_F_ext_hat_K[2] < 0``. The project's
logs keep that sign (``identify --force-sign on-material``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from impact.errors import RobotError


@dataclass(frozen=True)
class StateSample:
    """One robot state, SI units, arrays in joint order."""

    time: float  # s, the robot's own clock (RobotState.time)
    q: np.ndarray  # rad
    dq: np.ndarray  # rad/s
    tau_J: np.ndarray  # N m, measured link-side torques
    wrench: np.ndarray  # (6,) O_F_ext_hat_K: force (N) and torque (N m) the robot exerts on the environment
    robot_mode: str
    errors: tuple[str, ...]  # names of the active libfranka errors (current_errors)


@dataclass(frozen=True)
class EndEffector:
    """What the robot is configured to carry beyond its flange (RobotState ``m_ee``, ``m_load``, ``F_T_EE``).

    ``m_ee`` and ``F_T_EE``'s nominal part are the end effector set in Desk (the Franka Hand, or a custom one),
    ``m_load`` the load given with ``set_load``, ``F_T_EE = F_T_NE NE_T_EE`` with ``NE_T_EE`` from ``set_EE``;
    libfranka compensates the gravity of both masses, and a plan must carry both at that tool.
    """

    mass: float  # kg, m_ee
    load: float  # kg, m_load
    F_T_EE: np.ndarray  # (4, 4) flange -> end effector

    @property
    def total(self) -> float:
        """kg beyond the flange."""
        return self.mass + self.load


def end_effector(state: Any) -> EndEffector:
    """The configured end effector, from a pylibfranka RobotState (RobotError if a number is not finite)."""
    T = np.array(state.F_T_EE, dtype=float).reshape(4, 4).T  # column-major, libfranka's layout
    ee = EndEffector(float(state.m_ee), float(state.m_load), T)
    if not (math.isfinite(ee.mass) and math.isfinite(ee.load) and np.all(np.isfinite(T))):
        raise RobotError(f"the robot reports an end effector that is not a number (m_ee = {ee.mass}, m_load = "
                         f"{ee.load} kg, F_T_EE {T.round(4).tolist()}); check the end-effector settings in Desk")
    return ee


def _lib() -> Any:
    try:
        import pylibfranka  # optional: the robot extra (impact[robot]); loaded when a robot is used
    except ImportError:
        raise RobotError("pylibfranka is not installed; install the robot extra: pip install 'impact[robot]'") from None
    return pylibfranka


def active_errors(errors: Any) -> tuple[str, ...]:
    """The names of the flags set in a pylibfranka ``Errors`` object."""
    names = [n for n in dir(errors) if not n.startswith("_")]
    out = []
    for n in names:
        try:
            v = getattr(errors, n)
        except Exception:  # noqa: BLE001 - a method or property that needs arguments
            continue
        if isinstance(v, bool) and v:
            out.append(n)
    return tuple(out)


def sample(state: Any, t0: float = 0.0) -> StateSample:
    """Plain arrays from a pylibfranka RobotState; ``time`` relative to ``t0`` (s)."""
    return StateSample(
        time=float(state.time.to_sec()) - t0,
        q=np.array(state.q, dtype=float),
        dq=np.array(state.dq, dtype=float),
        tau_J=np.array(state.tau_J, dtype=float),
        wrench=np.array(state.O_F_ext_hat_K, dtype=float),
        robot_mode=str(getattr(state.robot_mode, "name", state.robot_mode)),
        errors=active_errors(state.current_errors),
    )


def describe_exception(exc: BaseException) -> str:
    """libfranka's exception as one line that says what to do."""
    text = str(exc).strip().replace("\n", " ")
    lib = _lib()
    if isinstance(exc, lib.NetworkException):
        return f"cannot reach the robot: {text}; check the host address, the cable and that FCI is enabled"
    if "ncompatible" in text or "version" in text.lower():
        return (f"the robot speaks another protocol than libfranka {getattr(lib, '__version__', '')} "
                f"({text}); an FR3 needs libfranka >= 0.18 (protocol 10); a Panda runs libfranka 0.9.x, "
                "which has no Python bindings")
    if isinstance(exc, lib.ControlException):
        return f"the robot stopped the motion: {text}"
    if isinstance(exc, (lib.CommandException, lib.InvalidOperationException, lib.RealtimeException,
                        lib.FrankaException)):
        return f"libfranka: {text}"
    return f"the control loop failed ({type(exc).__name__}: {text})"


class RobotLink:
    """An open connection: ``pylibfranka.Robot`` and what the loop needs of it."""

    def __init__(self, host: str) -> None:
        lib = _lib()
        self.host = host
        try:
            self.robot = lib.Robot(host, lib.RealtimeConfig.kIgnore)
        except Exception as exc:  # noqa: BLE001 - every libfranka failure becomes one RobotError
            raise RobotError(describe_exception(exc)) from None
        self.lib = lib

    def _read_once(self) -> Any:
        """One pylibfranka RobotState outside a motion (nothing moves); RobotError on any libfranka failure."""
        try:
            return self.robot.read_once()
        except Exception as exc:  # noqa: BLE001
            raise RobotError(describe_exception(exc)) from None

    def read(self) -> StateSample:
        """One state outside a motion (nothing moves)."""
        return sample(self._read_once())

    def read_with_end_effector(self) -> tuple[StateSample, EndEffector]:
        """:meth:`read` and :meth:`end_effector` from one state (one read of the robot, nothing moves)."""
        state = self._read_once()
        return sample(state), end_effector(state)

    def set_collision_thresholds(self, torque: float, force: float) -> None:
        """The robot's own reflex thresholds (N m per joint, N / N m Cartesian), lower = upper."""
        t = [float(torque)] * 7
        f = [float(force)] * 6
        try:
            self.robot.set_collision_behavior(t, t, f, f)
        except Exception as exc:  # noqa: BLE001
            raise RobotError(describe_exception(exc)) from None

    def stop(self) -> None:
        """Ask the robot to stop any motion; never raises (used on the way out)."""
        try:
            self.robot.stop()
        except Exception:  # noqa: BLE001 - the robot may already be stopped or gone
            pass
