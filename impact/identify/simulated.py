"""A simulated log (``impact.sim``) as the streams ``identify`` reads, without writing a file.

The streams are those a log writer would store: joint states, the wrench (in
its frame), the tool pose, with the sensors' header stamps and log times. Used
by tests and studies that identify many simulated logs (for example the
coverage of the 95 % intervals) where writing and reading files would dominate.
"""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from impact.identify.streams import JointStream, LogData, PoseStream, SourceFile, WrenchStream

if TYPE_CHECKING:  # the type only: identify does not import the simulator to read its streams
    from impact.sim.learning import SimulatedLog


def log_data(sim: SimulatedLog, with_pose: bool = True, name: str = "simulated") -> LogData:
    """``LogData`` of a ``impact.sim.learning.SimulatedLog`` (joints, wrench, optionally the tool pose)."""
    j, w, p = sim.joints, sim.wrench, sim.pose
    joints = JointStream("/joint_states", "sensor_msgs/msg/JointState", np.asarray(j.stamp_ns), np.asarray(j.log_time_ns),
                         "", True, names=tuple(j.names), position=np.asarray(j.position),
                         velocity=np.asarray(j.velocity), effort=np.asarray(j.effort))
    wrench = WrenchStream("/ft_sensor/wrench", "geometry_msgs/msg/WrenchStamped", np.asarray(w.stamp_ns),
                          np.asarray(w.log_time_ns), w.frame_id, True, force=np.asarray(w.force),
                          torque=np.asarray(w.torque))
    pose = None
    if with_pose:
        pose = PoseStream("/tool_pose", "geometry_msgs/msg/PoseStamped", np.asarray(p.stamp_ns),
                          np.asarray(p.log_time_ns), p.frame_id, True, position=np.asarray(p.position),
                          orientation=np.asarray(p.quaternion))
    topics = {"joints": joints.topic, "wrench": wrench.topic} | ({"pose": pose.topic} if pose is not None else {})
    available = {joints.topic: joints.msgtype, wrench.topic: wrench.msgtype}
    counts = {joints.topic: len(joints), wrench.topic: len(wrench)}
    if pose is not None:
        available[pose.topic] = pose.msgtype
        counts[pose.topic] = len(pose)
    return LogData(sources=[SourceFile(Path(name), "", "simulated")], format="simulated", available=available,
                   counts=counts, joints=joints, wrench=wrench, pose=pose, topics=topics,
                   notes=["simulated log, in memory"], messages_read=sum(counts.values()))
