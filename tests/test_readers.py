"""Readers on logs other software wrote (shared/real_logs) and on the traps of the formats:
rosbag2 QoS mismatch, MCAP summaries without schemas, split bags, compression."""
from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from impact.errors import LogError
from impact.identify.readers import NoRobotTopics, TopicRequest, detect_format, read_log

SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs"


def _independent_ros1(path: Path, topic: str):
    """Messages of one topic, deserialised by rosbags with the bag's own definitions."""
    from rosbags.highlevel import AnyReader

    with AnyReader([path]) as r:
        conns = [c for c in r.connections if c.topic == topic]
        return [(t, r.deserialize(raw, c.msgtype)) for c, t, raw in r.messages(conns)]


# -- real third-party logs ------------------------------------------------
def test_real_franka_state_bag(shared_dir):
    path = shared_dir / "real_logs/ros1_franka_state/calib_0308.bag"
    log = read_log([path])
    assert log.format == "ros1" and log.topics == {"state": "/franka_state_controller/franka_states"}
    ref = _independent_ros1(path, "/franka_state_controller/franka_states")
    assert len(log.joints) == len(ref) == 23
    assert log.joints.names == tuple(f"panda_joint{i}" for i in range(1, 8))
    np.testing.assert_array_equal(log.joints.position, [m.q for _, m in ref])
    np.testing.assert_array_equal(log.joints.external_torque, [m.tau_ext_hat_filtered for _, m in ref])
    np.testing.assert_array_equal(log.wrench.force, [m.O_F_ext_hat_K[:3] for _, m in ref])
    # O_T_EE is column-major: the translation is elements 12..14
    np.testing.assert_array_equal(log.pose.position, [m.O_T_EE[12:15] for _, m in ref])
    ahead = (log.joints.stamp_ns - log.joints.log_ns) * 1e-9
    assert 0.4 < ahead.min() and ahead.max() < 1.7  # header stamps run ahead of the log time


def test_real_iiwa_bag(shared_dir):
    path = shared_dir / "real_logs/ros1_iiwa_joint_wrench/torque_diff.bag"
    log = read_log([path])
    assert (len(log.joints), len(log.wrench)) == (5563, 1177)
    assert log.joints.names[0] == "iiwa_joint_1" and log.wrench.frame_id == "iiwa_link_ee"
    ref = _independent_ros1(path, "/cartesian_wrench_tool")
    np.testing.assert_array_equal(log.wrench.force[:, 2], [m.wrench.force.z for _, m in ref])


@pytest.mark.parametrize("where", ["test_bag_sqlite3", "test_bag_mcap", "test_bag_sqlite3/test_bag_sqlite3.db3",
                                   "test_bag_mcap/test_bag_mcap.mcap"])
def test_real_rosbag2_folders_and_storage_files(shared_dir, where):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    log = read_log([shared_dir / "real_logs/rosbag2" / where])
    assert log.format == "rosbag2"
    assert len(log.available) == 94
    # independent decode of the MCAP twin with mcap + mcap_ros2
    with (shared_dir / "real_logs/rosbag2/test_bag_mcap/test_bag_mcap.mcap").open("rb") as f:
        msgs = [m for _, _, _, m in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
            topics=["/test/sensor_msgs/joint_state", "/test/geometry_msgs/wrench_stamped"])]
    joints = [m for m in msgs if hasattr(m, "position")]
    wrenches = [m for m in msgs if hasattr(m, "wrench")]
    np.testing.assert_array_equal(log.joints.position, [m.position for m in joints])
    np.testing.assert_array_equal(log.wrench.force, [[m.wrench.force.x, m.wrench.force.y, m.wrench.force.z]
                                                     for m in wrenches])


@pytest.mark.parametrize("folder,total", [("assembled_file_compression", 775), ("assembled_message_compression", 1127)])
def test_real_zstd_split_bags_open_and_say_no_robot_topics(shared_dir, folder, total):
    with pytest.raises(NoRobotTopics) as info:
        read_log([shared_dir / "real_logs/rosbag2" / folder])
    assert "/rosout" in str(info.value) and "/topic" in str(info.value)
    assert sum(int(x.split(", ")[1].split()[0]) for x in str(info.value).split("(")[2:]) == total


def test_real_logs_identify_fits_or_says_why(shared_dir, cli):
    base = shared_dir / "real_logs"
    expect = {
        "ros1_franka_state/calib_0308.bag": "no contact found",
        "ros1_iiwa_joint_wrench/torque_diff.bag": "joint names do not match",
        "rosbag2/test_bag_sqlite3": "do not overlap in time",
        "rosbag2/test_bag_mcap": "do not overlap in time",
        "rosbag2/assembled_file_compression": "no robot topics",
        "rosbag2/assembled_message_compression": "no robot topics",
    }
    for rel, why in expect.items():
        r = cli("identify", str(base / rel))
        assert r.exit_code == 2 and why in r.stderr, (rel, r.stderr)
        assert "Traceback" not in r.stderr
    r = cli("identify", str(base / "ros1_franka_state/calib_0308.bag"))
    assert "largest force seen" in r.stderr


# -- traps ----------------------------------------------------------------
def test_rosbag2_qos_mismatch_reads_storage_directly(tmp_path):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    bag = tmp_path / "qos"
    shutil.copytree(SAMPLES / "suction_rosbag2_sqlite3", bag)
    meta = bag / "metadata.yaml"
    qos = ("offered_qos_profiles:\n      - history: keep_last\n        depth: 10\n        reliability: reliable\n"
           "        durability: volatile\n        deadline: {sec: 2147483647, nsec: 4294967295}\n"
           "        lifespan: {sec: 2147483647, nsec: 4294967295}\n        liveliness: automatic\n"
           "        liveliness_lease_duration: {sec: 2147483647, nsec: 4294967295}\n"
           "        avoid_ros_namespace_conventions: false")
    meta.write_text(meta.read_text().replace("offered_qos_profiles: []", qos))
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as r:
        assert r.message_count > 0 and sum(1 for _ in r.messages()) == 0  # the trap
    log = read_log([bag])
    good = read_log([SAMPLES / "suction_rosbag2_sqlite3"])
    assert "read the storage files directly" in log.notes[0]
    np.testing.assert_array_equal(log.joints.position, good.joints.position)
    np.testing.assert_array_equal(log.wrench.force, good.wrench.force)


def _write_mcap_without_repeated_schemas(path: Path, n: int = 50) -> np.ndarray:
    from mcap.writer import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    text, _ = ts.generate_msgdef("geometry_msgs/msg/WrenchStamped", ros_version=2)
    forces = np.arange(3 * n, dtype=float).reshape(n, 3)
    T = ts.types
    with path.open("wb") as f:
        w = Writer(f, repeat_schemas=False, repeat_channels=False)
        w.start(profile="ros2")
        sid = w.register_schema("geometry_msgs/msg/WrenchStamped", "ros2msg", text.encode())
        cid = w.register_channel("/wrench", "cdr", sid)
        for i, fx in enumerate(forces):
            msg = T["geometry_msgs/msg/WrenchStamped"](
                header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=1, nanosec=i * 1000),
                                                frame_id="ft"),
                wrench=T["geometry_msgs/msg/Wrench"](force=T["geometry_msgs/msg/Vector3"](x=fx[0], y=fx[1], z=fx[2]),
                                                     torque=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)))
            w.add_message(cid, log_time=10 + i, data=bytes(ts.serialize_cdr(msg, "geometry_msgs/msg/WrenchStamped")),
                          publish_time=10 + i)
        w.finish()
    return forces


def test_mcap_incomplete_summary_falls_back_to_non_seeking_reader(tmp_path):
    from mcap.reader import make_reader

    path = tmp_path / "partial.mcap"
    forces = _write_mcap_without_repeated_schemas(path)
    with path.open("rb") as f, pytest.raises(KeyError):
        list(make_reader(f).iter_messages())  # the trap
    log = read_log([path])
    assert log.format == "mcap" and any("non-seeking" in n for n in log.notes)
    np.testing.assert_array_equal(log.wrench.force, forces)
    assert log.wrench.frame_id == "ft"


def test_split_ros1_bags_with_bz2_and_lz4_form_one_data_set(tmp_path):
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag1 import Writer

    parts = [tmp_path / "exp_0.bag", tmp_path / "exp_1.bag"]
    with AnyReader([SAMPLES / "suction_franka_state.bag"]) as r:
        conn = r.connections[0]
        msgs = list(r.messages())
    half = len(msgs) // 2
    for path, chunk, fmt in ((parts[0], msgs[:half], Writer.CompressionFormat.BZ2),
                             (parts[1], msgs[half:], Writer.CompressionFormat.LZ4)):
        w = Writer(path)
        w.set_compression(fmt)
        with w:
            c = w.add_connection(conn.topic, conn.msgtype, msgdef=conn.msgdef.data, md5sum=conn.digest)
            for _, t, raw in chunk:
                w.write(c, t, raw)
    whole = read_log([SAMPLES / "suction_franka_state.bag"])
    split = read_log(parts)
    assert [s.path for s in split.sources] == parts and len(split.joints) == len(msgs)
    np.testing.assert_array_equal(split.joints.position, whole.joints.position)
    np.testing.assert_array_equal(split.pose.position, whole.pose.position)


@pytest.mark.parametrize("mode", ["FILE", "MESSAGE"])
def test_rosbag2_zstd_compression_round_trip(tmp_path, mode):
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import Writer
    from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    out = tmp_path / f"zstd_{mode.lower()}"
    src = SAMPLES / "foam_rosbag2_mcap"
    w = Writer(out, version=8)
    w.set_compression(getattr(CompressionMode, mode), CompressionFormat.ZSTD)
    with AnyReader([src], default_typestore=ts) as r, w:
        conns = {c.id: w.add_connection(c.topic, c.msgtype, typestore=ts) for c in r.connections}
        for c, t, raw in r.messages():
            w.write(conns[c.id], t, raw)
    a, b = read_log([out]), read_log([src])
    np.testing.assert_array_equal(a.joints.position, b.joints.position)
    np.testing.assert_array_equal(a.joints.external_torque, b.joints.external_torque)
    np.testing.assert_array_equal(a.wrench.force, b.wrench.force)


def test_topics_given_and_wrong_topics(tmp_path):
    log = read_log([SAMPLES / "foam_rosbag2_mcap"], TopicRequest(joint="/joint_states", wrench="/ft_sensor/wrench"))
    assert log.topics["joint"] == "/joint_states" and "torque" in log.topics
    with pytest.raises(LogError, match="no such topic"):
        read_log([SAMPLES / "foam_rosbag2_mcap"], TopicRequest(wrench="/nope"))
    with pytest.raises(LogError, match="holds sensor_msgs/msg/JointState"):
        read_log([SAMPLES / "foam_rosbag2_mcap"], TopicRequest(wrench="/joint_states"))


def test_formats_detected(tmp_path):
    assert detect_format(SAMPLES / "foam.csv") == "csv"
    assert detect_format(SAMPLES / "soft_soft.parquet") == "parquet"
    assert detect_format(SAMPLES / "soft_soft.mcap") == "mcap"
    assert detect_format(SAMPLES / "suction_franka_state.bag") == "ros1"
    assert detect_format(SAMPLES / "foam_rosbag2_mcap") == "rosbag2"
    empty = tmp_path / "e.bag"
    empty.write_bytes(b"")
    with pytest.raises(LogError, match="empty"):
        detect_format(empty)


def _default_msg(ts, typename: str):
    """A message of ``typename`` with every field zero/empty (rosbags classes)."""
    import numpy as np

    from rosbags.typesys.base import Nodetype

    cls = ts.types[typename]
    values = {}
    for name, (kind, desc) in ts.fielddefs[typename][1]:
        if kind == Nodetype.NAME:
            values[name] = _default_msg(ts, desc)
        elif kind == Nodetype.BASE:
            values[name] = "" if desc[0] == "string" else (False if desc[0] == "bool" else 0)
        else:
            (sub_kind, sub_desc), size = desc
            if sub_kind == Nodetype.BASE and sub_desc[0] != "string":
                values[name] = np.zeros(size if kind == Nodetype.ARRAY else 0,
                                        dtype=np.uint8 if sub_desc[0] in ("uint8", "bool") else float)
            elif sub_kind == Nodetype.NAME:
                values[name] = [_default_msg(ts, sub_desc) for _ in range(size if kind == Nodetype.ARRAY else 0)]
            else:
                values[name] = [""] * (size if kind == Nodetype.ARRAY else 0)
    return cls(**values)


def test_ros2_franka_robot_state_with_its_own_definition(shared_dir, tmp_path, robot):
    """The ROS 1 FrankaState sample rewritten as franka_ros2 FrankaRobotState (definition from
    shared/real_logs/franka_msgs, embedded in the MCAP storage) identifies the same material."""
    from rosbags.rosbag2 import Writer
    from rosbags.rosbag2.enums import StoragePlugin
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    from impact.identify.pipeline import IdentifyOptions, identify_log

    folder = next((shared_dir / "real_logs/franka_msgs").glob("ros2_*")) / "msg"
    ts = get_typestore(Stores.ROS2_HUMBLE)
    types = {}
    for f in folder.glob("*.msg"):
        types.update(get_types_from_msg(f.read_text(), f"franka_msgs/msg/{f.stem}"))
    ts.register(types)
    ros1 = read_log([SAMPLES / "suction_franka_state.bag"])
    j, w, p = ros1.joints, ros1.wrench, ros1.pose
    out = tmp_path / "franka2"
    name = "franka_msgs/msg/FrankaRobotState"
    with Writer(out, version=9, storage_plugin=StoragePlugin.MCAP) as bag:
        conn = bag.add_connection("/franka_robot_state_broadcaster/robot_state", name, typestore=ts)
        for i in range(len(j)):
            m = _default_msg(ts, name)
            s = int(j.stamp_ns[i])
            m.header.stamp.sec, m.header.stamp.nanosec = s // 10**9, s % 10**9
            m.measured_joint_state.name = list(j.names)
            m.measured_joint_state.position = j.position[i].copy()
            m.measured_joint_state.velocity = j.velocity[i].copy()
            m.measured_joint_state.effort = j.effort[i].copy()
            m.tau_ext_hat_filtered.effort = j.external_torque[i].copy()
            fv = m.o_f_ext_hat_k.wrench.force
            fv.x, fv.y, fv.z = (float(v) for v in w.force[i])
            pos, quat = m.o_t_ee.pose.position, m.o_t_ee.pose.orientation
            pos.x, pos.y, pos.z = (float(v) for v in p.position[i])
            quat.x, quat.y, quat.z, quat.w = (float(v) for v in p.orientation[i])
            bag.write(conn, int(j.log_ns[i]), ts.serialize_cdr(m, name))
    ros2 = read_log([out])
    assert ros2.topics == {"state": "/franka_robot_state_broadcaster/robot_state"}
    np.testing.assert_array_equal(ros2.joints.position, j.position)
    np.testing.assert_array_equal(ros2.joints.external_torque, j.external_torque)
    np.testing.assert_array_equal(ros2.wrench.force, w.force)
    a = identify_log(ros1, lambda: robot, IdentifyOptions())
    b = identify_log(ros2, lambda: robot, IdentifyOptions())
    assert b.stiffness == pytest.approx(a.stiffness, rel=1e-9) and b.damping == pytest.approx(a.damping, rel=1e-9)
    assert b.stiffness == pytest.approx(4000.0, rel=0.02)
