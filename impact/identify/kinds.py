"""The two choices an identification turns on, as enums: where the tool's motion and force come
from (:class:`Method`) and how the wrench's frame is read (:class:`FrameKind`)."""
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
