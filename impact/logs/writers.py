"""Log writers: a :class:`~impact.sim.learning.SimulatedLog` to ROS, MCAP or table files.

Only the ecosystem's own writers are used: rosbags' rosbag2 writer (MCAP and
sqlite3 storage) and ROS 1 writer, the ``mcap`` + ``mcap_ros2`` writer for plain
MCAP, and pandas for CSV and Parquet. Topics, fields, units, frames and signs
are documented in ``docs/log-formats.md``. Every output is atomic and an
existing output is refused unless ``force``.
"""
from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
from mcap_ros2.writer import Writer as McapWriter
from rosbags.rosbag1 import Writer as Ros1Writer
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Ros2Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode

from impact.errors import InputError
from impact.logs import messages as m
from impact.logs.atomic_dir import atomic_output
from impact.logs.franka_msgs import FRANKA_STATE_MSG, FRANKA_STATE_TYPE, franka_state_full_definition

if TYPE_CHECKING:  # the annotations only: the simulator (a higher layer) makes the logs written here
    from impact.sim.learning import SimulatedLog
    from impact.sim.sensors import JointStream, PoseStream, WrenchStream

FORMATS = ("rosbag2-mcap", "rosbag2-sqlite3", "ros1", "mcap", "csv", "parquet")
Progress = Callable[[int, int], None]
Topics = dict[str, tuple[str, int]]  # topic -> (type, message count); tables: stream -> ("rows", count)


@dataclass(frozen=True)
class WriteSummary:
    path: Path
    format: str
    topics: dict[str, tuple[str, int]]  # topic -> (type, message count); tables: stream -> ("rows", count)
    bytes: int


def _size(path: Path) -> int:
    if path.is_dir():
        return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())
    return path.stat().st_size


def write_log(log: SimulatedLog, path: Path | str, fmt: str, force: bool = False, progress: Progress | None = None,
              csv_digits: int = 17, with_pose: bool = True, with_external_torques: bool = True) -> WriteSummary:
    """Write ``log`` (a SimulatedLog) to ``path`` in format ``fmt`` (one of :data:`FORMATS`).

    ``with_pose`` / ``with_external_torques`` keep the ``/tool_pose`` and
    ``/external_joint_torques`` topics of the ROS 2 formats (the pose rows of tables).
    """
    path = Path(path)
    if fmt not in FORMATS:
        raise InputError(f"unknown log format {fmt!r}; choose one of {', '.join(FORMATS)}")
    with atomic_output(path, force) as tmp:
        if fmt in ("rosbag2-mcap", "rosbag2-sqlite3"):
            topics = _write_rosbag2(log, tmp, fmt.split("-")[1], progress, with_pose, with_external_torques)
        elif fmt == "ros1":
            topics = _write_ros1(log, tmp, progress)
        elif fmt == "mcap":
            topics = _write_mcap(log, tmp, progress, with_pose, with_external_torques)
        else:
            topics = _write_table(log, tmp, fmt, csv_digits, with_pose)
            if progress:
                progress(1, 1)
    return WriteSummary(path, fmt, topics, _size(path))


# -- ROS 2 messages ---------------------------------------------------------
def _events(log: SimulatedLog, streams_wanted: tuple[int, ...]) -> list[tuple[int, int]]:
    """(stream, index) of every message in log-time order: 0 joints, 1 wrench, 2 pose, 3 external torques."""
    all_streams = {0: log.joints.log_time_ns, 1: log.wrench.log_time_ns, 2: log.pose.log_time_ns,
                   3: log.joints.log_time_ns}
    streams = {k: all_streams[k] for k in streams_wanted}
    times = np.concatenate(list(streams.values()))
    which = np.concatenate([np.full(len(s), k) for k, s in streams.items()])
    index = np.concatenate([np.arange(len(s)) for s in streams.values()])
    order = np.lexsort((which, times))
    return list(zip(which[order].tolist(), index[order].tolist()))


class _Ros2Messages:
    """Builds the ROS 2 message objects of one sample (rosbags' classes)."""

    def __init__(self, log: SimulatedLog) -> None:
        ts = m.ros2_typestore()
        self.Header = ts.types["std_msgs/msg/Header"]
        self.Time = ts.types["builtin_interfaces/msg/Time"]
        self.JointState = ts.types[m.JOINT_STATE]
        self.WrenchStamped = ts.types[m.WRENCH_STAMPED]
        self.Wrench = ts.types["geometry_msgs/msg/Wrench"]
        self.Vector3 = ts.types["geometry_msgs/msg/Vector3"]
        self.PoseStamped = ts.types[m.POSE_STAMPED]
        self.Pose = ts.types["geometry_msgs/msg/Pose"]
        self.Point = ts.types["geometry_msgs/msg/Point"]
        self.Quaternion = ts.types["geometry_msgs/msg/Quaternion"]
        self.log = log

    # the message classes come from a type store built at run time: their instances are Any here
    def _header(self, stamp_ns: int, frame: str) -> Any:
        sec, nsec = m.split_ns(stamp_ns)
        return self.Header(stamp=self.Time(sec=sec, nanosec=nsec), frame_id=frame)

    def joint(self, i: int) -> Any:
        j = self.log.joints
        return self.JointState(header=self._header(j.stamp_ns[i], ""), name=list(j.names),
                               position=j.position[i].copy(), velocity=j.velocity[i].copy(),
                               effort=j.effort[i].copy())

    def wrench(self, i: int) -> Any:
        w = self.log.wrench
        f, t = w.force[i], w.torque[i]
        return self.WrenchStamped(header=self._header(w.stamp_ns[i], w.frame_id), wrench=self.Wrench(
            force=self.Vector3(x=float(f[0]), y=float(f[1]), z=float(f[2])),
            torque=self.Vector3(x=float(t[0]), y=float(t[1]), z=float(t[2]))))

    def external(self, i: int) -> Any:
        j = self.log.joints
        return self.JointState(header=self._header(j.stamp_ns[i], ""), name=list(j.names),
                               position=np.zeros(0), velocity=np.zeros(0), effort=j.external_torque[i].copy())

    def as_dict(self, stream: int, i: int) -> dict[str, Any]:
        """The same sample as plain dicts and lists (what ``mcap_ros2`` encodes)."""
        def header(stamp_ns: int, frame: str) -> dict[str, Any]:
            sec, nsec = m.split_ns(stamp_ns)
            return {"stamp": {"sec": sec, "nanosec": nsec}, "frame_id": frame}

        if stream == 0:
            j = self.log.joints
            return {"header": header(j.stamp_ns[i], ""), "name": list(j.names), "position": j.position[i].tolist(),
                    "velocity": j.velocity[i].tolist(), "effort": j.effort[i].tolist()}
        if stream == 3:
            j = self.log.joints
            return {"header": header(j.stamp_ns[i], ""), "name": list(j.names), "position": [], "velocity": [],
                    "effort": j.external_torque[i].tolist()}
        if stream == 1:
            w = self.log.wrench
            f, t = w.force[i].tolist(), w.torque[i].tolist()
            return {"header": header(w.stamp_ns[i], w.frame_id), "wrench": {
                "force": dict(zip("xyz", f)), "torque": dict(zip("xyz", t))}}
        p = self.log.pose
        return {"header": header(p.stamp_ns[i], p.frame_id), "pose": {
            "position": dict(zip("xyz", p.position[i].tolist())),
            "orientation": dict(zip("xyzw", p.quaternion[i].tolist()))}}

    def pose(self, i: int) -> Any:
        p = self.log.pose
        x, q = p.position[i], p.quaternion[i]
        return self.PoseStamped(header=self._header(p.stamp_ns[i], p.frame_id), pose=self.Pose(
            position=self.Point(x=float(x[0]), y=float(x[1]), z=float(x[2])),
            orientation=self.Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))))


_ROS2_TOPICS = ((m.JOINT_TOPIC, m.JOINT_STATE), (m.WRENCH_TOPIC, m.WRENCH_STAMPED), (m.POSE_TOPIC, m.POSE_STAMPED),
                (m.EXTERNAL_TORQUE_TOPIC, m.JOINT_STATE))


def _streams(with_pose: bool, with_external: bool) -> tuple[int, ...]:
    return (0, 1) + ((2,) if with_pose else ()) + ((3,) if with_external else ())


def _write_rosbag2(log: SimulatedLog, tmp: Path, storage: str, progress: Progress | None, with_pose: bool,
                   with_external: bool) -> Topics:
    ts = m.ros2_typestore()
    build = _Ros2Messages(log)
    makers = (build.joint, build.wrench, build.pose, build.external)
    wanted = _streams(with_pose, with_external)
    events = _events(log, wanted)
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    writer = Ros2Writer(tmp, version=9, storage_plugin=plugin)
    if storage == "mcap":  # zstd-compressed MCAP chunks: a standard MCAP file any reader opens
        writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    writer.set_custom_data("impact.ground_truth", json.dumps(log.truth.as_dict()))
    counts = [0, 0, 0, 0]
    with writer:
        conns = {s: writer.add_connection(*_ROS2_TOPICS[s], typestore=ts) for s in wanted}
        types = [t for _, t in _ROS2_TOPICS]
        stamps = (log.joints.log_time_ns, log.wrench.log_time_ns, log.pose.log_time_ns, log.joints.log_time_ns)
        for k, (s, i) in enumerate(events):
            data = ts.serialize_cdr(makers[s](i), types[s])
            writer.write(conns[s], int(stamps[s][i]), data)
            counts[s] += 1
            if progress and k % 2000 == 0:
                progress(k, len(events))
    if progress:
        progress(len(events), len(events))
    return {_ROS2_TOPICS[s][0]: (_ROS2_TOPICS[s][1], counts[s]) for s in wanted}


def _write_mcap(log: SimulatedLog, tmp: Path, progress: Progress | None, with_pose: bool, with_external: bool) -> Topics:
    build = _Ros2Messages(log)
    wanted = _streams(with_pose, with_external)
    events = _events(log, wanted)
    stamps = (log.joints.log_time_ns, log.wrench.log_time_ns, log.pose.log_time_ns, log.joints.log_time_ns)
    counts = [0, 0, 0, 0]
    with open(tmp, "wb") as stream:
        writer: Any = McapWriter(stream)  # mcap_ros2's writer has no annotations
        registered = {t: writer.register_msgdef(t, m.ros2_msgdef(t)) for t in (m.JOINT_STATE, m.WRENCH_STAMPED,
                                                                                m.POSE_STAMPED)}
        schemas = [registered[t] for _, t in _ROS2_TOPICS]
        writer.add_metadata("impact.ground_truth", {"json": json.dumps(log.truth.as_dict())})
        for k, (s, i) in enumerate(events):
            t_ns = int(stamps[s][i])
            writer.write_message(_ROS2_TOPICS[s][0], schemas[s], build.as_dict(s, i), log_time=t_ns, publish_time=t_ns,
                                 sequence=counts[s])
            counts[s] += 1
            if progress and k % 2000 == 0:
                progress(k, len(events))
        writer.finish()
    if progress:
        progress(len(events), len(events))
    return {_ROS2_TOPICS[s][0]: (_ROS2_TOPICS[s][1], counts[s]) for s in wanted}


# -- ROS 1 FrankaState ------------------------------------------------------
def _franka_field_sizes() -> list[tuple[str, str, int]]:
    """(type, name, array size or 0) of every FrankaState field, from the real definition."""
    fields = []
    for line in FRANKA_STATE_MSG.splitlines():
        line = line.strip()
        if not line or line.startswith("#") or "=" in line:
            continue
        typ, name = line.split()[:2]
        size = int(typ[typ.index("[") + 1: -1]) if "[" in typ else 0
        fields.append((typ.split("[")[0], name, size))
    return fields


def _write_ros1(log: SimulatedLog, tmp: Path, progress: Progress | None) -> Topics:
    ts = m.ros1_typestore()
    State: Any = ts.types[FRANKA_STATE_TYPE]  # classes generated from the definitions: fields unknown statically
    Errors: Any = ts.types["franka_msgs/msg/Errors"]
    Header = ts.types["std_msgs/msg/Header"]
    Time = ts.types["builtin_interfaces/msg/Time"]
    no_errors = Errors(**{name: False for name in Errors.__dataclass_fields__ if name != "__msgtype__"})
    _, md5 = ts.generate_msgdef(FRANKA_STATE_TYPE, ros_version=1)
    fr = log.franka
    n = len(fr.time)
    base: dict[str, object] = {}
    for typ, name, size in _franka_field_sizes():
        if typ == "float64":
            base[name] = np.zeros(size) if size else 0.0
    eye = np.eye(4).reshape(16)
    writer = Ros1Writer(tmp)
    writer.set_compression(Ros1Writer.CompressionFormat.BZ2)
    with writer:
        conn = writer.add_connection(m.FRANKA_TOPIC, FRANKA_STATE_TYPE, msgdef=franka_state_full_definition(),
                                     md5sum=md5, typestore=ts)
        for i in range(n):
            sec, nsec = m.split_ns(fr.stamp_ns[i])
            elbow = np.array([fr.q[i, 2], -1.0])  # joint 3 angle and the sign of joint 4 (Franka's elbow)
            fields = dict(base)
            fields.update(
                q=fr.q[i], q_d=fr.q[i], dq=fr.dq[i], dq_d=fr.dq[i], theta=fr.q[i], dtheta=fr.dq[i],
                tau_J=fr.tau_J[i], tau_J_d=fr.tau_J[i], tau_ext_hat_filtered=fr.tau_ext_hat_filtered[i],
                O_F_ext_hat_K=fr.O_F_ext_hat_K[i], K_F_ext_hat_K=fr.K_F_ext_hat_K[i],
                O_T_EE=fr.O_T_EE[i], O_T_EE_d=fr.O_T_EE[i], O_T_EE_c=fr.O_T_EE[i],
                F_T_EE=fr.F_T_EE, F_T_NE=fr.F_T_EE, NE_T_EE=eye, EE_T_K=eye,
                elbow=elbow, elbow_d=elbow, elbow_c=elbow, time=float(fr.time[i]),
                control_command_success_rate=1.0,
            )
            msg = State(header=Header(seq=i, stamp=Time(sec=sec, nanosec=nsec), frame_id=""),
                        robot_mode=State.ROBOT_MODE_MOVE, current_errors=no_errors, last_motion_errors=no_errors,
                        **fields)
            writer.write(conn, int(fr.log_time_ns[i]), ts.serialize_ros1(msg, FRANKA_STATE_TYPE))
            if progress and i % 2000 == 0:
                progress(i, n)
    if progress:
        progress(n, n)
    return {m.FRANKA_TOPIC: (FRANKA_STATE_TYPE, n)}


# -- CSV and Parquet --------------------------------------------------------
def table_columns(n_joints: int = 7) -> list[str]:
    """Column names of the CSV/Parquet layout (see docs/log-formats.md)."""
    cols = ["stream", "time_s", "log_time_ns", "stamp_ns", "frame_id"]
    for prefix in ("q", "qd", "tau_J", "tau_ext"):
        unit = {"q": "rad", "qd": "rad_s", "tau_J": "Nm", "tau_ext": "Nm"}[prefix]
        cols += [f"{prefix}{j}_{unit}" for j in range(1, n_joints + 1)]
    cols += [f"force_{a}_N" for a in "xyz"] + [f"torque_{a}_Nm" for a in "xyz"]
    cols += [f"pos_{a}_m" for a in "xyz"] + [f"quat_{a}" for a in "xyzw"]
    return cols


def log_table(log: SimulatedLog, with_pose: bool = True) -> pd.DataFrame:
    """One pandas DataFrame, one row per sample of any stream, sorted by log time."""
    j, w, p = log.joints, log.wrench, log.pose
    nj = j.position.shape[1]

    def block(stream: str, s: JointStream | WrenchStream | PoseStream, frame: str,
              values: dict[str, np.ndarray]) -> pd.DataFrame:
        df = pd.DataFrame({"stream": stream, "time_s": s.time, "log_time_ns": s.log_time_ns,
                           "stamp_ns": s.stamp_ns, "frame_id": frame})
        for name, arr in values.items():
            df[name] = arr
        return df

    jcols = {}
    for prefix, unit, arr in (("q", "rad", j.position), ("qd", "rad_s", j.velocity),
                              ("tau_J", "Nm", j.effort), ("tau_ext", "Nm", j.external_torque)):
        for k in range(nj):
            jcols[f"{prefix}{k + 1}_{unit}"] = arr[:, k]
    wcols = {f"force_{a}_N": w.force[:, k] for k, a in enumerate("xyz")}
    wcols |= {f"torque_{a}_Nm": w.torque[:, k] for k, a in enumerate("xyz")}
    pcols = {f"pos_{a}_m": p.position[:, k] for k, a in enumerate("xyz")}
    pcols |= {f"quat_{a}": p.quaternion[:, k] for k, a in enumerate("xyzw")}
    parts = [block("joint", j, "", jcols), block("wrench", w, w.frame_id, wcols)]
    if with_pose:
        parts.append(block("pose", p, p.frame_id, pcols))
    df = pd.concat(parts, ignore_index=True)
    order = np.lexsort((df["stream"].map({"joint": 0, "wrench": 1, "pose": 2}).to_numpy(), df["log_time_ns"].to_numpy()))
    df = df.iloc[order].reset_index(drop=True)
    return df[[c for c in table_columns(nj) if c in df.columns]]


def _write_table(log: SimulatedLog, tmp: Path, fmt: str, csv_digits: int, with_pose: bool) -> Topics:
    df = log_table(log, with_pose)
    if fmt == "csv":
        if not 6 <= csv_digits <= 17:
            raise InputError(f"csv digits {csv_digits} must be within 6..17 (17 round-trips float64 exactly)")
        df.to_csv(tmp, index=False, float_format=f"%.{csv_digits}g", lineterminator="\n")
    else:
        table = pa.Table.from_pandas(df, preserve_index=False)
        meta = dict(table.schema.metadata or {})
        meta[b"impact.ground_truth"] = json.dumps(log.truth.as_dict()).encode()
        pq.write_table(table.replace_schema_metadata(meta), tmp, compression="zstd")
    counts = df["stream"].value_counts()
    return {s: ("rows", int(counts.get(s, 0))) for s in ("joint", "wrench", "pose") if s in counts}
