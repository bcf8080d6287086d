"""The whole-chunk JointState/WrenchStamped decoder against rosbags' own deserializer.

Every JointState and WrenchStamped message of every rosbags-readable sample log and
real third-party log is decoded both ways; the samples must be bit-identical, and
``extract_from_reader`` must give the same streams with and without it.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from impact.identify.readers.columnar import CHUNK, decode_joint_states, decode_wrenches
from impact.identify.readers.messages import JOINT_TYPES, WRENCH_TYPES, TopicRequest, normalize_type
from impact.identify.readers.rosbags_common import extract_from_reader, open_anyreader

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared" / "real_logs"

SAMPLE = [REPO / "sample_logs" / "foam_rosbag2_mcap", REPO / "sample_logs" / "suction_rosbag2_sqlite3",
          REPO / "sample_logs" / "suction_franka_state.bag"]
REAL = ["ros1_iiwa_joint_wrench/torque_diff.bag", "ros1_iiwa_tissue/forearm_r2.bag",
        "ros1_franka_state/calib_0308.bag", "rosbag2/test_bag_mcap", "rosbag2/test_bag_sqlite3"]


def _logs() -> list:
    cases = [pytest.param(p, id=p.name) for p in SAMPLE]
    for rel in REAL:
        cases.append(pytest.param(SHARED / rel, id=rel.split("/")[-1],
                                  marks=pytest.mark.skipif(not (SHARED / rel).exists(), reason="../shared is absent")))
    return cases


def _bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def _raw_messages(path: Path, types: frozenset[str]):
    reader = open_anyreader([path])
    try:
        conns = [c for c in reader.connections if normalize_type(c.msgtype) in types]
        ts = reader.typestore
        deser = ts.deserialize_cdr if reader.is2 else ts.deserialize_ros1
        out: dict[str, list] = {}
        if not conns:  # (an empty selection would mean every connection to rosbags)
            return out, not reader.is2
        for conn, _, raw in reader.messages(connections=conns):
            out.setdefault(conn.topic, []).append((bytes(raw), deser(raw, conn.msgtype)))
        return out, not reader.is2
    finally:
        reader.close()


@pytest.mark.parametrize("path", _logs())
def test_joint_states_bit_identical(path: Path) -> None:
    topics, ros1 = _raw_messages(path, JOINT_TYPES)
    for topic, msgs in topics.items():
        for start in range(0, len(msgs), CHUNK):
            chunk = msgs[start:start + CHUNK]
            cols = decode_joint_states([raw for raw, _ in chunk], ros1)
            if cols is None:  # not uniform: the caller deserialises, nothing to compare
                assert len({len(raw) for raw, _ in chunk}) > 1 or len({tuple(m.name) for _, m in chunk}) > 1
                continue
            stamps = [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for _, m in chunk]
            assert cols.stamp_ns.tolist() == stamps, topic
            assert cols.names == tuple(chunk[0][1].name) and cols.frame_id == chunk[0][1].header.frame_id
            for key, values in cols.values.items():
                ref = np.array([getattr(m, key) for _, m in chunk], dtype=float)
                if values is None:
                    assert ref.size == 0
                else:
                    assert np.array_equal(_bits(values), _bits(ref)), (topic, key)


@pytest.mark.parametrize("path", _logs())
def test_wrenches_bit_identical(path: Path) -> None:
    topics, ros1 = _raw_messages(path, WRENCH_TYPES)
    for topic, msgs in topics.items():
        cols = decode_wrenches([raw for raw, _ in msgs], ros1)
        assert cols is not None, f"{topic}: a WrenchStamped stream of one frame id must decode as a whole"
        stamps = [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for _, m in msgs]
        assert cols.stamp_ns.tolist() == stamps
        force = np.array([(m.wrench.force.x, m.wrench.force.y, m.wrench.force.z) for _, m in msgs])
        torque = np.array([(m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z) for _, m in msgs])
        assert np.array_equal(_bits(cols.force), _bits(force)) and np.array_equal(_bits(cols.torque), _bits(torque))
        assert cols.frame_id == msgs[0][1].header.frame_id


def _extract(path: Path, columnar: bool):
    reader = open_anyreader([path])
    try:
        return extract_from_reader(reader, TopicRequest(), None, path.name, columnar=columnar)
    finally:
        reader.close()


@pytest.mark.parametrize("path", [p for p in _logs() if "franka_state" not in p.id and "calib" not in p.id])
def test_streams_equal_with_and_without_columnar(path: Path) -> None:
    fast, plain = _extract(path, True), _extract(path, False)
    assert fast.chosen == plain.chosen and fast.messages_read == plain.messages_read
    assert plain.messages_decoded_in_chunks == 0
    assert fast.messages_decoded_in_chunks > 0, "the whole-chunk path was never taken"
    for role, stream in plain.streams.items():
        other = fast.streams[role]
        if stream is None:
            assert other is None
            continue
        for name, value in vars(stream).items():
            mine = getattr(other, name)
            if isinstance(value, np.ndarray):
                assert value.dtype == mine.dtype and np.array_equal(value, mine, equal_nan=value.dtype.kind == "f"), name
            else:
                assert value == mine, name


def test_non_uniform_chunk_falls_back() -> None:
    """A chunk whose joint names change (or is not CDR little-endian) is left to the deserializer."""
    msgs, ros1 = _raw_messages(SAMPLE[0], JOINT_TYPES)
    raws = [raw for raw, _ in next(iter(msgs.values()))[:10]]
    assert decode_joint_states(raws, ros1) is not None
    renamed = raws[:5] + [raws[5].replace(b"panda_joint1", b"panda_jointX")] + raws[6:]
    assert decode_joint_states(renamed, ros1) is None
    big_endian = [raws[0][:1] + b"\x00" + raws[0][2:]] + raws[1:]
    assert decode_joint_states(big_endian, ros1) is None
    assert decode_joint_states([raws[0][:-3]], ros1) is None  # truncated: the walker refuses it


def _extract_mcap(path: Path, scan: bool):
    storage = next(path.glob("*.mcap"))
    reader = open_anyreader([path])
    try:
        return extract_from_reader(reader, TopicRequest(), None, path.name, mcap_file=storage if scan else None)
    finally:
        reader.close()


def test_mcap_scan_equals_rosbags_storage() -> None:
    """The lean MCAP record scan gives the streams rosbags' MCAP storage layer gives."""
    path = REPO / "sample_logs" / "foam_rosbag2_mcap"
    scanned, plain = _extract_mcap(path, True), _extract_mcap(path, False)
    assert scanned.messages_read == plain.messages_read > 0
    assert scanned.scanned and not plain.scanned
    for role, stream in plain.streams.items():
        other = scanned.streams[role]
        assert (stream is None) == (other is None)
        if stream is None:
            continue
        for name, value in vars(stream).items():
            mine = getattr(other, name)
            if isinstance(value, np.ndarray):
                assert np.array_equal(value, mine, equal_nan=value.dtype.kind == "f"), name
            else:
                assert value == mine, name


def test_mcap_scan_refuses_what_it_does_not_handle(tmp_path: Path) -> None:
    from impact.identify.readers.mcap_scan import McapScan, ScanRefused

    storage = next((REPO / "sample_logs" / "foam_rosbag2_mcap").glob("*.mcap"))
    data = storage.read_bytes()
    topics = frozenset({"/joint_states"})
    assert sum(1 for _ in McapScan(storage, topics).messages()) > 0
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(ScanRefused):
        list(McapScan(cut, topics).messages())
    other = tmp_path / "other.mcap"
    other.write_bytes(b"not an mcap file at all")
    with pytest.raises(ScanRefused):
        list(McapScan(other, topics).messages())


def _irregular_mcap(tmp_path: Path) -> Path:
    """A rosbag2 MCAP whose records repeat a pattern that breaks now and then (longer joint names)."""
    from rosbags.rosbag2 import Writer
    from rosbags.rosbag2.enums import StoragePlugin
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
    Wrench, Vector3 = T["geometry_msgs/msg/Wrench"], T["geometry_msgs/msg/Vector3"]
    path = tmp_path / "irregular"
    rng = np.random.default_rng(3)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as bag:
        cj = bag.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=ts)
        cw = bag.add_connection("/wrench", "geometry_msgs/msg/WrenchStamped", typestore=ts)
        for i in range(3000):
            t = 1_000_000_000 + 1_000_000 * i
            header = Header(stamp=Time(sec=t // 10**9, nanosec=t % 10**9), frame_id="")
            names = ["a", "b"] if i % 37 else ["a", "bb"]
            js = T["sensor_msgs/msg/JointState"](header=header, name=names, position=rng.normal(size=2),
                                                 velocity=rng.normal(size=2), effort=np.zeros(0))
            bag.write(cj, t, ts.serialize_cdr(js, "sensor_msgs/msg/JointState"))
            if i % 5 != 3:  # the wrench skips some instants: the pattern breaks there too
                f = rng.normal(size=6)
                ws = T["geometry_msgs/msg/WrenchStamped"](header=header, wrench=Wrench(
                    force=Vector3(x=f[0], y=f[1], z=f[2]), torque=Vector3(x=f[3], y=f[4], z=f[5])))
                bag.write(cw, t + 1, ts.serialize_cdr(ws, "geometry_msgs/msg/WrenchStamped"))
    return path


def test_periodic_scan_finds_the_records_the_plain_walk_finds(tmp_path: Path) -> None:
    """The MCAP scan's pattern leap (whole-array record checks) gives the plain record walk's batches,
    on the sample logs and on a log whose record pattern breaks; the streams equal rosbags' own."""
    from impact.identify.readers.mcap_scan import McapScan

    irregular = _irregular_mcap(tmp_path)
    for folder in (REPO / "sample_logs" / "foam_rosbag2_mcap", irregular):
        storage = next(folder.glob("*.mcap"))
        topics = frozenset({"/joint_states", "/wrench", "/ft_sensor/wrench", "/wrench_stamped"})
        plain = list(McapScan(storage, topics, periodic=False).batches())
        leapt = list(McapScan(storage, topics, periodic=True).batches())
        assert [b.topic for b in plain] == [b.topic for b in leapt] and plain
        for a, b in zip(plain, leapt):
            for name in ("starts", "ends", "log_ns"):
                assert np.array_equal(getattr(a, name), getattr(b, name)), name
    scanned, reference = _extract_mcap(irregular, True), _extract_mcap(irregular, False)
    assert scanned.scanned and scanned.messages_read == reference.messages_read == 3000 + 2400
    for role, stream in reference.streams.items():
        if stream is None:
            assert scanned.streams[role] is None
            continue
        for name, value in vars(stream).items():
            if isinstance(value, np.ndarray):
                assert np.array_equal(value, getattr(scanned.streams[role], name), equal_nan=True), (role, name)
