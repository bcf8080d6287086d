"""Message types used in the logs, from rosbags' type stores.

ROS 2 logs use the standard ``sensor_msgs/msg/JointState``,
``geometry_msgs/msg/WrenchStamped`` and ``geometry_msgs/msg/PoseStamped``
(ROS 2 Humble definitions); ROS 1 logs use ``franka_msgs/msg/FrankaState``
with the real franka_ros definition (:mod:`impact.logs.franka_msgs`).
"""
from __future__ import annotations

from functools import lru_cache

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from impact.logs.franka_msgs import ERRORS_MSG, ERRORS_TYPE, FRANKA_STATE_MSG, FRANKA_STATE_TYPE

JOINT_STATE = "sensor_msgs/msg/JointState"
WRENCH_STAMPED = "geometry_msgs/msg/WrenchStamped"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"

# Topic names written by impact (documented in docs/log-formats.md).
JOINT_TOPIC = "/joint_states"
WRENCH_TOPIC = "/ft_sensor/wrench"
POSE_TOPIC = "/tool_pose"
EXTERNAL_TORQUE_TOPIC = "/external_joint_torques"  # JointState, effort only: tau_ext = J_p^T F_ext
FRANKA_TOPIC = "/franka_state_controller/franka_states"


@lru_cache(maxsize=1)
def ros2_typestore() -> Typestore:
    """The ROS 2 Humble type store of rosbags."""
    return get_typestore(Stores.ROS2_HUMBLE)


@lru_cache(maxsize=1)
def ros1_typestore() -> Typestore:
    """ROS 1 Noetic types plus franka_msgs/Errors and FrankaState (franka_ros c11f000)."""
    store = get_typestore(Stores.ROS1_NOETIC)
    types = {}
    types.update(get_types_from_msg(ERRORS_MSG, ERRORS_TYPE))
    types.update(get_types_from_msg(FRANKA_STATE_MSG, FRANKA_STATE_TYPE))
    store.register(types)
    return store


def ros2_msgdef(msgtype: str) -> str:
    """Full ROS 2 ``.msg`` definition (with dependencies) of a standard type."""
    text, _ = ros2_typestore().generate_msgdef(msgtype, ros_version=2)
    return text


def split_ns(ns: int) -> tuple[int, int]:
    """Nanoseconds since the epoch as ``(sec, nanosec)``."""
    ns = int(ns)
    return ns // 1_000_000_000, ns % 1_000_000_000
