"""Which frame the wrench is in, and how to read a tool pose's frame ids.

A wrench is either in the base frame (no rotation) or in a frame that turns with
the tool (rotated into the base frame by the tool's orientation: the logged
pose's, or a robot-model frame's). Logs label this with ``header.frame_id``;
labels can be missing, unknown, or wrong (a ``TransformStamped`` whose
``frame_id`` and ``child_frame_id`` are written the wrong way round, as in
``forearm_r2.bag``). :func:`candidate_readings` lists the physically possible
readings, marking the one the labels support; the pipeline fits each and keeps
the most consistent (``--wrench-frame auto``), or uses the one given.

Pose frame ids (``--pose-frames``): ``as-labelled`` takes ``header.frame_id`` as
the base frame and ``child_frame_id`` as the tool (the ROS convention);
``swapped`` takes ``child_frame_id`` as the base frame and ``header.frame_id`` as
the tool. Either way the values are the tool's pose in the base frame; the
reading only says which name is the tool's (a wrench labelled with it turns
with the tool). ``auto`` reads them as swapped when only ``child_frame_id``
looks like a base frame name.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from impact.errors import InputError, LogError
from impact.identify.kinds import FrameKind, Method, PoseFrames
from impact.identify.streams import PoseStream, Stream, WrenchStream
from impact.robot import RobotModel

WRENCH_FRAMES = ("auto", "base", "tool")
_BASE_PATTERN = re.compile(r"(^|[_/])(base|world|map|odom)([_/]|$)|link_?0$|^O \(base\)$", re.IGNORECASE)


@dataclass(frozen=True)
class Reading:
    """One way to read the wrench's frame."""

    kind: FrameKind
    label: str  # for messages
    by_labels: bool  # the log's labels say so
    note: str
    frame_name: str = ""  # the robot model's frame, for FrameKind.MODEL_FRAME


def looks_like_base(name: str, base_names: set[str] | frozenset[str] = frozenset()) -> bool:
    """A frame name that names a robot base or a world frame (``iiwa_link_0``, ``base_link``, ``world``)."""
    return name in base_names or bool(_BASE_PATTERN.search(name or ""))


def pose_frame_names(pose: PoseStream, mode: PoseFrames, base_names: set[str]) -> tuple[str, str, list[str]]:
    """(base frame name, tool frame name, notes) of a pose stream read as ``mode``."""
    parent, child = pose.frame_id, pose.child_frame_id
    if parent and child and parent == child:
        raise LogError(
            f"{pose.topic}: contradictory frame labels: header.frame_id and child_frame_id are both {parent!r} "
            "(a frame's pose in itself). Say how to read the pose with --pose-frames as-labelled|swapped and the "
            "wrench's frame with --wrench-frame base|tool"
        )
    if mode is PoseFrames.AS_LABELLED:
        return parent, child, [f"{pose.topic}: frame ids as labelled (base {parent or '(none)'}, tool {child or '(none)'})"]
    if mode is PoseFrames.SWAPPED:
        return child, parent, [f"{pose.topic}: frame ids read as swapped (--pose-frames swapped): base "
                               f"{child or '(none)'}, tool {parent or '(none)'}"]
    if child and looks_like_base(child, base_names) and not looks_like_base(parent, base_names):
        return child, parent, [
            f"{pose.topic}: its frame ids look swapped against the ROS convention (child_frame_id {child!r} names a "
            f"base, header.frame_id {parent!r} the tool); read as swapped: the values are the tool's pose in "
            f"{child!r} (override with --pose-frames as-labelled)"]
    return parent, child, []


def candidate_readings(method: Method, robot: RobotModel | None, wrench: Stream, pose: PoseStream | None, wrench_frame: str,
                       pose_frames: PoseFrames, base_names: set[str]) -> tuple[list[Reading], list[str]]:
    """The readings of the wrench's frame to fit (one when given or unambiguous), and notes."""
    base = Reading(FrameKind.BASE, "the base frame", True, "force in the base frame (no rotation)")
    if method is Method.TORQUES:
        return [Reading(FrameKind.BASE, "the base frame", True, "force from the external joint torques, in the base frame")], []
    assert isinstance(wrench, WrenchStream)
    fid = wrench.frame_id
    notes: list[str] = []
    pose_base = pose_tool = ""
    if pose is not None and method is Method.POSE:
        pose_base, pose_tool, notes = pose_frame_names(pose, pose_frames, base_names)

    def tool_reading(by_labels: bool) -> Reading:
        if method is Method.JOINTS:
            assert robot is not None
            name = robot.tool_frame
            return Reading(FrameKind.MODEL_FRAME, f"the tool frame {name} (rotated with the robot model)", by_labels,
                           f"force in a frame that turns with the tool: rotated to the base frame with the model's {name}",
                           name)
        return Reading(FrameKind.POSE, "the tool frame (rotated by the pose orientation)", by_labels,
                       f"force in the tool frame {fid or '(none)'}: rotated to the base frame by the pose orientation")

    def model_frame(name: str, by_labels: bool) -> Reading:
        assert robot is not None
        frame = robot.model.frames[robot.model.getFrameId(name)]
        if frame.parentJoint == 0 and np.allclose(frame.placement.rotation, np.eye(3)):
            return Reading(FrameKind.BASE, "the base frame", by_labels, f"force in frame {name}, the robot's base frame")
        return Reading(FrameKind.MODEL_FRAME, f"frame {name} (rotated with the robot model)", by_labels,
                       f"force in frame {name}, rotated to the base frame with the robot model", name)

    if wrench_frame == "base":
        return [Reading(FrameKind.BASE, "the base frame", True, "force in the base frame (given: --wrench-frame base)")], notes
    if wrench_frame == "tool":
        r = tool_reading(True)
        return [Reading(r.kind, r.label, True, r.note + " (given: --wrench-frame tool)", r.frame_name)], notes
    if wrench_frame != "auto":
        if method is Method.JOINTS:
            assert robot is not None
            if not robot.model.existFrame(wrench_frame):
                raise InputError(f"--wrench-frame {wrench_frame!r}: the robot model has no such frame; give base, tool "
                                 "or one of the model's frames")
            return [model_frame(wrench_frame, True)], notes
        if wrench_frame == pose_base:
            return [Reading(FrameKind.BASE, "the base frame", True, f"force in {wrench_frame}, the pose's base frame (given)")], notes
        if wrench_frame == pose_tool:
            return [tool_reading(True)], notes
        raise InputError(f"--wrench-frame {wrench_frame!r} is neither the pose's base frame {pose_base or '(none)'} "
                         f"nor its tool frame {pose_tool or '(none)'}; give base or tool")
    # -- auto --
    if wrench.in_base_frame:
        return [base], notes
    if method is Method.JOINTS:
        assert robot is not None
        if fid and robot.model.existFrame(fid):
            return [model_frame(fid, True)], notes
        if looks_like_base(fid, base_names):
            return [Reading(FrameKind.BASE, "the base frame", True, f"force in frame {fid or '(none)'}: a base frame name")], notes
        return [Reading(FrameKind.BASE, "the base frame", False, "force frame unknown: base frame"), tool_reading(False)], notes
    # pose method: the labels say base when the wrench's frame is the pose's base (or a base name), else the tool
    if fid and fid == pose_tool:
        label_base = False
    elif not fid or fid == pose_base or looks_like_base(fid, base_names):
        label_base = True
    else:
        label_base = False
    return [Reading(FrameKind.BASE, "the base frame", label_base, f"force in frame {fid or '(none)'}: the base frame"),
            tool_reading(not label_base)], notes
