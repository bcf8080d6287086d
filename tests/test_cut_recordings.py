"""A recording cut short (the recorder killed, the robot PC's power lost) is read up to its cut, with a warning.

An MCAP file is closed by its summary, footer and closing magic; rosbags needs them, so such a file was
refused whole. Its whole records before the cut are still data: `impact identify` reads them
(readers.mcap.read_until_cut) and says what was lost. The test file is the foam sample's log rewritten with
the mcap package's writer, one message per chunk, so that its summary tells, chunk by chunk, which messages a
cut keeps; rosbags reads the whole file as the independent reference of every message's bytes.
"""
from __future__ import annotations

import json
import shutil
from collections import Counter
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer
from rosbags.highlevel import AnyReader

from conftest import SAMPLE_LOGS, run_cli
from impact.errors import LogError
from impact.identify.readers.mcap import read_until_cut
from impact.identify.readers.mcap_scan import is_cut

SOURCE = SAMPLE_LOGS / "foam_rosbag2_mcap" / "foam_rosbag2_mcap.mcap"


def _one_message_per_chunk(out: Path) -> None:
    with SOURCE.open("rb") as f, out.open("wb") as g:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        writer = Writer(g, chunk_size=1, compression=CompressionType.NONE)
        writer.start(profile="ros2", library="impact tests")
        schemas = {sid: writer.register_schema(s.name, s.encoding, s.data) for sid, s in summary.schemas.items()}
        channels = {cid: writer.register_channel(c.topic, c.message_encoding, schemas[c.schema_id], dict(c.metadata))
                    for cid, c in summary.channels.items()}
        for _schema, channel, message in reader.iter_messages(log_time_order=False):
            writer.add_message(channels[channel.id], message.log_time, message.data, message.publish_time,
                               message.sequence)
        writer.finish()


@pytest.fixture(scope="module")
def recordings(tmp_path_factory) -> tuple[Path, Path, int]:
    """(the whole file, a copy cut at 60 % of its bytes, the offset of the cut)."""
    folder = tmp_path_factory.mktemp("cut")
    whole, cut = folder / "whole.mcap", folder / "cut.mcap"
    _one_message_per_chunk(whole)
    data = whole.read_bytes()
    at = int(0.6 * len(data))
    cut.write_bytes(data[:at])
    return whole, cut, at


def test_the_cut_keeps_exactly_the_whole_chunks_bit_for_bit(recordings):
    whole, cut, at = recordings
    assert is_cut(cut) and not is_cut(whole) and not is_cut(SOURCE)
    with whole.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and len(summary.chunk_indexes) > 10_000  # one message per chunk
    kept = Counter(c.message_start_time for c in summary.chunk_indexes if c.chunk_start_offset + c.chunk_length <= at)
    with AnyReader([whole]) as reader:  # the independent reference of every message
        reference = Counter((c.topic, t, bytes(raw)) for c, t, raw in reader.messages())
    records = read_until_cut(cut)
    got = Counter((channel.topic, message.log_time, bytes(message.data)) for _s, channel, message in records)
    assert sum(kept.values()) == len(records) > 0.5 * sum(reference.values())
    assert Counter(t for _topic, t, _raw in got.elements()) == kept  # the messages of the whole chunks
    assert not got - reference  # each one as rosbags reads it from the whole file
    times = [message.log_time for _s, _c, message in records]
    assert times == sorted(times)


def test_identify_reads_up_to_the_cut_and_says_so(recordings, tmp_path):
    whole, cut, _ = recordings
    r = run_cli("identify", str(cut), "-o", str(tmp_path / "cut.toml"), "--json")
    assert r.exit_code == 0, r.stderr
    warning = "cut.mcap is cut short (the recording was interrupted before the file was closed): read the"
    doc = json.loads(r.stdout)
    assert any(w.startswith(warning) for w in doc["fit"]["warnings"])
    assert warning in (tmp_path / "cut.toml").read_text()
    text = run_cli("identify", str(cut))
    assert text.exit_code == 0 and f"warning: {warning}" in text.stderr
    full = json.loads(run_cli("identify", str(whole), "--json").stdout)
    assert not any("cut short" in w for w in full["fit"]["warnings"])
    k_low, k_high = full["fit"]["stiffness_ci95"]
    assert 0.99 * k_low <= doc["material"]["stiffness"] <= 1.01 * k_high  # the same foam, from less data


def test_a_rosbag2_folder_whose_recorder_died_reads_the_same(recordings, tmp_path):
    """A recorder that died wrote neither the MCAP file's end nor metadata.yaml: the folder holds the storage
    file alone. With metadata.yaml left beside it (written at the start by some recorders) it is the same."""
    _, cut, _ = recordings
    plain = json.loads(run_cli("identify", str(cut), "--json").stdout)["material"]
    folder = tmp_path / "rosbag2_run"
    folder.mkdir()
    shutil.copy(cut, folder / "foam_rosbag2_mcap.mcap")
    without = run_cli("identify", str(folder), "--json")
    assert without.exit_code == 0, without.stderr
    shutil.copy(SAMPLE_LOGS / "foam_rosbag2_mcap" / "metadata.yaml", folder / "metadata.yaml")
    beside = run_cli("identify", str(folder), "--json")
    assert beside.exit_code == 0, beside.stderr
    for r in (without, beside):
        assert json.loads(r.stdout)["material"]["stiffness"] == plain["stiffness"]


def test_a_cut_before_the_first_whole_message_is_an_error_with_the_repair(tmp_path):
    data = SOURCE.read_bytes()
    early = tmp_path / "early.mcap"
    early.write_bytes(data[:200])
    with pytest.raises(LogError, match="before its first whole message.*mcap recover"):
        read_until_cut(early)
