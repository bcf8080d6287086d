"""Plain MCAP files with ROS 2 CDR messages, read with the ``mcap`` package.

The seeking reader uses the file's summary; files whose summary lacks repeated
schemas or channels make it fail (KeyError), so we fall back to the
non-seeking reader, which scans the records in order. Messages are decoded
with rosbags' typestore built from the schemas in the file, or with
mcap_ros2's decoder when rosbags cannot parse a schema.
"""
from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from mcap.exceptions import EndOfFile
from mcap.reader import NonSeekingReader, make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

from impact.errors import LogError
from impact.identify.readers.collectors import assemble, make_collectors
from impact.identify.readers.mcap_scan import is_cut
from impact.identify.readers.messages import TopicRequest, choose_topics, normalize_type
from impact.identify.readers.rosbags_common import (MCAP_REPAIR, PROGRESS_EVERY, Extracted, NoRobotTopics,
                                                    Progress)


Record = tuple[Any, Any, Any]  # (schema, channel, message) as the mcap package gives them


def read_until_cut(path: Path, topics: Sequence[str] | None = None) -> list[Record]:
    """The whole messages of a cut MCAP file (of ``topics``, or all), in log-time order as the mcap reader
    orders a whole file (stable: file order among equal times). Chunks are CRC-checked; the records up to
    the cut are read, the cut record (a chunk the recorder was still writing) is lost."""
    records: list[Record] = []
    size = path.stat().st_size
    with path.open("rb") as f:
        try:
            reader = NonSeekingReader(f, validate_crcs=True)
            for record in reader.iter_messages(topics=topics, log_time_order=False):
                records.append(record)
        except Exception as exc:  # EndOfFile, or a struct error on a record header the cut split
            if not isinstance(exc, EndOfFile) and f.tell() < size:  # it failed before the end: damaged there
                raise LogError(f"{path}: not a readable MCAP file: it is cut short and damaged before the cut "
                               f"({type(exc).__name__}: {exc}){MCAP_REPAIR}") from None
    if not records:
        raise LogError(f"{path}: the MCAP file is cut short (the recording was interrupted) before its first whole "
                       f"message{MCAP_REPAIR}")
    records.sort(key=lambda r: r[2].log_time)
    return records


def cut_warning(path: Path, records: list[Record]) -> str:
    """The warning for a file read up to its cut."""
    t0, t1 = records[0][2].log_time, max(r[2].log_time for r in records)
    return (f"{path.name} is cut short (the recording was interrupted before the file was closed): read the "
            f"{len(records)} whole messages up to {(t1 - t0) * 1e-9:.3f} s of its log time; what was being written "
            "at the cut is lost")


def _scan_cut(path: Path) -> tuple[dict[str, str], dict[str, int]]:
    """Topics and message counts of a cut file, from its whole messages."""
    available: dict[str, str] = {}
    counts: dict[str, int] = {}
    for schema, channel, _message in read_until_cut(path):
        available[channel.topic] = normalize_type(schema.name if schema else "")
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return available, counts


def _scan(path: Path) -> tuple[dict[str, str], dict[str, int], bool]:
    """Topics, message counts, and whether the seeking reader works on ``path``."""
    available: dict[str, str] = {}
    counts: dict[str, int] = {}
    seekable = False
    try:
        with path.open("rb") as f:
            summary = make_reader(f).get_summary()
            if summary is None:
                raise KeyError("no summary")
            st = summary.statistics
            if st is not None and (len(summary.channels) < st.channel_count or len(summary.schemas) < st.schema_count
                                   or any(c not in summary.channels for c in st.channel_message_counts)):
                raise KeyError("summary without repeated channels or schemas")
            for cid, ch in summary.channels.items():
                # KeyError when schemas are not repeated
                available[ch.topic] = normalize_type(summary.schemas[ch.schema_id].name)
                n = summary.statistics.channel_message_counts.get(cid, 0) if summary.statistics else 0
                counts[ch.topic] = counts.get(ch.topic, 0) + n
            if summary.statistics is not None:
                return available, counts, True
            seekable = True  # a summary without statistics: count the messages by scanning
    except (KeyError, AttributeError):
        seekable = False
    except Exception as exc:
        raise LogError(f"{path}: not a readable MCAP file: it is truncated or corrupted ({type(exc).__name__}: "
                       f"{exc}){MCAP_REPAIR}") from None
    available, counts = {}, {}
    try:
        with path.open("rb") as f:
            for schema, channel, _message in NonSeekingReader(f).iter_messages():
                available[channel.topic] = normalize_type(schema.name if schema else "")
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
    except Exception as exc:
        raise LogError(f"{path}: not a readable MCAP file: it is truncated or corrupted ({type(exc).__name__}: "
                       f"{exc}){MCAP_REPAIR}") from None
    return available, counts, seekable


Decode = Callable[[bytes], Any]  # CDR bytes -> a message object (rosbags or mcap_ros2)


class _Decoders:
    """CDR decoding per schema: rosbags' typestore first, mcap_ros2 as the fallback."""

    def __init__(self) -> None:
        self.store = get_typestore(Stores.EMPTY)
        self.cache: dict[int, Decode] = {}

    def for_schema(self, schema: Any) -> Decode:  # an mcap Schema record
        key = id(schema)
        if key in self.cache:
            return self.cache[key]
        name = normalize_type(schema.name)
        text = schema.data.decode("utf-8", errors="replace")
        try:
            if schema.encoding == "ros2idl":
                types = get_types_from_idl(text)
            else:
                types = get_types_from_msg(text, name)
            self.store.register(types)
            store = self.store

            def from_store(data: bytes, _name: str = name) -> Any:
                return store.deserialize_cdr(data, _name)
            decode: Decode = from_store
        except Exception:
            decoder = DecoderFactory().decoder_for("cdr", schema)
            if decoder is None:
                raise LogError(f"cannot decode messages of type {schema.name} ({schema.encoding})") from None
            decode = decoder
        self.cache[key] = decode
        return decode


def read_mcap(paths: Sequence[Path], request: TopicRequest, progress: Progress | None = None) -> Extracted:
    """Streams of the chosen topics from one or several MCAP files (one experiment). A file cut short (no end:
    :func:`is_cut`) is read up to its cut, with a warning."""
    cut = [is_cut(p) for p in paths]
    scans = [(*_scan_cut(p), False) if c else _scan(p) for p, c in zip(paths, cut)]
    available: dict[str, str] = {}
    counts: dict[str, int] = {}
    for a, c, _ in scans:
        available.update(a)
        for t, n in c.items():
            counts[t] = counts.get(t, 0) + n
    what = paths[0].name if len(paths) == 1 else f"{len(paths)} MCAP files"
    if not available or sum(counts.values()) == 0:
        raise LogError(f"{what} is empty: it holds no messages")
    chosen, notes = choose_topics(available, counts, request)
    if not chosen:
        raise NoRobotTopics(available, counts)
    collectors = make_collectors(chosen, available, counts)
    topics = list(collectors)
    expected = sum(counts[t] for t in topics)
    decoders = _Decoders()
    done = 0
    warnings: list[str] = []
    for path, (_, _, seekable), is_cut_file in zip(paths, scans, cut):
        if not seekable and not is_cut_file:
            notes.append(f"{path.name}: summary incomplete, read with the non-seeking MCAP reader")
        try:
            for schema, channel, message in _records(path, seekable, is_cut_file, topics, warnings):
                if channel.topic not in collectors:
                    continue
                msg = decoders.for_schema(schema)(message.data)
                collectors[channel.topic].add(msg, message.log_time)
                done += 1
                if progress is not None and done % PROGRESS_EVERY == 0:
                    progress(done, expected)
        except LogError:
            raise
        except Exception as exc:
            raise LogError(
                f"{path}: reading stopped after {done} messages: the file is truncated or corrupted "
                f"({type(exc).__name__}: {exc}){MCAP_REPAIR}"
            ) from None
    if progress is not None:
        progress(done, expected)
    return Extracted(available, counts, assemble(chosen, collectors), chosen, notes, done, warnings=warnings)


def _records(path: Path, seekable: bool, cut: bool, topics: list[str], warnings: list[str]) -> Iterator[Record]:
    """The messages of ``topics`` in one file: by its summary, by a scan, or up to its cut (warned)."""
    if cut:
        records = read_until_cut(path, topics)
        warnings.append(cut_warning(path, records))
        yield from records
        return
    with path.open("rb") as f:
        reader = make_reader(f) if seekable else NonSeekingReader(f)
        yield from reader.iter_messages(topics=topics)
