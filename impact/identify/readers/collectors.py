"""Collectors: deserialised messages (or decoded chunks) of one topic into the arrays of a stream.

A collector receives deserialised messages (rosbags dataclasses or mcap_ros2 objects: both
expose the ROS field names as attributes, :mod:`impact.identify.readers.ros_types`) and stores
the fields we need into arrays preallocated for the topic's message count (grown by doubling
when a count is missing or short), so that memory is the extracted arrays and nothing per message.
"""
from __future__ import annotations

from typing import cast

import numpy as np

from impact.identify.readers import ros_types as ros
from impact.identify.readers.columnar import JointColumns, WrenchColumns
from impact.identify.readers.messages import normalize_type
from impact.identify.readers.row_buffer import RowBuffer
from impact.identify.streams import JointStream, PoseStream, Stream, WrenchStream

CHUNK = 4096  # messages gathered in Python lists before they are moved into numpy arrays


class JointCollector:
    """sensor_msgs/JointState -> JointStream."""

    def __init__(self, topic: str, msgtype: str, capacity: int, fields: tuple[str, ...] = ("position", "velocity")) -> None:
        self.topic, self.msgtype = topic, msgtype
        self.capacity = capacity
        self.fields = fields  # which of position, velocity, effort to keep (identify needs no measured torques)
        self.buf: RowBuffer | None = None
        self.names: list[str] | None = None
        self._last_names: list[str] | None = None
        self._perm: np.ndarray | None = None  # message index of each stream joint, -1 when absent
        self._identity = True
        self._fast = False  # the joints arrive in the stream's order and only position/velocity are kept
        self.frame_id = ""
        self.skipped = 0
        self._ints: list[int] = []  # pending chunk: (stamp, log) pairs and position/velocity rows
        self._rows: list[ros.FloatSeq] = []

    def _start(self, names: list[str]) -> None:
        self.names = list(names)
        n = len(names)
        shapes: dict[str, tuple[int, ...]] = {"stamp": (), "log": ()}
        shapes.update({f: (n,) for f in self.fields})
        self.buf = RowBuffer(self.capacity, shapes, {"stamp": np.int64, "log": np.int64})

    def _remap(self, names: list[str]) -> None:
        assert self.names is not None
        self._flush()
        index = {name: i for i, name in enumerate(names)}
        self._perm = np.array([index.get(name, -1) for name in self.names], dtype=int)
        self._identity = list(names) == self.names
        self._last_names = list(names)
        self._fast = self._identity and self.fields == ("position", "velocity")

    def add(self, msg: ros.JointState, log_ns: int) -> None:
        names = msg.name
        if names != self._last_names:
            if self.buf is None:
                if not names:
                    self.skipped += 1
                    return
                self._start(list(names))
                self.frame_id = msg.header.frame_id
            self._remap(list(names))
        st = msg.header.stamp
        n = len(names)
        if self._fast:
            pos, vel = msg.position, msg.velocity
            if len(pos) == n and len(vel) == n:
                self._ints.extend((st.sec * 1_000_000_000 + st.nanosec, log_ns))
                self._rows.append(pos)
                self._rows.append(vel)
                if len(self._ints) >= 2 * CHUNK:
                    self._flush()
                return
        buf = self.buf
        assert buf is not None and self._perm is not None
        if not self._identity and np.all(self._perm < 0):
            self.skipped += 1  # another joint group published on the same topic
            return
        self._flush()
        if buf.n == buf.cap:
            buf.grow()
        i = buf.n
        a = buf.arrays
        a["stamp"][i] = st.sec * 1_000_000_000 + st.nanosec
        a["log"][i] = log_ns
        for key in self.fields:
            values = getattr(msg, key)
            if len(values) != n:
                continue  # left NaN: the message does not carry this field
            if self._identity:
                a[key][i] = values
            else:
                values = np.asarray(values, dtype=float)
                ok = self._perm >= 0
                a[key][i, ok] = values[self._perm[ok]]
        buf.n = i + 1

    def add_columns(self, columns: JointColumns, log_ns: np.ndarray) -> bool:
        """A decoded chunk (see readers.columnar), in the stream's joint order; False: use :meth:`add`."""
        names = list(columns.names)
        if not names:
            return False
        if self.buf is None:
            self._start(names)
            self.frame_id = columns.frame_id
        if names != self._last_names:
            self._remap(names)
        n = len(names)
        kept = {key: columns.values[key] for key in self.fields}
        if not self._identity or any(v is not None and v.shape[1] != n for v in kept.values()):
            return False
        self._flush()
        assert self.buf is not None
        k = len(log_ns)
        i = self.buf.reserve(k, columns.stamp_ns, log_ns)
        for key, values in kept.items():
            if values is not None:
                self.buf.arrays[key][i:i + k] = values
        return True

    def _flush(self) -> None:
        """Move the pending chunk (rows of position and velocity) into the arrays."""
        k = len(self._ints) // 2
        if not k or self.buf is None:
            return
        ints = np.array(self._ints, dtype=np.int64).reshape(k, 2)
        rows = np.array(self._rows, dtype=float).reshape(k, 2, -1)
        i = self.buf.reserve(k, ints[:, 0], ints[:, 1])
        a = self.buf.arrays
        a["position"][i:i + k], a["velocity"][i:i + k] = rows[:, 0], rows[:, 1]
        self._ints.clear()
        self._rows.clear()

    def finish(self) -> JointStream | None:
        self._flush()
        if self.buf is None or self.buf.n == 0:
            return None
        a = self.buf.trimmed()

        def kept(key: str) -> np.ndarray | None:
            return a[key] if key in a and np.isfinite(a[key]).any() else None

        vel, eff = kept("velocity"), kept("effort")
        if "position" not in a:
            a["position"] = np.full((self.buf.n, len(self.names or ())), np.nan)
        return JointStream(self.topic, self.msgtype, a["stamp"], a["log"], self.frame_id, True,
                           names=tuple(self.names or ()), position=a["position"], velocity=vel, effort=eff)


class WrenchCollector:
    """geometry_msgs/WrenchStamped -> WrenchStream."""

    def __init__(self, topic: str, msgtype: str, capacity: int) -> None:
        self.topic, self.msgtype = topic, msgtype
        self.buf = RowBuffer(capacity, {"stamp": (), "log": (), "force": (3,), "torque": (3,)},
                           {"stamp": np.int64, "log": np.int64})
        self.frame_id: str | None = None
        self._ints: list[int] = []  # a chunk of (stamp, log) pairs, moved into the arrays every CHUNK messages
        self._floats: list[float] = []

    def add(self, msg: ros.WrenchStamped, log_ns: int) -> None:
        st = msg.header.stamp
        self._ints.extend((st.sec * 1_000_000_000 + st.nanosec, log_ns))
        w = msg.wrench
        f, t = w.force, w.torque
        self._floats.extend((f.x, f.y, f.z, t.x, t.y, t.z))
        if len(self._ints) >= 2 * CHUNK:
            self._flush()
        if self.frame_id is None:
            self.frame_id = msg.header.frame_id

    def add_columns(self, columns: WrenchColumns, log_ns: np.ndarray) -> bool:
        """A decoded chunk (see readers.columnar)."""
        self._flush()
        k = len(log_ns)
        i = self.buf.reserve(k, columns.stamp_ns, log_ns)
        a = self.buf.arrays
        a["force"][i:i + k], a["torque"][i:i + k] = columns.force, columns.torque
        if self.frame_id is None:
            self.frame_id = columns.frame_id
        return True

    def _flush(self) -> None:
        k = len(self._ints) // 2
        if not k:
            return
        ints = np.array(self._ints, dtype=np.int64).reshape(k, 2)
        floats = np.array(self._floats, dtype=float).reshape(k, 6)
        i = self.buf.reserve(k, ints[:, 0], ints[:, 1])
        a = self.buf.arrays
        a["force"][i:i + k], a["torque"][i:i + k] = floats[:, :3], floats[:, 3:]
        self._ints.clear()
        self._floats.clear()

    def finish(self) -> WrenchStream | None:
        self._flush()
        if self.buf.n == 0:
            return None
        a = self.buf.trimmed()
        return WrenchStream(self.topic, self.msgtype, a["stamp"], a["log"], self.frame_id or "", True,
                            force=a["force"], torque=a["torque"])


class PoseCollector:
    """geometry_msgs/PoseStamped or TransformStamped -> PoseStream."""

    def __init__(self, topic: str, msgtype: str, capacity: int) -> None:
        self.topic, self.msgtype = topic, msgtype
        self.is_transform = normalize_type(msgtype).endswith("TransformStamped")
        self.buf = RowBuffer(capacity, {"stamp": (), "log": (), "position": (3,), "orientation": (4,)},
                           {"stamp": np.int64, "log": np.int64})
        self.frame_id: str | None = None
        self.child = ""

    def add(self, msg: ros.PoseStamped | ros.TransformStamped, log_ns: int) -> None:
        i = self.buf.next_row(msg.header, log_ns)
        if self.is_transform:  # the message type name says which of the two it is
            tr = cast(ros.TransformStamped, msg).transform
            p, o = tr.translation, tr.rotation
        else:
            pose = cast(ros.PoseStamped, msg).pose
            p, o = pose.position, pose.orientation
        a = self.buf.arrays
        a["position"][i] = (p.x, p.y, p.z)
        a["orientation"][i] = (o.x, o.y, o.z, o.w)
        if self.frame_id is None:
            self.frame_id = msg.header.frame_id
            self.child = getattr(msg, "child_frame_id", "")

    def finish(self) -> PoseStream | None:
        if self.buf.n == 0:
            return None
        a = self.buf.trimmed()
        return PoseStream(self.topic, self.msgtype, a["stamp"], a["log"], self.frame_id or "", True,
                          position=a["position"], orientation=a["orientation"], child_frame_id=self.child)


FRANKA_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))


class FrankaStateCollector:
    """franka_msgs FrankaState (ROS 1) or FrankaRobotState (ROS 2) -> joints, wrench, pose.

    ROS 1: ``q``, ``dq``, ``tau_J``, ``tau_ext_hat_filtered``, ``O_F_ext_hat_K``
    (base frame) and ``O_T_EE`` (column-major 4x4). ROS 2 nests the same data in
    ``measured_joint_state``, ``tau_ext_hat_filtered``, ``o_f_ext_hat_k`` and ``o_t_ee``.
    """

    def __init__(self, topic: str, msgtype: str, capacity: int) -> None:
        self.topic, self.msgtype = topic, msgtype
        self.ros2 = normalize_type(msgtype).endswith("FrankaRobotState")
        self.buf = RowBuffer(
            capacity,
            {"stamp": (), "log": (), "q": (7,), "dq": (7,), "tau": (7,), "tau_ext": (7,), "force": (3,),
             "torque": (3,), "position": (3,), "orientation": (4,), "rotation": (3, 3)},
            {"stamp": np.int64, "log": np.int64},
        )
        self.names: tuple[str, ...] = FRANKA_JOINTS

    def add(self, msg: ros.FrankaRobotState | ros.FrankaState, log_ns: int) -> None:
        i = self.buf.next_row(msg.header, log_ns)
        if self.ros2:  # the message type name says which of the two it is
            self._add_ros2(cast(ros.FrankaRobotState, msg), i)
        else:
            self._add_ros1(cast(ros.FrankaState, msg), i)

    def _add_ros2(self, m: ros.FrankaRobotState, i: int) -> None:
        a = self.buf.arrays
        js = m.measured_joint_state
        if i == 0 and len(js.name) == 7:
            self.names = tuple(js.name)
        a["q"][i] = js.position
        a["dq"][i] = js.velocity
        if len(js.effort) == 7:
            a["tau"][i] = js.effort
        te = m.tau_ext_hat_filtered.effort
        if len(te) == 7:
            a["tau_ext"][i] = te
        w = m.o_f_ext_hat_k.wrench
        a["force"][i] = (w.force.x, w.force.y, w.force.z)
        a["torque"][i] = (w.torque.x, w.torque.y, w.torque.z)
        pose = m.o_t_ee.pose
        a["position"][i] = (pose.position.x, pose.position.y, pose.position.z)
        o = pose.orientation
        a["orientation"][i] = (o.x, o.y, o.z, o.w)

    def _add_ros1(self, m: ros.FrankaState, i: int) -> None:
        a = self.buf.arrays
        a["q"][i] = m.q
        a["dq"][i] = m.dq
        a["tau"][i] = m.tau_J
        a["tau_ext"][i] = m.tau_ext_hat_filtered
        wrench = m.O_F_ext_hat_K
        a["force"][i] = wrench[:3]
        a["torque"][i] = wrench[3:6]
        T = np.asarray(m.O_T_EE, dtype=float).reshape(4, 4, order="F")
        a["position"][i] = T[:3, 3]
        a["rotation"][i] = T[:3, :3]

    def finish(self) -> tuple[JointStream, WrenchStream, PoseStream] | None:
        if self.buf.n == 0:
            return None
        a = self.buf.trimmed()
        orientation = a["orientation"]
        if not self.ros2:
            from scipy.spatial.transform import Rotation  # lazy: ~0.1-0.25 s to import; only ROS 1 Franka states

            orientation = Rotation.from_matrix(a["rotation"]).as_quat()  # x, y, z, w
        common = (self.topic, self.msgtype, a["stamp"], a["log"])
        tau = a["tau"] if np.isfinite(a["tau"]).any() else None
        tau_ext = a["tau_ext"] if np.isfinite(a["tau_ext"]).any() else None
        joints = JointStream(*common, names=self.names, position=a["q"], velocity=a["dq"], effort=tau,
                             external_torque=tau_ext)
        wrench = WrenchStream(*common, frame_id="O (base)", force=a["force"], torque=a["torque"], in_base_frame=True)
        pose = PoseStream(*common, frame_id="O (base)", position=a["position"], orientation=orientation,
                          child_frame_id="EE")
        return joints, wrench, pose


Collector = JointCollector | WrenchCollector | PoseCollector | FrankaStateCollector
COLLECTORS = {"joint": JointCollector, "wrench": WrenchCollector, "pose": PoseCollector, "state": FrankaStateCollector,
              "torque": JointCollector}


def make_collectors(chosen: dict[str, str], available: dict[str, str], counts: dict[str, int]) -> dict[str, Collector]:
    """One collector per chosen topic (a topic chosen for two roles is collected once)."""
    by_topic: dict[str, Collector] = {}
    for role, topic in chosen.items():
        if topic in by_topic:
            continue
        capacity = counts.get(topic, 0) or 1024
        if role == "torque":
            by_topic[topic] = JointCollector(topic, available[topic], capacity, fields=("effort",))
        else:
            by_topic[topic] = COLLECTORS[role](topic, available[topic], capacity)
    return by_topic


def assemble(chosen: dict[str, str], collectors: dict[str, Collector]) -> dict[str, Stream | None]:
    """Streams by role from the filled collectors; separate topics override a FrankaState's parts."""
    out: dict[str, Stream | None] = {"joints": None, "wrench": None, "pose": None}
    state = collectors.get(chosen.get("state", ""))
    if isinstance(state, FrankaStateCollector):
        parts = state.finish()
        if parts is not None:
            out["joints"], out["wrench"], out["pose"] = parts
    for role, key in (("joint", "joints"), ("wrench", "wrench"), ("pose", "pose")):
        col = collectors.get(chosen.get(role, ""))
        if col is not None and not isinstance(col, FrankaStateCollector):
            stream = col.finish()
            if stream is not None:
                out[key] = stream
    joints = out["joints"]
    torque = collectors.get(chosen.get("torque", ""))
    if isinstance(torque, JointCollector) and isinstance(joints, JointStream):
        ext = torque.finish()
        if ext is not None and ext.effort is not None and set(ext.names) >= set(joints.names):
            cols = [list(ext.names).index(n) for n in joints.names]
            # same instants as the joint states: match each joint sample to the nearest torque sample
            order = np.argsort(ext.log_ns, kind="stable")
            lt = ext.log_ns[order]
            idx = np.clip(np.searchsorted(lt, joints.log_ns), 1, len(lt) - 1)
            nearer = np.where(np.abs(lt[idx - 1] - joints.log_ns) <= np.abs(lt[idx] - joints.log_ns), idx - 1, idx)
            tau = ext.effort[order][nearer][:, cols]
            far = np.abs(lt[nearer] - joints.log_ns) > 2_000_000  # more than 2 ms away: no torque sample
            tau[far] = np.nan
            joints.external_torque = tau
    return out
