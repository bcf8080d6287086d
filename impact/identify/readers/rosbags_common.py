"""Reading ROS 1 bags and rosbag2 recordings through rosbags' AnyReader.

Message definitions come from the log itself (ROS 1 bags and MCAP storage
embed them; franka_msgs changed across releases, so the embedded one is the
right one). rosbag2 sqlite3 files without definitions fall back to the ROS 2
Humble standard types.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from impact.errors import LogError
from impact.identify.readers.messages import TopicRequest, assemble, choose_topics, make_collectors

Progress = Callable[[int, int], None]  # (messages done, messages expected)
PROGRESS_EVERY = 20000


@dataclass
class Extracted:
    """What one reader pass produced (before the dispatcher adds sources)."""

    available: dict[str, str]
    counts: dict[str, int]
    streams: dict[str, object]
    chosen: dict[str, str]
    notes: list[str] = field(default_factory=list)
    messages_read: int = 0


def default_typestore():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def _describe(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return f"{type(exc).__name__}: {text}" if type(exc).__name__ not in text else text


def open_anyreader(paths: Sequence[Path]):
    """An opened AnyReader, or LogError saying why the files cannot be read."""
    from rosbags.highlevel import AnyReader

    try:
        reader = AnyReader(list(paths), default_typestore=default_typestore())
        reader.open()
    except FileNotFoundError as exc:
        raise LogError(f"cannot read {', '.join(map(str, paths))}: {exc}") from None
    except Exception as exc:  # rosbags raises several types for damaged files
        raise LogError(
            f"cannot read {', '.join(map(str, paths))}: the file is truncated, corrupted or not a bag ({_describe(exc)})"
        ) from None
    return reader


def topic_table(connections) -> tuple[dict[str, str], dict[str, int]]:
    available: dict[str, str] = {}
    counts: dict[str, int] = {}
    for c in connections:
        available[c.topic] = c.msgtype
        counts[c.topic] = counts.get(c.topic, 0) + int(c.msgcount or 0)
    return available, counts


def extract_from_reader(reader, request: TopicRequest, progress: Progress | None, what: str,
                        unpack: Callable[[bytes], bytes] | None = None) -> Extracted:
    """Choose topics on an opened AnyReader and collect their messages.

    ``unpack`` turns each stored payload into CDR bytes (rosbag2 message compression
    when the storage file is read directly).
    """
    available, counts = topic_table(reader.connections)
    if not available or sum(counts.values()) == 0:
        raise LogError(f"{what} is empty: it holds no messages")
    chosen, notes = choose_topics(available, counts, request)
    if not chosen:
        raise NoRobotTopics(available, counts)
    collectors = make_collectors(chosen, available, counts)
    conns = [c for c in reader.connections if c.topic in collectors]
    expected = sum(counts[t] for t in collectors)
    ts = reader.typestore
    deser = ts.deserialize_cdr if reader.is2 else ts.deserialize_ros1
    adders = {t: col.add for t, col in collectors.items()}  # type: ignore[attr-defined]
    # One underlying bag: iterate its reader directly (AnyReader would heap-merge a single stream).
    source = reader.readers[0].messages(connections=conns) if len(reader.readers) == 1 else reader.messages(connections=conns)
    done = 0
    try:
        for done, (conn, log_ns, raw) in enumerate(source, 1):
            if unpack is not None:
                raw = unpack(raw)
            adders[conn.topic](deser(raw, conn.msgtype), log_ns)
            if progress is not None and done % PROGRESS_EVERY == 0:
                progress(done, expected)
    except LogError:
        raise
    except Exception as exc:
        raise LogError(
            f"{what}: reading stopped after {done} messages: the file is truncated or corrupted ({_describe(exc)})"
        ) from None
    if progress is not None:
        progress(done, expected)
    streams = assemble(chosen, collectors)
    return Extracted(available, counts, streams, chosen, notes, done)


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
