"""The choices an identification turns on, as enums: where the tool's motion and force come from
(:class:`Method`), how the wrench's frame is read (:class:`FrameKind`), and the modes of its options
(:class:`NormalFrom`, :class:`ForceSign`, :class:`TimeChoice`, :class:`PoseFrames`). The ``str`` mixin keeps
their values in messages and JSON as the flags spell them."""
from __future__ import annotations

from enum import Enum


class Method(str, Enum):
    """Where deformation and force come from (``--method``; docs/identify.md, "Three ways")."""

    POSE = "pose"  # a tool pose and a wrench topic; no robot model
    JOINTS = "joints"  # joint states through the robot model, force from a wrench
    TORQUES = "torques"  # joint states and external joint torques only, F = pinv(J_p^T) tau_ext

    def __str__(self) -> str:
        return self.value

    @property
    def uses_joints(self) -> bool:
        """The tool's motion comes from the joint states through the robot model."""
        return self is not Method.POSE


class FrameKind(Enum):
    """How a wrench is turned into the base frame (docs/identify.md, "Frames")."""

    BASE = "base"  # already in the base frame: no rotation
    POSE = "pose"  # turns with the tool: rotated by the logged tool orientation
    MODEL_FRAME = "model frame"  # turns with a frame of the robot model: rotated by its forward kinematics


class OffsetSource(Enum):
    """Where the clock offset of the force stream that is removed comes from."""

    NONE = "none"  # no offset removed
    GIVEN = "given"  # --clock-offset
    STAMPS = "stamps"  # the header clocks compared with the log times


class NormalFrom(str, Enum):
    """What estimates the contact normal when none is given (``--normal auto|force|motion``)."""

    FORCE = "force"  # the mean contact force's direction, oriented by the motion into the material
    MOTION = "motion"  # the principal axis of the tool's motion during contact

    def __str__(self) -> str:
        return self.value


class ForceSign(str, Enum):
    """Whose force the wrench topic logs (``--force-sign``; spec/model.md: f = n.F on the material)."""

    AUTO = "auto"  # detected from the contact samples
    ON_MATERIAL = "on-material"  # the robot's force on the material (f = n.F)
    ON_ROBOT = "on-robot"  # the material's force on the robot, as libfranka's O_F_ext_hat_K (f = -n.F)

    def __str__(self) -> str:
        return self.value


class TimeChoice(str, Enum):
    """Which clock to read the samples' times from (``--time``)."""

    AUTO = "auto"  # the header stamps when every stream has them, else the log times
    HEADER = "header"  # the header stamps (the instant of measurement)
    LOG = "log"  # the recording times

    def __str__(self) -> str:
        return self.value


class Clock(str, Enum):
    """The clock the samples' times were read from (what :class:`TimeChoice` resolved to)."""

    HEADER = "header"
    LOG = "log"

    def __str__(self) -> str:
        return self.value


class PoseFrames(str, Enum):
    """How a tool pose's two frame ids are read (``--pose-frames``)."""

    AUTO = "auto"  # as labelled, unless the child frame is named like a base and the parent is not
    AS_LABELLED = "as-labelled"  # header.frame_id the base, child_frame_id the tool (the ROS convention)
    SWAPPED = "swapped"  # the other way round

    def __str__(self) -> str:
        return self.value
