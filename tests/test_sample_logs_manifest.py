"""The committed sample logs: manifest entries match the files; sizes; regeneration is deterministic."""
from __future__ import annotations

import json
import shlex
import tomllib
from collections import Counter
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from conftest import SAMPLE_LOGS

MANIFEST = SAMPLE_LOGS / "manifest.toml"
MB = 1_000_000


def _manifest() -> list[dict]:
    return tomllib.loads(MANIFEST.read_text())["logs"]


def _size(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file()) if path.is_dir() else path.stat().st_size


def _counts(path: Path, fmt: str) -> dict[str, tuple[str, int]]:
    """Topic -> (type, count), read with rosbags / pandas (not with impact's code)."""
    if fmt in ("csv", "parquet"):
        df = pd.read_csv(path) if fmt == "csv" else pd.read_parquet(path)
        return {s: ("rows", c) for s, c in Counter(df["stream"]).items()}
    from rosbags.highlevel import AnyReader

    with AnyReader([path]) as reader:
        counts = Counter(c.topic for c, _, _ in reader.messages())
        return {c.topic: (c.msgtype, counts[c.topic]) for c in reader.connections}


def test_the_three_pairs_and_every_format_are_there():
    logs = _manifest()
    assert {e["ground_truth"]["pair"] for e in logs} == {"foam", "suction", "soft-soft"}
    assert {"rosbag2-mcap", "rosbag2-sqlite3", "ros1", "csv"} <= {e["format"] for e in logs}
    foam = next(e for e in logs if e["ground_truth"]["pair"] == "foam")["ground_truth"]
    assert foam["stiffness_N_per_m"] == 1000.0 and foam["damping_Ns_per_m"] == 20.0


def test_sizes_are_within_limits():
    logs = _manifest()
    sizes = {e["file"]: _size(SAMPLE_LOGS / e["file"]) for e in logs}
    assert all(s < 3 * MB for s in sizes.values()), sizes
    assert sum(sizes.values()) < 15 * MB
    assert all(sizes[e["file"]] == e["bytes"] for e in logs)


@pytest.mark.parametrize("entry", _manifest(), ids=lambda e: e["file"])
def test_manifest_entry_matches_the_file(entry):
    path = SAMPLE_LOGS / entry["file"]
    assert path.exists()
    expected = {topic: (t["type"], t["count"]) for topic, t in entry["topics"].items()}
    assert _counts(path, entry["format"]) == expected
    truth, sensors = entry["ground_truth"], entry["sensors"]
    for key in ("stiffness_N_per_m", "damping_Ns_per_m", "max_penetration_m", "normal", "seed"):
        assert key in truth
    for key in ("force_noise_N", "encoder_noise_rad", "velocity_noise_rad_s", "force_bias_N", "clock_offset_s"):
        assert key in sensors
    assert entry["command"].startswith("impact simulate logs ") and f"-o sample_logs/{entry['file']}" in entry["command"]
    assert f"--seed {truth['seed']}" in entry["command"]
    # The ground truth embedded in the file agrees with the manifest.
    embedded = None
    if entry["format"].startswith("rosbag2"):
        from ruamel.yaml import YAML

        meta = YAML(typ="safe").load((path / "metadata.yaml").read_text())
        embedded = json.loads(meta["rosbag2_bagfile_information"]["custom_data"]["impact.ground_truth"])
    elif entry["format"] == "parquet":
        import pyarrow.parquet as pq

        embedded = json.loads(pq.read_schema(path).metadata[b"impact.ground_truth"])
    elif entry["format"] == "mcap":
        from mcap.reader import make_reader

        with open(path, "rb") as stream:
            embedded = json.loads(next(iter(make_reader(stream).iter_metadata())).metadata["json"])
    if embedded is not None:
        assert embedded["stiffness"] == truth["stiffness_N_per_m"] and embedded["damping"] == truth["damping_Ns_per_m"]
        assert embedded["sensors"]["force_bias_n"] == sensors["force_bias_N"]
        assert embedded["sensors"]["clock_offset_s"] == sensors["clock_offset_s"]


def test_ros1_sample_embeds_the_franka_ros_definition(shared_dir):
    from rosbags.rosbag1 import Reader

    entry = next(e for e in _manifest() if e["format"] == "ros1")
    real = (shared_dir / "real_logs/franka_msgs/ros1_franka_ros_c11f000/msg/FrankaState.msg").read_text()
    with Reader(SAMPLE_LOGS / entry["file"]) as reader:
        (conn,) = reader.connections
    assert conn.msgdef.data.split("\n" + "=" * 80 + "\n")[0].strip() == real.strip()


def test_regenerating_a_sample_gives_the_same_data(cli, tmp_path):
    entry = next(e for e in _manifest() if e["format"] == "csv")
    args = shlex.split(entry["command"])[1:]
    args[args.index("-o") + 1] = str(tmp_path / "again.csv")
    r = cli(*args)
    assert r.exit_code == 0, r.stderr
    fresh = pd.read_csv(tmp_path / "again.csv")
    committed = pd.read_csv(SAMPLE_LOGS / entry["file"])
    # Same seed, same noise; the dynamics may differ by round-off between BLAS builds, hence rtol.
    pd.testing.assert_frame_equal(fresh, committed, check_exact=False, rtol=1e-7, atol=1e-9)
    assert np.isfinite(fresh["time_s"]).all()
