"""Message types we use and the choice of topics (the collectors that fill arrays from them:
:mod:`impact.identify.readers.collectors`)."""
from __future__ import annotations

from dataclasses import dataclass

from impact.errors import LogError

JOINT_TYPES = frozenset({"sensor_msgs/msg/JointState"})
WRENCH_TYPES = frozenset({"geometry_msgs/msg/WrenchStamped"})
POSE_TYPES = frozenset({"geometry_msgs/msg/PoseStamped", "geometry_msgs/msg/TransformStamped"})
STATE_TYPES = frozenset({"franka_msgs/msg/FrankaState", "franka_msgs/msg/FrankaRobotState"})
ROLE_TYPES = {"joint": JOINT_TYPES, "wrench": WRENCH_TYPES, "pose": POSE_TYPES, "state": STATE_TYPES}


def normalize_type(name: str) -> str:
    """``pkg/Type`` (ROS 1 style) -> ``pkg/msg/Type``; other names unchanged."""
    parts = name.split("/")
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    return name


@dataclass(frozen=True)
class TopicRequest:
    """Topics named by the user (``None``: detect by message type)."""

    joint: str | None = None
    wrench: str | None = None
    pose: str | None = None
    state: str | None = None


def choose_topics(available: dict[str, str], counts: dict[str, int], request: TopicRequest) -> tuple[dict[str, str], list[str]]:
    """Map each role (joint, wrench, pose, state) to a topic; say how each was chosen."""
    chosen: dict[str, str] = {}
    notes: list[str] = []
    listing = ", ".join(f"{t} ({m})" for t, m in sorted(available.items())) or "(none)"
    for role, types in ROLE_TYPES.items():
        wanted = getattr(request, role)
        if role == "joint":
            torque = _torque_topic(available, counts, exclude=wanted)
            if torque is not None:
                chosen["torque"] = torque
                notes.append(f"external torques: {torque} ({available[torque]}, by its name)")
        if wanted is not None:
            if wanted not in available:
                raise LogError(f"--{role}-topic {wanted}: no such topic in the log; topics there: {listing}")
            if normalize_type(available[wanted]) not in types:
                raise LogError(
                    f"--{role}-topic {wanted} holds {available[wanted]}, expected one of {', '.join(sorted(types))}"
                )
            chosen[role] = wanted
            notes.append(f"{role}: {wanted} ({available[wanted]}, given)")
            continue
        candidates = [t for t, m in available.items() if normalize_type(m) in types and counts.get(t, 1) > 0]
        if role == "joint" and "torque" in chosen:
            candidates = [t for t in candidates if t != chosen["torque"]]
        if not candidates:
            continue
        candidates.sort(key=lambda t: (-counts.get(t, 0), "joint_states" not in t, t))
        chosen[role] = candidates[0]
        others = f"; also there: {', '.join(candidates[1:])}" if len(candidates) > 1 else ""
        notes.append(f"{role}: {candidates[0]} ({available[candidates[0]]}, detected by type{others})")
    return chosen, notes


def _torque_topic(available: dict[str, str], counts: dict[str, int], exclude: str | None) -> str | None:
    """A second JointState topic named for external torques, beside the joint states."""
    joint_topics = [t for t, m in available.items() if normalize_type(m) in JOINT_TYPES and counts.get(t, 1) > 0]
    torque = sorted((t for t in joint_topics if _is_torque_topic(t) and t != exclude), key=lambda t: (-counts.get(t, 0), t))
    others = [t for t in joint_topics if t not in torque[:1]]
    return torque[0] if torque and others else None


def _is_torque_topic(topic: str) -> bool:
    """A JointState topic that carries external joint torques (in ``effort``)."""
    low = topic.lower()
    return "extern" in low or "tau_ext" in low
