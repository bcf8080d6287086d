"""`impact identify` on bad input: one clear message, exit 2, no traceback, nothing written;
and the output contract (-o TOML, --json, --plot)."""
from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs"
CSV = SAMPLES / "foam.csv"
BAG = SAMPLES / "suction_franka_state.bag"

def _bad(cli, tmp_path, *args, match: str):
    out = tmp_path / "out.toml"
    r = cli("identify", *map(str, args), "-o", str(out))
    assert r.exit_code == 2, (r.exit_code, r.stderr)
    assert "Traceback" not in r.stderr and "internal error" not in r.stderr
    assert match.lower() in r.stderr.lower(), r.stderr
    assert not out.exists()
    assert not list(tmp_path.glob(".impact-tmp-*"))
    return r.stderr


def _csv(tmp_path, name="t.csv", edit=None):
    df = pd.read_csv(CSV)
    if edit is not None:
        df = edit(df)
    path = tmp_path / name
    df.to_csv(path, index=False)
    return path


def test_outputs_toml_json_plot(cli, tmp_path):
    out, png = tmp_path / "foam.toml", tmp_path / "foam.png"
    r = cli("identify", str(CSV), "-o", str(out), "--plot", str(png), "--json", "--max-penetration", "0.04",
            "--name", "foam")
    assert r.exit_code == 0, r.stderr
    doc = json.loads(r.stdout)
    toml = tomllib.loads(out.read_text())
    assert doc["stiffness"] == toml["material"]["stiffness"] and doc["damping"] == toml["material"]["damping"]
    assert toml["material"]["name"] == "foam" and toml["material"]["max_penetration"] == 0.04
    lo, hi = toml["fit"]["stiffness_ci95"]
    assert lo < toml["material"]["stiffness"] < hi
    assert len(toml["fit"]["damping_ci95"]) == 2
    import hashlib

    assert toml["provenance"]["inputs"][0]["sha256"] == hashlib.sha256(CSV.read_bytes()).hexdigest()
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # an existing output is refused without --force, and left as it was
    before = out.read_text()
    r2 = cli("identify", str(CSV), "-o", str(out))
    assert r2.exit_code == 2 and "--force" in r2.stderr and out.read_text() == before


def test_missing_file(cli, tmp_path):
    _bad(cli, tmp_path, tmp_path / "nope.bag", match="not found")


def test_unreadable_file_and_folder(cli, tmp_path):
    junk = tmp_path / "junk.bag"
    junk.write_bytes(b"this is not a bag at all" * 10)
    _bad(cli, tmp_path, junk, match="not a valid .bag")
    folder = tmp_path / "folder"
    folder.mkdir()
    _bad(cli, tmp_path, folder, match="without metadata.yaml")


def test_truncated_and_corrupted_bags(cli, tmp_path):
    data = BAG.read_bytes()
    cut = tmp_path / "cut.bag"
    cut.write_bytes(data[: len(data) // 2])
    _bad(cli, tmp_path, cut, match="truncated")
    mcap = SAMPLES / "soft_soft.mcap"
    raw = bytearray(mcap.read_bytes())
    mid = len(raw) // 2
    raw[mid:mid + 4096] = bytes(4096)
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(raw))
    _bad(cli, tmp_path, bad, match="corrupted")


def test_empty_bag(cli, tmp_path):
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    path = tmp_path / "empty.bag"
    with Writer(path) as w:
        w.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=get_typestore(Stores.ROS1_NOETIC))
    _bad(cli, tmp_path, path, match="empty")


def test_no_usable_topics_lists_what_is_there(cli, tmp_path):
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC)
    path = tmp_path / "chat.bag"
    with Writer(path) as w:
        c = w.add_connection("/chatter", "std_msgs/msg/String", typestore=ts)
        msg = ts.types["std_msgs/msg/String"](data="hello")
        w.write(c, 1_000, ts.serialize_ros1(msg, "std_msgs/msg/String"))
    err = _bad(cli, tmp_path, path, match="no robot topics")
    assert "/chatter" in err and "std_msgs/msg/String" in err


def _renamed_bag(tmp_path: Path, rename: dict[str, str]) -> Path:
    """The sample rosbag2 rewritten with other joint names (rosbags writer)."""
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    out = tmp_path / "renamed"
    with AnyReader([SAMPLES / "suction_rosbag2_sqlite3"], default_typestore=ts) as r, Writer(out, version=9) as w:
        conns = {}
        for c in r.connections:
            if c.topic in ("/joint_states", "/ft_sensor/wrench"):
                conns[c.id] = w.add_connection(c.topic, c.msgtype, typestore=ts)
        for c, t, raw in r.messages([c for c in r.connections if c.id in conns]):
            msg = r.deserialize(raw, c.msgtype)
            if c.topic == "/joint_states":
                msg.name = [rename.get(n, n) for n in msg.name]
            w.write(conns[c.id], t, ts.serialize_cdr(msg, c.msgtype))
    return out


def test_joint_names_not_in_model_and_joint_map(cli, tmp_path):
    rename = {f"panda_joint{i}": f"arm_j{i}" for i in range(1, 8)}
    bag = _renamed_bag(tmp_path, rename)
    err = _bad(cli, tmp_path, bag, match="joint names do not match")
    assert "arm_j1" in err and "panda_joint1" in err and "--joint-map" in err
    mapping = ",".join(f"{new}={old}" for old, new in rename.items())
    r = cli("identify", str(bag), "--joint-map", mapping, "--json")
    assert r.exit_code == 0, r.stderr
    assert json.loads(r.stdout)["stiffness"] == pytest.approx(4000.0, rel=0.02)


def test_millimetre_positions(cli, tmp_path):
    def mm_joints(df):
        for i in range(1, 8):
            df[f"q{i}_rad"] *= 1000.0
        return df

    _bad(cli, tmp_path, _csv(tmp_path, "mmq.csv", mm_joints), match="millimetres")

    def mm_pose(df):
        for a in "xyz":
            df[f"pos_{a}_m"] *= 1000.0
        return df

    _bad(cli, tmp_path, _csv(tmp_path, "mmp.csv", mm_pose), "--method", "pose", match="millimetres")


def test_nan_samples_dropped_and_counted_or_refused(cli, tmp_path):
    rng = np.random.default_rng(0)

    def some_nan(share):
        def edit(df):
            rows = np.flatnonzero((df["stream"] == "wrench").to_numpy())
            bad = rng.choice(rows, int(share * len(rows)), replace=False)
            df.loc[bad, "force_z_N"] = np.nan
            df.loc[bad[: len(bad) // 2], "force_x_N"] = np.inf
            return df
        return edit

    few = _csv(tmp_path, "few.csv", some_nan(0.02))
    r = cli("identify", str(few), "--json")
    assert r.exit_code == 0, r.stderr
    doc = json.loads(r.stdout)
    wrench = [t for t in doc["fit"]["time_base"] if t["topic"] == "wrench"][0]
    n_wrench = int((pd.read_csv(CSV)["stream"] == "wrench").sum())
    assert wrench["nonfinite_dropped"] == int(0.02 * n_wrench)
    assert doc["stiffness"] == pytest.approx(1000.0, rel=0.02)
    many = _csv(tmp_path, "many.csv", some_nan(0.3))
    _bad(cli, tmp_path, many, match="NaN or infinite")


def test_too_few_contact_samples(cli, tmp_path):
    df = pd.read_csv(CSV)
    w = df[df["stream"] == "wrench"]
    onset = w["time_s"].to_numpy()[np.flatnonzero(w["force_z_N"].to_numpy() > 5.0)[0]]
    short = tmp_path / "short.csv"
    df[df["time_s"] <= onset + 0.02].to_csv(short, index=False)
    _bad(cli, tmp_path, short, match="too few contact samples")


def test_no_contact_reports_largest_force(cli, tmp_path):
    df = pd.read_csv(CSV)
    first = df["time_s"].to_numpy()[np.flatnonzero((df["stream"] == "wrench").to_numpy()
                                                   & (df["force_z_N"].to_numpy() > 2.5))[0]]
    free = tmp_path / "free.csv"
    df[df["time_s"] < first - 0.1].to_csv(free, index=False)
    _bad(cli, tmp_path, free, match="no contact found")


def test_negative_stiffness_explained(cli, tmp_path):
    _bad(cli, tmp_path, CSV, "--normal", "0,0,1", match="k = -")


def test_negative_damping_explained(cli, tmp_path):
    _bad(cli, tmp_path, CSV, "--clock-offset", "-0.03", match="clock offset")


def test_bad_option_values(cli, tmp_path):
    _bad(cli, tmp_path, CSV, "--joint-map", "nonsense", match="old=new")
    _bad(cli, tmp_path, CSV, "--method", "magic", match="--method")
    _bad(cli, tmp_path, CSV, "--normal", "1,2", match="--normal")


def test_pose_and_wrench_only_needs_no_robot_model(cli, tmp_path):
    """Option (a): a table with only tool poses and wrenches identifies without any model
    (a URDF that does not exist is never loaded)."""
    no_joints = _csv(tmp_path, "pose_only.csv", lambda df: df[df["stream"] != "joint"])
    r = cli("identify", str(no_joints), "--json", "--urdf", str(tmp_path / "no_such_robot.urdf"))
    assert r.exit_code == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["fit"]["method"] == "pose"
    assert doc["stiffness"] == pytest.approx(1000.0, rel=0.02)
    assert doc["damping"] == pytest.approx(20.0, rel=0.03)


def test_backwards_duplicate_and_gapped_stamps_are_handled_and_counted(cli, tmp_path):
    df = pd.read_csv(CSV)
    w_rows = np.flatnonzero((df["stream"] == "wrench").to_numpy())
    dup = df.iloc[w_rows[100:110]]  # ten repeated wrench samples
    j_rows = np.flatnonzero((df["stream"] == "joint").to_numpy())
    swapped = df.copy()
    for a in j_rows[200:260:20]:  # three joint samples out of order
        b = j_rows[np.searchsorted(j_rows, a) + 1]
        swapped.iloc[[a, b]] = swapped.iloc[[b, a]].to_numpy()
    t = swapped["time_s"].to_numpy()
    gap = (t > 2.0) & (t < 2.05)  # 50 ms of nothing in every stream
    edited = pd.concat([swapped[~gap], dup], ignore_index=True)
    path = tmp_path / "messy.csv"
    edited.to_csv(path, index=False)
    r = cli("identify", str(path), "--json")
    assert r.exit_code == 0, r.stderr
    doc = json.loads(r.stdout)
    tb = {x["topic"]: x for x in doc["fit"]["time_base"]}
    assert tb["wrench"]["duplicates"] == 10
    assert tb["joint"]["backwards"] >= 3
    assert tb["joint"]["gaps"] == 1 and tb["wrench"]["gaps"] == 1
    assert tb["joint"]["largest_gap_s"] == pytest.approx(0.052, abs=0.003)
    assert doc["stiffness"] == pytest.approx(1000.0, rel=0.02)
    assert any("repeated stamps" in n for n in doc["fit"]["notes"])
