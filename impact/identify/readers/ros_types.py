"""The shapes of the deserialised ROS messages the collectors read, as typing protocols.

rosbags' deserialisers and mcap_ros2's decoder both return objects that expose the ROS
field names as attributes (rosbags: generated dataclasses; mcap_ros2: dynamic classes),
with numeric arrays as numpy arrays or sequences. These protocols name only the fields
identify reads, so the collectors are type-checked without depending on either library's
classes (docs/log-formats.md lists the message types).
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np

FloatSeq = Sequence[float] | np.ndarray


class Time(Protocol):
    sec: int
    nanosec: int


class Header(Protocol):
    stamp: Time
    frame_id: str


class Stamped(Protocol):
    header: Header


class JointState(Stamped, Protocol):
    """sensor_msgs/JointState."""

    name: Sequence[str]
    position: FloatSeq
    velocity: FloatSeq
    effort: FloatSeq


class Vector3(Protocol):
    x: float
    y: float
    z: float


class Quaternion(Vector3, Protocol):
    w: float


class Wrench(Protocol):
    force: Vector3
    torque: Vector3


class WrenchStamped(Stamped, Protocol):
    """geometry_msgs/WrenchStamped."""

    wrench: Wrench


class Pose(Protocol):
    position: Vector3
    orientation: Quaternion


class PoseStamped(Stamped, Protocol):
    """geometry_msgs/PoseStamped."""

    pose: Pose


class Transform(Protocol):
    translation: Vector3
    rotation: Quaternion


class TransformStamped(Stamped, Protocol):
    """geometry_msgs/TransformStamped."""

    transform: Transform
    child_frame_id: str


class FrankaRobotState(Stamped, Protocol):
    """franka_msgs/msg/FrankaRobotState (ROS 2, franka_ros2)."""

    measured_joint_state: JointState
    tau_ext_hat_filtered: JointState
    o_f_ext_hat_k: WrenchStamped
    o_t_ee: PoseStamped


class FrankaState(Stamped, Protocol):
    """franka_msgs/FrankaState (ROS 1, franka_ros): fixed-size arrays."""

    q: FloatSeq
    dq: FloatSeq
    tau_J: FloatSeq
    tau_ext_hat_filtered: FloatSeq
    O_F_ext_hat_K: FloatSeq
    O_T_EE: FloatSeq  # column-major 4x4
