"""Several inputs are the parts of one recording (impact.identify.readers.parts): a bag split in two gives the
material of the whole bag, bit for bit; two experiments given together, or one given twice, are refused.

Before this check `impact identify foam.db3 suction.db3` merged two experiments whose log times overlap into
one stream, sample by sample, and fitted them as one material (k = 3032 N/m with warnings, exit 0).
"""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from rosbags.rosbag1 import Reader, Writer

from conftest import SAMPLE_LOGS, run_cli

BAG = SAMPLE_LOGS / "suction_franka_state.bag"


@pytest.fixture(scope="module")
def parts(tmp_path_factory) -> tuple[Path, Path]:
    """The suction bag split at the middle of its log time into two bags, as `rosbag record --split` would."""
    folder = tmp_path_factory.mktemp("parts")
    first, second = folder / "run_0.bag", folder / "run_1.bag"
    with Reader(BAG) as reader:
        middle = (reader.start_time + reader.end_time) // 2
        with Writer(first) as a, Writer(second) as b:
            made: dict[tuple[int, str], object] = {}
            for conn, t, raw in reader.messages():
                out = a if t < middle else b
                key = (id(out), conn.topic)
                if key not in made:
                    made[key] = out.add_connection(conn.topic, conn.msgtype, msgdef=conn.msgdef.data,
                                                   md5sum=conn.digest, callerid=conn.ext.callerid,
                                                   latching=conn.ext.latching)
                out.write(made[key], t, raw)
    return first, second


def test_a_split_recording_gives_the_material_of_the_whole(parts):
    whole = run_cli("identify", str(BAG), "--name", "suction", "--json")
    split = run_cli("identify", *map(str, parts), "--name", "suction", "--json")
    assert whole.exit_code == split.exit_code == 0, split.stderr
    assert json.loads(split.stdout)["material"] == json.loads(whole.stdout)["material"]
    reverse = run_cli("identify", str(parts[1]), str(parts[0]), "--name", "suction", "--json")  # merged by time
    assert json.loads(reverse.stdout)["material"] == json.loads(whole.stdout)["material"]


def test_overlapping_inputs_are_not_parts_of_one_recording(parts, tmp_path):
    r = run_cli("identify", str(parts[0]), str(BAG))
    assert r.exit_code == 2 and "overlap in time" in r.stderr and "not the parts of one split recording" in r.stderr
    two = run_cli("identify", str(SAMPLE_LOGS / "foam_rosbag2_mcap"), str(SAMPLE_LOGS / "suction_rosbag2_sqlite3"))
    assert two.exit_code == 2 and "overlap in time" in two.stderr
    shutil.copytree(SAMPLE_LOGS / "foam_rosbag2_mcap", tmp_path / "copy")
    copy = run_cli("identify", str(SAMPLE_LOGS / "foam_rosbag2_mcap"), str(tmp_path / "copy"))
    assert copy.exit_code == 2 and "overlap in time" in copy.stderr


def test_one_input_given_twice_is_refused():
    r = run_cli("identify", str(BAG), str(BAG))
    assert r.exit_code == 2 and f"{BAG} is given twice: give each part of a recording once" in r.stderr
    mcap = SAMPLE_LOGS / "soft_soft.mcap"
    r = run_cli("identify", str(mcap), str(mcap.parent / ".." / mcap.parent.name / mcap.name))
    assert r.exit_code == 2 and "is given twice (as" in r.stderr


def test_tables_follow_the_same_rule(tmp_path):
    """CSV parts: the foam table cut at the middle of its log time gives the whole table's material; a table
    given with a copy of itself overlaps and is refused."""
    import pandas as pd

    whole = SAMPLE_LOGS / "foam.csv"
    exact = {"float_precision": "round_trip"} if int(pd.__version__.split(".")[0]) < 3 else {}  # as the reader
    df = pd.read_csv(whole, low_memory=False, **exact)
    middle = (df["log_time_ns"].min() + df["log_time_ns"].max()) // 2
    df[df["log_time_ns"] < middle].to_csv(tmp_path / "a.csv", index=False)
    df[df["log_time_ns"] >= middle].to_csv(tmp_path / "b.csv", index=False)
    one = run_cli("identify", str(whole), "--name", "foam", "--json")
    two = run_cli("identify", str(tmp_path / "a.csv"), str(tmp_path / "b.csv"), "--name", "foam", "--json")
    assert one.exit_code == two.exit_code == 0, two.stderr
    assert json.loads(two.stdout)["material"] == json.loads(one.stdout)["material"]
    shutil.copy(whole, tmp_path / "copy.csv")
    r = run_cli("identify", str(whole), str(tmp_path / "copy.csv"))
    assert r.exit_code == 2 and "overlap in time" in r.stderr
