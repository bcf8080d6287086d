"""The run's log: every cycle's state in memory, written as one rosbag2/MCAP folder at the end.

Topics (the ones ``impact identify`` detects by type, see docs/log-formats.md): ``/joint_states``
(JointState: q rad, dq rad/s, tau_J N m, names of the robot model), ``/franka/wrench`` (WrenchStamped,
frame ``base``: ``O_F_ext_hat_K``, the wrench the robot exerts on the environment, N and N m, so pressing
along n gives n . f > 0) and ``/tool_pose`` (PoseStamped, frame ``base``: the tool frame from the model's
forward kinematics of q). Stamps are the robot's own time (RobotState.time, from its first state).
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer

from impact.logs import messages as m
from impact.logs.atomic_dir import atomic_output

WRENCH_TOPIC = "/franka/wrench"
BASE = "base"


class Recorder:
    """Appends one row per control cycle (preallocated blocks, no allocation in the loop's steady state)."""

    def __init__(self, joint_names: tuple[str, ...], block: int = 20000) -> None:
        self.joint_names = tuple(joint_names)
        self._block = block
        self._rows = 0
        n = len(joint_names)
        self._cols = {"t": 1, "q": n, "dq": n, "tau": n, "wrench": 6, "pos": 3, "quat": 4, "tau_cmd": n}
        self._data = {k: np.zeros((block, c)) for k, c in self._cols.items()}

    def __len__(self) -> int:
        return self._rows

    def add(self, t: float, q: np.ndarray, dq: np.ndarray, tau: np.ndarray, wrench: np.ndarray, pos: np.ndarray,
            quat: np.ndarray, tau_cmd: np.ndarray) -> None:
        if self._rows == len(self._data["t"]):
            for k in self._data:
                self._data[k] = np.concatenate([self._data[k], np.zeros((self._block, self._cols[k]))])
        i = self._rows
        d = self._data
        d["t"][i, 0] = t
        d["q"][i] = q
        d["dq"][i] = dq
        d["tau"][i] = tau
        d["wrench"][i] = wrench
        d["pos"][i] = pos
        d["quat"][i] = quat
        d["tau_cmd"][i] = tau_cmd
        self._rows += 1

    def column(self, name: str) -> np.ndarray:
        column: np.ndarray = self._data[name][: self._rows].copy()
        return column

    def write(self, path: Path, metadata: dict[str, Any], force: bool = False) -> Path:
        """One rosbag2 folder with MCAP storage (atomic: a failure leaves no partial log)."""
        ts = m.ros2_typestore()
        JointState = ts.types[m.JOINT_STATE]
        WrenchStamped = ts.types[m.WRENCH_STAMPED]
        PoseStamped = ts.types[m.POSE_STAMPED]
        Header = ts.types["std_msgs/msg/Header"]
        Time = ts.types["builtin_interfaces/msg/Time"]
        Wrench = ts.types["geometry_msgs/msg/Wrench"]
        Vector3 = ts.types["geometry_msgs/msg/Vector3"]
        Pose = ts.types["geometry_msgs/msg/Pose"]
        Point = ts.types["geometry_msgs/msg/Point"]
        Quaternion = ts.types["geometry_msgs/msg/Quaternion"]
        d = {k: v[: self._rows] for k, v in self._data.items()}
        # stamps: robot time from 1 s on (a zero stamp reads as "no header" in some tools)
        ns = np.round((d["t"][:, 0] + 1.0) * 1e9).astype(np.int64)
        with atomic_output(Path(path), force) as tmp:
            writer = Writer(tmp, version=9, storage_plugin=StoragePlugin.MCAP)
            writer.set_custom_data("impact.robot_run", json.dumps(metadata))
            with writer:
                cj = writer.add_connection(m.JOINT_TOPIC, m.JOINT_STATE, typestore=ts)
                cw = writer.add_connection(WRENCH_TOPIC, m.WRENCH_STAMPED, typestore=ts)
                cp = writer.add_connection(m.POSE_TOPIC, m.POSE_STAMPED, typestore=ts)
                for i in range(self._rows):
                    sec, nsec = m.split_ns(int(ns[i]))
                    stamp = Time(sec=sec, nanosec=nsec)
                    js = JointState(header=Header(stamp=stamp, frame_id=""), name=list(self.joint_names),
                                    position=d["q"][i].copy(), velocity=d["dq"][i].copy(), effort=d["tau"][i].copy())
                    w = d["wrench"][i]
                    ws = WrenchStamped(header=Header(stamp=stamp, frame_id=BASE), wrench=Wrench(
                        force=Vector3(x=float(w[0]), y=float(w[1]), z=float(w[2])),
                        torque=Vector3(x=float(w[3]), y=float(w[4]), z=float(w[5]))))
                    p, qt = d["pos"][i], d["quat"][i]
                    ps = PoseStamped(header=Header(stamp=stamp, frame_id=BASE), pose=Pose(
                        position=Point(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                        orientation=Quaternion(x=float(qt[0]), y=float(qt[1]), z=float(qt[2]), w=float(qt[3]))))
                    t_ns = int(ns[i])
                    writer.write(cj, t_ns, ts.serialize_cdr(js, m.JOINT_STATE))
                    writer.write(cw, t_ns, ts.serialize_cdr(ws, m.WRENCH_STAMPED))
                    writer.write(cp, t_ns, ts.serialize_cdr(ps, m.POSE_STAMPED))
        return Path(path)
