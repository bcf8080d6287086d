"""Every writer's output, read back with the ecosystem's readers, gives back the samples written."""
from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from impact.errors import InputError, OutputExistsError
from impact.logs.franka_msgs import FRANKA_STATE_MSG, ERRORS_MSG, franka_state_full_definition
from impact.logs.writers import table_columns, write_log
from impact.sim.learning import ProcedureConfig, simulate_learning
from impact.sim.pairs import SOFT_SOFT
from impact.sim.sensors import SensorConfig

REAL_FRANKA_MD5 = "431567d5df6caf4e4dd7385f25cb71ee"  # of the FrankaState in shared/real_logs/ros1_franka_state


@pytest.fixture(scope="module")
def log(robot):
    sensors = SensorConfig(pose_rate_hz=250.0, clock_offset_s=0.003, force_bias_n=(0.1, 0.2, 0.3), seed=9)
    return simulate_learning(robot, SOFT_SOFT, ProcedureConfig(duration_s=1.2), sensors)


@pytest.fixture(scope="module")
def outputs(log, tmp_path_factory):
    folder = tmp_path_factory.mktemp("logs")
    paths = {"rosbag2-mcap": folder / "bag_mcap", "rosbag2-sqlite3": folder / "bag_sqlite", "ros1": folder / "s.bag",
             "mcap": folder / "plain.mcap", "csv": folder / "t.csv", "parquet": folder / "t.parquet"}
    summaries = {fmt: write_log(log, path, fmt) for fmt, path in paths.items()}
    return paths, summaries


def _stamp_ns(header) -> int:
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def _check_ros2_messages(log, messages: dict[str, list[tuple[int, object]]]) -> None:
    j, w, p = log.joints, log.wrench, log.pose
    joints = messages["/joint_states"]
    assert len(joints) == len(j.time)
    for i, (t, msg) in enumerate(joints):
        assert t == j.log_time_ns[i] and _stamp_ns(msg.header) == j.stamp_ns[i]
        assert list(msg.name) == [f"panda_joint{k}" for k in range(1, 8)]
        assert np.array_equal(msg.position, j.position[i]) and np.array_equal(msg.velocity, j.velocity[i])
        assert np.array_equal(msg.effort, j.effort[i])
    ext = messages["/external_joint_torques"]
    assert len(ext) == len(j.time)
    assert all(np.array_equal(m.effort, j.external_torque[i]) and len(m.position) == 0 for i, (_, m) in enumerate(ext))
    wrench = messages["/ft_sensor/wrench"]
    assert len(wrench) == len(w.time)
    for i, (t, msg) in enumerate(wrench):
        assert t == w.log_time_ns[i] and _stamp_ns(msg.header) == w.stamp_ns[i] == t + 3_000_000
        assert msg.header.frame_id == "panda_link0"
        f, m = msg.wrench.force, msg.wrench.torque
        assert [f.x, f.y, f.z] == w.force[i].tolist() and [m.x, m.y, m.z] == w.torque[i].tolist()
    poses = messages["/tool_pose"]
    assert len(poses) == len(p.time)
    for i, (_, msg) in enumerate(poses):
        x, o = msg.pose.position, msg.pose.orientation
        assert [x.x, x.y, x.z] == p.position[i].tolist() and [o.x, o.y, o.z, o.w] == p.quaternion[i].tolist()


@pytest.mark.parametrize("fmt", ["rosbag2-mcap", "rosbag2-sqlite3"])
def test_rosbag2_read_back_with_rosbags(log, outputs, fmt):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore
    from ruamel.yaml import YAML

    paths, summaries = outputs
    store = get_typestore(Stores.ROS2_HUMBLE)
    messages: dict[str, list] = {}
    with Reader(paths[fmt]) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == {
            "/joint_states": "sensor_msgs/msg/JointState", "/ft_sensor/wrench": "geometry_msgs/msg/WrenchStamped",
            "/tool_pose": "geometry_msgs/msg/PoseStamped", "/external_joint_torques": "sensor_msgs/msg/JointState"}
        for conn, t, raw in reader.messages():
            messages.setdefault(conn.topic, []).append((t, store.deserialize_cdr(raw, conn.msgtype)))
    _check_ros2_messages(log, messages)
    meta = YAML(typ="safe").load((paths[fmt] / "metadata.yaml").read_text())
    truth = json.loads(meta["rosbag2_bagfile_information"]["custom_data"]["impact.ground_truth"])
    assert truth["stiffness"] == 800.0 and truth["damping"] == 12.0 and truth["sensors"]["seed"] == 9
    assert summaries[fmt].topics["/joint_states"] == ("sensor_msgs/msg/JointState", len(log.joints.time))


def test_plain_mcap_read_back_with_mcap_ros2(log, outputs):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    paths, _ = outputs
    messages: dict[str, list] = {}
    with open(paths["mcap"], "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary.statistics.message_count == 2 * len(log.joints.time) + len(log.wrench.time) + len(log.pose.time)
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        for _, channel, message, decoded in reader.iter_decoded_messages():
            assert channel.message_encoding == "cdr"
            messages.setdefault(channel.topic, []).append((message.log_time, decoded))
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    _check_ros2_messages(log, messages)
    assert json.loads(meta["impact.ground_truth"]["json"])["pair"] == "soft-soft"


def test_ros1_franka_state_read_back_with_rosbags(robot, log, outputs, shared_dir):
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag1 import Reader

    paths, _ = outputs
    real = shared_dir / "real_logs" / "franka_msgs" / "ros1_franka_ros_c11f000" / "msg"
    # Our constants are the franka_ros files, unchanged.
    assert FRANKA_STATE_MSG == (real / "FrankaState.msg").read_text()
    assert ERRORS_MSG == (real / "Errors.msg").read_text()
    with Reader(paths["ros1"]) as reader:
        (conn,) = reader.connections
        assert conn.topic == "/franka_state_controller/franka_states"
        assert conn.msgtype == "franka_msgs/msg/FrankaState"
        assert conn.digest == REAL_FRANKA_MD5
        embedded = conn.msgdef.data
    assert embedded == franka_state_full_definition()
    main, *deps = embedded.split("\n" + "=" * 80 + "\n")
    assert main.strip() == (real / "FrankaState.msg").read_text().strip()
    errors = [d for d in deps if d.startswith("MSG: franka_msgs/Errors\n")]
    assert errors[0].split("\n", 1)[1].strip() == (real / "Errors.msg").read_text().strip()
    # The real bag recorded by franka_ros embeds the same definition text.
    with Reader(shared_dir / "real_logs" / "ros1_franka_state" / "calib_0308.bag") as reader:
        real_conn = next(c for c in reader.connections if c.msgtype == "franka_msgs/msg/FrankaState")
        assert real_conn.msgdef.data == embedded and real_conn.digest == conn.digest

    error_names = [line.split()[1] for line in ERRORS_MSG.splitlines() if line.strip()]
    fr = log.franka
    with AnyReader([paths["ros1"]]) as reader:  # types built from the definition embedded in the bag
        rows = [(t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages()]
    assert len(rows) == len(fr.time)
    for i, (t, msg) in enumerate(rows):
        assert t == fr.log_time_ns[i] and _stamp_ns(msg.header) == fr.stamp_ns[i] == t + 3_000_000
        for name in ("q", "dq", "tau_J", "tau_ext_hat_filtered", "O_F_ext_hat_K", "K_F_ext_hat_K", "O_T_EE"):
            assert np.array_equal(getattr(msg, name), getattr(fr, name)[i]), name
        assert msg.time == fr.time[i] and msg.header.seq == i and msg.robot_mode == 2
        assert np.array_equal(msg.F_T_EE, fr.F_T_EE) and np.array_equal(msg.EE_T_K, np.eye(4).reshape(16))
        assert np.array_equal(msg.q_d, msg.q) and np.array_equal(msg.tau_J_d, msg.tau_J)
        assert not any(getattr(msg.current_errors, name) for name in error_names)
    # O_T_EE is column-major: its translation sits in elements 12..14 and matches FK of the logged q.
    T = rows[100][1].O_T_EE.reshape(4, 4, order="F")
    assert np.allclose(T, robot.forward_kinematics(rows[100][1].q).homogeneous, atol=1e-12)


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_tables_read_back_with_pandas(log, outputs, fmt):
    paths, _ = outputs
    # pandas < 3 (Python 3.10's): its default float converter can miss the last bit of a 17-digit value
    exact = {"float_precision": "round_trip"} if int(pd.__version__.split(".")[0]) < 3 else {}
    df = pd.read_csv(paths[fmt], **exact) if fmt == "csv" else pd.read_parquet(paths[fmt])
    assert list(df.columns) == table_columns()
    assert np.all(np.diff(df["log_time_ns"].to_numpy()) >= 0)
    j = df[df["stream"] == "joint"]
    assert len(j) == len(log.joints.time)
    assert np.array_equal(j[[f"q{k}_rad" for k in range(1, 8)]].to_numpy(), log.joints.position)
    assert np.array_equal(j[[f"qd{k}_rad_s" for k in range(1, 8)]].to_numpy(), log.joints.velocity)
    assert np.array_equal(j[[f"tau_J{k}_Nm" for k in range(1, 8)]].to_numpy(), log.joints.effort)
    assert np.array_equal(j[[f"tau_ext{k}_Nm" for k in range(1, 8)]].to_numpy(), log.joints.external_torque)
    assert np.array_equal(j["time_s"].to_numpy(), log.joints.time)
    w = df[df["stream"] == "wrench"]
    assert np.array_equal(w[["force_x_N", "force_y_N", "force_z_N"]].to_numpy(), log.wrench.force)
    assert np.array_equal(w[["torque_x_Nm", "torque_y_Nm", "torque_z_Nm"]].to_numpy(), log.wrench.torque)
    assert np.array_equal(w["stamp_ns"].to_numpy() - w["log_time_ns"].to_numpy(), np.full(len(w), 3_000_000))
    assert set(w["frame_id"]) == {"panda_link0"}
    assert w["q1_rad"].isna().all()  # other streams' columns are empty
    p = df[df["stream"] == "pose"]
    assert np.array_equal(p[["pos_x_m", "pos_y_m", "pos_z_m"]].to_numpy(), log.pose.position)
    assert np.array_equal(p[["quat_x", "quat_y", "quat_z", "quat_w"]].to_numpy(), log.pose.quaternion)


def test_csv_with_fewer_digits_is_close(log, tmp_path):
    write_log(log, tmp_path / "short.csv", "csv", csv_digits=10)
    j = pd.read_csv(tmp_path / "short.csv").query("stream == 'joint'")
    assert np.allclose(j[[f"q{k}_rad" for k in range(1, 8)]].to_numpy(), log.joints.position, rtol=1e-9, atol=0)
    with pytest.raises(InputError):
        write_log(log, tmp_path / "bad.csv", "csv", csv_digits=3)


@pytest.mark.parametrize("fmt, name", [("rosbag2-mcap", "folder"), ("ros1", "x.bag"), ("csv", "x.csv")])
def test_outputs_refuse_overwrite_and_force_replaces(log, tmp_path, fmt, name):
    target = tmp_path / name
    write_log(log, target, fmt)
    before = sorted(p.name for p in tmp_path.iterdir())
    with pytest.raises(OutputExistsError):
        write_log(log, target, fmt)
    write_log(log, target, fmt, force=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # no temporary left behind
    if target.is_dir():
        assert sorted(p.name for p in target.iterdir()) == ["folder.mcap", "metadata.yaml"]


def test_a_failing_writer_leaves_no_partial_output(log, tmp_path):
    """A log whose FrankaState arrays have the wrong size makes rosbags fail once the bag is open."""
    import dataclasses

    franka = log.franka
    broken = dataclasses.replace(log, franka=dataclasses.replace(franka, q=franka.q[:, :6]))
    with pytest.raises(Exception):
        write_log(broken, tmp_path / "broken.bag", "ros1")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(InputError):
        write_log(log, tmp_path / "x.txt", "matlab")
    assert list(tmp_path.iterdir()) == []


def test_optional_topics_can_be_left_out(log, tmp_path):
    from rosbags.highlevel import AnyReader

    s = write_log(log, tmp_path / "lean.mcap", "mcap", with_pose=False, with_external_torques=False)
    assert set(s.topics) == {"/joint_states", "/ft_sensor/wrench"}
    with AnyReader([tmp_path / "lean.mcap"]) as reader:
        assert sorted(c.topic for c in reader.connections) == ["/ft_sensor/wrench", "/joint_states"]
        assert reader.message_count == len(log.joints.time) + len(log.wrench.time)
