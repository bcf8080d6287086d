"""Named robots: one choice (``--robot panda|fr3``) that fixes the model file, the tool and the limits.

``panda``: the Franka Emika Panda of ``example-robot-data`` with its hand's TCP (the default everywhere).
``fr3``: the Franka Research 3 of the project's own ``impact/data/fr3.urdf``, written from the published
FR3 v2 figures (``shared/models/franka_fr3_v2/fr3v2_bodies.xml``), with the flange ``fr3_link8``
(0.107 m along link7's z) and the tool frame ``fr3_ee`` placed by ``F_T_EE`` (flange to end effector,
libfranka's name; default the Franka Hand's TCP). Its link masses and its flange pose at two
configurations are checked against the figures below every time it is loaded.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from impact.errors import InputError, ModelError
from impact.robot.limit_bounds import within_robot_limits
from impact.robot.limits import FR3_LIMITS, PANDA_LIMITS, JointLimits, load_limits, preset_limits
from impact.robot.model import DEFAULT_TOOL_FRAME, Payload, RobotModel

ROBOTS = ("panda", "fr3")
FR3_JOINTS = tuple(f"fr3_joint{i}" for i in range(1, 8))
FR3_FLANGE_FRAME = "fr3_link8"
FR3_TOOL_FRAME = "fr3_ee"
# Published FR3 v2 figures (fr3v2_bodies.xml): masses of link1..link7, kg; joint armature, kg m^2.
FR3_LINK_MASSES = (2.4377, 2.2375, 2.18579, 2.17587, 2.17482, 1.56762, 0.682876)
FR3_ARMATURE = (0.195,) * 7
# Flange pose (position m, rotation) at two configurations, from the chain's published offsets:
# q = 0 puts the flange at (0.088, 0, 0.333 + 0.316 + 0.384 - 0.107) facing down.
FR3_FLANGE_CHECKS = (
    (np.zeros(7), (0.088, 0.0, 0.926), ((1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, -1.0))),
    # elbow bent (joint 4 at -pi/2, joint 6 at pi/2, parallel axes: the flange still faces down): the forearm's
    # 0.384 m turns forward and its -0.0825 m offset upward: x = 0.0825 + 0.384 + 0.088, z = 0.649 + 0.0825 - 0.107
    (np.array([0.0, 0.0, 0.0, -math.pi / 2, 0.0, math.pi / 2, 0.0]), (0.5545, 0.0, 0.6245),
     ((1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, -1.0))),
)
# The Franka Hand's F_T_EE (libfranka's default with the hand): 0.1034 m along the flange's z, -45 deg about z.
_c = math.cos(-math.pi / 4)
_s = math.sin(-math.pi / 4)
FRANKA_HAND_F_T_EE = np.array([[_c, -_s, 0.0, 0.0], [_s, _c, 0.0, 0.0], [0.0, 0.0, 1.0, 0.1034], [0.0, 0.0, 0.0, 1.0]])
FRANKA_HAND_F_T_EE.setflags(write=False)


def fr3_urdf_path() -> Path:
    """The FR3 model file shipped with the package."""
    path = Path(str(resources.files("impact") / "data" / "fr3.urdf"))
    if not path.is_file():
        raise ModelError(f"the package's FR3 model {path} is missing; reinstall impact")
    return path


def parse_f_t_ee(text: str | None) -> np.ndarray | None:
    """``F_T_EE`` from text: 'x,y,z' (m), 'x,y,z,roll,pitch,yaw' (m, rad; fixed X-Y-Z axes) or
    16 numbers of a 4 x 4 matrix in column-major order (libfranka's layout). None stays None."""
    if text is None:
        return None
    try:
        v = [float(s) for s in text.replace(" ", "").split(",") if s]
    except ValueError:
        raise InputError(f"--f-t-ee: {text!r} is not a comma-separated list of numbers") from None
    if not all(math.isfinite(x) for x in v):
        raise InputError(f"--f-t-ee: {text!r} holds a value that is not finite")
    T = np.eye(4)
    if len(v) == 3:
        T[:3, 3] = v
    elif len(v) == 6:
        T[:3, :3] = pin.rpy.rpyToMatrix(*v[3:])  # Rz(yaw) Ry(pitch) Rx(roll): extrinsic x, y, z
        T[:3, 3] = v[:3]
    elif len(v) == 16:
        T = np.array(v).reshape(4, 4).T
    else:
        raise InputError(f"--f-t-ee: give 3 (x,y,z m), 6 (x,y,z m, roll,pitch,yaw rad) or 16 numbers "
                         f"(4 x 4, column-major), got {len(v)}")
    return T


@dataclass(frozen=True)
class RobotChoice:
    """Everything RobotModel needs for one named robot (picklable: a campaign's workers rebuild it)."""

    robot: str
    urdf: Path | None
    tool_frame: str
    limits: JointLimits
    tool_transform: np.ndarray | None
    tool_name: str | None
    armature: tuple[float, ...] | None
    payload_mass: float

    def kwargs(self) -> dict[str, Any]:
        """RobotModel keyword arguments."""
        return {"urdf": self.urdf, "tool_frame": self.tool_frame, "limits": self.limits,
                "payload": Payload(self.payload_mass) if self.payload_mass > 0 else None,
                "tool_transform": self.tool_transform, "tool_name": self.tool_name, "armature": self.armature}


def is_limits_file(limits: str) -> bool:
    """The one rule of ``--limits`` and a grid spec's ``robot.limits``: a name ending in ``.toml`` is a
    limits file (docs/limits.md), anything else a preset name."""
    return Path(limits).suffix == ".toml"


def resolve_limits(limits: str) -> JointLimits:
    """The joint limits a preset name ('panda', 'fr3') or a limits TOML file gives, as written."""
    return load_limits(limits) if is_limits_file(limits) else preset_limits(limits)


def robot_limits(robot: str, limits: str | None = None, urdf: Path | str | None = None) -> JointLimits:
    """The limits ``robot`` runs with: its own, another preset applied by joint order to its joints, or a
    limits file as written; for the named robots (no ``urdf``) never looser than their own
    (:mod:`impact.robot.limit_bounds`)."""
    name = robot.lower()
    if name == "fr3" and urdf is None:
        return _limits(limits, FR3_LIMITS, FR3_JOINTS, "FR3")
    if urdf is not None:
        return _file_robot_limits(limits)
    return _limits(limits, PANDA_LIMITS, tuple(PANDA_LIMITS.joint_names), "Panda")


def _limits(spec: str | None, default: JointLimits, joint_names: tuple[str, ...], robot: str) -> JointLimits:
    """A preset applies by joint order to the chosen robot; a limits file must name the robot's joints."""
    if spec is None:
        lim = default
    elif is_limits_file(spec):
        return within_robot_limits(load_limits(spec), default, robot, f"limits file {spec}")
    else:
        lim = within_robot_limits(preset_limits(spec), default, robot, f"limits preset {spec!r}")
    return lim if lim.joint_names == joint_names else replace(lim, joint_names=joint_names)


def choose_robot(robot: str = "panda", limits: str | None = None, *, urdf: Path | str | None = None,
                 tool_frame: str | None = None, f_t_ee: np.ndarray | None = None,
                 payload_mass: float = 0.0) -> RobotChoice:
    """The robot named ``robot`` with optional overrides (another URDF, tool frame, limits, ``F_T_EE``)."""
    name = robot.lower()
    if name not in ROBOTS:
        raise InputError(f"unknown robot {robot!r}; choose one of {', '.join(ROBOTS)}")
    if name == "panda":
        if f_t_ee is not None:
            raise InputError("--f-t-ee applies to --robot fr3 (the Panda model's tool is --tool-frame)")
        lim = robot_limits("panda", limits, urdf)
        return RobotChoice("panda", Path(urdf) if urdf else None, tool_frame or DEFAULT_TOOL_FRAME, lim,
                           None, None, None, payload_mass)
    if urdf is not None:
        raise InputError("--robot fr3 brings its own model file; give --urdf only with the default --robot panda")
    lim = robot_limits("fr3", limits)
    if tool_frame is not None and tool_frame not in (FR3_TOOL_FRAME,):
        if f_t_ee is not None:
            raise InputError(f"--f-t-ee places {FR3_TOOL_FRAME} on the flange; it cannot be combined with "
                             f"--tool-frame {tool_frame}")
        return RobotChoice("fr3", fr3_urdf_path(), tool_frame, lim, None, None, FR3_ARMATURE, payload_mass)
    T = FRANKA_HAND_F_T_EE if f_t_ee is None else np.asarray(f_t_ee, dtype=float)
    return RobotChoice("fr3", fr3_urdf_path(), FR3_FLANGE_FRAME, lim, np.array(T), FR3_TOOL_FRAME, FR3_ARMATURE,
                       payload_mass)


def _file_robot_limits(limits: str | None) -> JointLimits:
    """Limits for a user's URDF: as before, 'panda' unless told."""
    return resolve_limits(limits or "panda")


def check_fr3(urdf: Path) -> None:
    """The FR3 model file carries the published masses and puts the flange where the figures say."""
    model = pin.buildModelFromUrdf(str(urdf))
    masses = [model.inertias[i].mass for i in range(1, model.njoints)]
    if len(masses) != 7 or not np.allclose(masses, FR3_LINK_MASSES, rtol=1e-9, atol=0.0):
        raise ModelError(f"the FR3 model's link masses {np.round(masses, 6).tolist()} kg differ from the published "
                         f"{list(FR3_LINK_MASSES)}; the package's fr3.urdf is damaged, reinstall impact")
    if not model.existFrame(FR3_FLANGE_FRAME):
        raise ModelError(f"the FR3 model has no flange frame {FR3_FLANGE_FRAME}; reinstall impact")
    fid = model.getFrameId(FR3_FLANGE_FRAME)
    data = model.createData()
    for q, p, R in FR3_FLANGE_CHECKS:
        pin.framesForwardKinematics(model, data, q)
        pose = data.oMf[fid]
        if not (np.allclose(pose.translation, p, atol=1e-9) and np.allclose(pose.rotation, R, atol=1e-9)):
            raise ModelError(f"the FR3 model puts the flange at {np.round(pose.translation, 6).tolist()} m for "
                             f"q = {np.round(q, 4).tolist()}, not at {list(p)}; reinstall impact")


def resolve_robot(robot: str = "panda", limits: str | None = None, *, urdf: Path | str | None = None,
                  tool_frame: str | None = None, f_t_ee: np.ndarray | None = None,
                  payload_mass: float = 0.0) -> RobotModel:
    """A :class:`~impact.robot.model.RobotModel` for ``robot`` (``panda`` or ``fr3``) and its options.

    ``limits``: None (the robot's own), a preset name (applied by joint order) or a limits TOML file.
    The FR3's masses and flange pose are checked at load (:func:`check_fr3`).
    """
    choice = choose_robot(robot, limits, urdf=urdf, tool_frame=tool_frame, f_t_ee=f_t_ee,
                          payload_mass=payload_mass)
    if choice.robot == "fr3":
        check_fr3(choice.urdf or fr3_urdf_path())  # an FR3 choice always names its model file
    return RobotModel(**choice.kwargs())
