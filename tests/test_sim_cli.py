"""`impact simulate logs` and `impact logs info` through the real entry point."""
from __future__ import annotations

import json

import pandas as pd


def test_logs_then_info_json(cli, tmp_path):
    out = tmp_path / "foam.parquet"
    args = ["simulate", "logs", "--pair", "custom", "--stiffness", "1500", "--damping", "8", "--format", "parquet",
            "-o", str(out), "--duration", "0.8", "--seed", "3", "--force-bias", "0,0,2", "--json"]
    r = cli(*args)
    assert r.exit_code == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["ground_truth"]["stiffness"] == 1500.0 and summary["ground_truth"]["damping"] == 8.0
    assert summary["ground_truth"]["sensors"]["force_bias_n"] == [0.0, 0.0, 2.0]
    df = pd.read_parquet(out)  # independent count
    assert summary["topics"]["joint"]["count"] == int((df["stream"] == "joint").sum()) == 800
    assert summary["topics"]["wrench"]["count"] == int((df["stream"] == "wrench").sum()) == 400

    info = cli("logs", "info", str(out), "--json")
    assert info.exit_code == 0, info.stderr
    data = json.loads(info.stdout)
    rates = {t["name"]: t["rate_hz"] for t in data["topics"]}
    assert abs(rates["joint"] - 1000.0) < 1e-6 and abs(rates["wrench"] - 500.0) < 1e-6 and abs(rates["pose"] - 100) < 1e-6
    assert abs(data["duration_s"] - 0.799) < 1e-9

    # The same output again: refused without --force (exit 2, one line, no traceback), then replaced with it.
    again = cli(*args)
    assert again.exit_code == 2 and "--force" in again.stderr and "Traceback" not in again.stderr
    assert cli(*args, "--force").exit_code == 0


def test_human_output_of_info_on_a_rosbag2_folder(cli, tmp_path):
    out = tmp_path / "bag"
    r = cli("simulate", "logs", "--pair", "suction", "-o", str(out), "--duration", "0.5", "--joint-rate", "500")
    assert r.exit_code == 0, r.stderr
    assert "k = 4000 N/m" in r.stderr
    info = cli("logs", "info", str(out / "metadata.yaml"))  # the folder, or its metadata file
    assert info.exit_code == 0
    assert "/joint_states" in info.stdout and "500.0" in info.stdout


def test_bad_input_gives_one_clear_error(cli, tmp_path):
    missing = cli("logs", "info", str(tmp_path / "nope.mcap"))
    assert missing.exit_code == 2 and "not found" in missing.stderr
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"\x89MCAP0\r\n" + b"garbage" * 10)
    bad = cli("logs", "info", str(junk))
    assert bad.exit_code == 2 and "cannot read" in bad.stderr and "Traceback" not in bad.stderr
    unknown = tmp_path / "x.txt"
    unknown.write_text("1,2,3")
    assert "cannot tell the format" in cli("logs", "info", str(unknown)).stderr
    custom = cli("simulate", "logs", "--pair", "custom", "-o", str(tmp_path / "c.csv"), "--format", "csv")
    assert custom.exit_code == 2 and "--stiffness" in custom.stderr
    fmt = cli("simulate", "logs", "-o", str(tmp_path / "c.x"), "--format", "hdf5")
    assert fmt.exit_code == 2 and "rosbag2-mcap" in fmt.stderr
    rate = cli("simulate", "logs", "-o", str(tmp_path / "r.csv"), "--format", "csv", "--force-rate", "300",
               "--duration", "0.2")
    assert rate.exit_code == 2 and "divide" in rate.stderr
    bias = cli("simulate", "logs", "-o", str(tmp_path / "b.csv"), "--format", "csv", "--force-bias", "1,2")
    assert bias.exit_code == 2 and "--force-bias" in bias.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["junk.mcap", "x.txt"]  # nothing partial written


def test_info_on_third_party_logs(cli, shared_dir):
    """Logs that impact did not write: a real KUKA ROS 1 bag and a compressed rosbag2 without definitions."""
    r = cli("logs", "info", str(shared_dir / "real_logs/ros1_iiwa_joint_wrench/torque_diff.bag"), "--json")
    assert r.exit_code == 0, r.stderr
    topics = {t["name"]: t for t in json.loads(r.stdout)["topics"]}
    assert topics["/iiwa/joint_states"]["count"] == 5563 and topics["/cartesian_wrench_tool"]["count"] == 1177
    assert topics["/iiwa/joint_states"]["type"] == "sensor_msgs/msg/JointState"
    assert 150 < topics["/iiwa/joint_states"]["rate_hz"] < 250  # ~200 Hz
    compressed = cli("logs", "info", str(shared_dir / "real_logs/rosbag2/assembled_file_compression"), "--json")
    assert compressed.exit_code == 0, compressed.stderr
    assert json.loads(compressed.stdout)["format"] == "rosbag2-sqlite3"
