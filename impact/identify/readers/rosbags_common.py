"""Reading ROS 1 bags and rosbag2 recordings through rosbags' AnyReader.

Message definitions come from the log itself (ROS 1 bags and MCAP storage
embed them; franka_msgs changed across releases, so the embedded one is the
right one). rosbag2 sqlite3 files without definitions fall back to the ROS 2
Humble standard types.
"""
from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from rosbags.interfaces import Connection
from rosbags.typesys.store import Typestore

from impact.errors import LogError
from impact.identify.readers.columnar import ColumnBatcher, Payload, decode_joint_states, decode_wrenches
from impact.identify.readers.mcap_scan import McapScan, ScanRefused
from impact.identify.readers.collectors import Collector, JointCollector, WrenchCollector, assemble, make_collectors
from impact.identify.streams import Stream
from impact.identify.readers.messages import JOINT_TYPES, WRENCH_TYPES, TopicRequest, choose_topics, normalize_type

Progress = Callable[[int, int], None]  # (messages done, messages expected)
Deserialize = Callable[[Payload, str], Any]  # rosbags' deserialize_cdr / deserialize_ros1: a message object
PROGRESS_EVERY = 20000


@dataclass
class Extracted:
    """What one reader pass produced (before the dispatcher adds sources)."""

    available: dict[str, str]
    counts: dict[str, int]
    streams: dict[str, Stream | None]
    chosen: dict[str, str]
    notes: list[str] = field(default_factory=list)
    messages_read: int = 0
    messages_decoded_in_chunks: int = 0  # of messages_read: through readers.columnar
    scanned: bool = False  # read by readers.mcap_scan rather than rosbags' storage layer
    warnings: list[str] = field(default_factory=list)  # e.g. a recording cut short, read up to the cut


def default_typestore() -> Typestore:
    return get_typestore(Stores.ROS2_HUMBLE)


def _describe(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return f"{type(exc).__name__}: {text}" if type(exc).__name__ not in text else text


def open_anyreader(paths: Sequence[Path]) -> AnyReader:
    """An opened AnyReader, or LogError saying why the files cannot be read."""
    try:
        reader = AnyReader(list(paths), default_typestore=default_typestore())
        reader.open()
    except FileNotFoundError as exc:
        raise LogError(f"cannot read {', '.join(map(str, paths))}: {exc}") from None
    except Exception as exc:  # rosbags raises several types for damaged files
        raise LogError(
            f"cannot read {', '.join(map(str, paths))}: the file is truncated, corrupted or not a bag "
            f"({_describe(exc)}){_repair_hint(exc)}"
        ) from None
    return reader


MCAP_REPAIR = ("; if the recording was interrupted, `mcap recover FILE -o FIXED.mcap` (the mcap CLI) writes what "
               "it holds as a whole file: identify that")
ROS1_REPAIR = ("; a ROS 1 bag without its index (a recording that was interrupted?): `rosbag reindex FILE` rebuilds "
               "it; identify FILE again")


def _repair_hint(exc: BaseException) -> str:
    """What repairs a recording that was cut short, from rosbags' message about it ('' when it says nothing)."""
    text = str(exc)
    if "File end magic is invalid" in text:  # MCAP without its footer: the recorder was stopped abruptly
        return MCAP_REPAIR
    if "Bag index looks damaged" in text or "Header could not be read" in text:  # ROS 1, index missing
        return ROS1_REPAIR
    return ""


def topic_table(connections: Iterable[Connection]) -> tuple[dict[str, str], dict[str, int]]:
    available: dict[str, str] = {}
    counts: dict[str, int] = {}
    for c in connections:
        available[c.topic] = c.msgtype
        counts[c.topic] = counts.get(c.topic, 0) + int(c.msgcount or 0)
    return available, counts


def extract_from_reader(reader: AnyReader, request: TopicRequest, progress: Progress | None, what: str,
                        unpack: Callable[[bytes], bytes] | None = None, columnar: bool = True,
                        mcap_file: Path | None = None) -> Extracted:
    """Choose topics on an opened AnyReader and collect their messages.

    ``unpack`` turns each stored payload into CDR bytes (rosbag2 message compression
    when the storage file is read directly). ``columnar`` decodes JointState and
    WrenchStamped a chunk at a time (readers.columnar; False: one message at a time
    through rosbags, the reference path). ``mcap_file``: the one MCAP storage file
    behind ``reader``, scanned by readers.mcap_scan instead of rosbags' storage layer
    (when it finds every message rosbags counts; else the plain path runs).
    """
    available, counts = topic_table(reader.connections)
    if not available or sum(counts.values()) == 0:
        raise LogError(f"{what} is empty: it holds no messages")
    chosen, notes = choose_topics(available, counts, request)
    if not chosen:
        raise NoRobotTopics(available, counts)
    expected = sum(counts[t] for t in set(chosen.values()))
    ts = reader.typestore
    deser = ts.deserialize_cdr if reader.is2 else ts.deserialize_ros1
    if mcap_file is not None and columnar and unpack is None:
        try:  # the lean record scan; anything it does not handle is read the plain way below
            collectors, batchers, done = _collect_scanned(McapScan(mcap_file, frozenset(chosen.values())), chosen,
                                                          available, counts, deser, progress, expected)
            if done == expected:
                return replace(_extracted(available, counts, chosen, notes, collectors, batchers, done), scanned=True)
        except Exception:  # ScanRefused, or damage the plain path will name precisely
            pass
    conns = [c for c in reader.connections if c.topic in set(chosen.values())]
    # One underlying bag: iterate its reader directly (AnyReader would heap-merge a single stream).
    source = reader.readers[0].messages(connections=conns) if len(reader.readers) == 1 else reader.messages(connections=conns)
    plain = ((conn.topic, log_ns, raw if unpack is None else unpack(raw)) for conn, log_ns, raw in source)
    try:
        collectors, batchers, done = _collect(plain, chosen, available, counts, deser, reader.is2, columnar,
                                              progress, expected)
    except LogError:
        raise
    except _Stopped as stop:
        raise LogError(
            f"{what}: reading stopped after {stop.done} messages: the file is truncated or corrupted ({_describe(stop.cause)})"
        ) from None
    return _extracted(available, counts, chosen, notes, collectors, batchers, done)


class _Stopped(Exception):
    def __init__(self, done: int, cause: BaseException) -> None:
        self.done, self.cause = done, cause


def _collect_scanned(scan: McapScan, chosen: dict[str, str], available: dict[str, str], counts: dict[str, int],
                     deser: Deserialize, progress: Progress | None, expected: int
                     ) -> tuple[dict[str, Collector], dict[str, ColumnBatcher], int]:
    """Fill fresh collectors from the MCAP scan's batches: JointState and WrenchStamped decoded a chunk at
    a time straight from the chunk's bytes, other types one message at a time."""
    collectors = make_collectors(chosen, available, counts)
    batchers = _batchers(collectors, deser, False)
    done = 0
    for batch in scan.batches():
        batcher = batchers.get(batch.topic)
        if batcher is not None:
            batcher.add_batch(batch.buffer, batch.starts, batch.ends, batch.log_ns)
        else:
            add, msgtype = collectors[batch.topic].add, available[batch.topic]
            for log_ns, raw in batch.payloads():
                add(deser(bytes(raw), msgtype), log_ns)
        if progress is not None and (done + len(batch)) // PROGRESS_EVERY > done // PROGRESS_EVERY:
            progress(done + len(batch), expected)
        done += len(batch)
    for batcher in batchers.values():
        batcher.flush()
    if progress is not None:
        progress(done, expected)
    return collectors, batchers, done


def _collect(source: Iterable[tuple[str, int, Payload]], chosen: dict[str, str], available: dict[str, str], counts: dict[str, int],
             deser: Deserialize, is2: bool, columnar: bool, progress: Progress | None,
             expected: int) -> tuple[dict[str, Collector], dict[str, ColumnBatcher], int]:
    """Fill fresh collectors from ``(topic, log time, payload)`` triples in log order."""
    collectors = make_collectors(chosen, available, counts)
    adders = {t: col.add for t, col in collectors.items()}
    batchers = _batchers(collectors, deser, not is2) if columnar else {}
    done = 0
    try:
        for done, (topic, log_ns, raw) in enumerate(source, 1):
            batcher = batchers.get(topic)
            if batcher is not None:
                batcher.add(raw, log_ns)  # raw payloads, decoded a chunk at a time
            else:
                adders[topic](deser(bytes(raw), available[topic]), log_ns)
            if progress is not None and done % PROGRESS_EVERY == 0:
                progress(done, expected)
        for batcher in batchers.values():
            batcher.flush()
    except (LogError, ScanRefused):
        raise
    except Exception as exc:
        raise _Stopped(done, exc) from None
    if progress is not None:
        progress(done, expected)
    return collectors, batchers, done


def _extracted(available: dict[str, str], counts: dict[str, int], chosen: dict[str, str], notes: list[str],
               collectors: dict[str, Collector], batchers: dict[str, ColumnBatcher], done: int) -> Extracted:
    streams = assemble(chosen, collectors)
    decoded = sum(b.decoded for b in batchers.values())
    return Extracted(available, counts, streams, chosen, notes, done, decoded)


def _batchers(collectors: dict[str, Collector], deser: Deserialize, ros1: bool
              ) -> dict[str, ColumnBatcher]:
    """Whole-chunk decoders for the JointState and WrenchStamped topics."""
    out: dict[str, ColumnBatcher] = {}
    for topic, col in collectors.items():
        if isinstance(col, JointCollector) and normalize_type(col.msgtype) in JOINT_TYPES:
            out[topic] = ColumnBatcher(col, decode_joint_states, deser, col.msgtype, ros1)
        elif isinstance(col, WrenchCollector) and normalize_type(col.msgtype) in WRENCH_TYPES:
            out[topic] = ColumnBatcher(col, decode_wrenches, deser, col.msgtype, ros1)
    return out


class NoRobotTopics(LogError):
    """The log holds none of the message types identify uses."""

    def __init__(self, available: dict[str, str], counts: dict[str, int]) -> None:
        listing = ", ".join(f"{t} ({m}, {counts.get(t, 0)} msgs)" for t, m in sorted(available.items()))
        super().__init__(
            "no robot topics in the log: identify needs sensor_msgs/JointState, geometry_msgs/WrenchStamped, "
            "geometry_msgs/PoseStamped or TransformStamped, or franka_msgs FrankaState/FrankaRobotState; "
            f"topics there: {listing}"
        )
        self.available = available
