"""What a log holds: topics, types, counts, time range and rates, for every format.

Reads with the ecosystem's readers only: rosbags' ``AnyReader`` (rosbag2
folders and ROS 1 bags), the ``mcap`` reader (plain MCAP) and pandas (CSV,
Parquet). Times are log (receive) times.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.reader import NonSeekingReader
from mcap.records import Channel, Schema
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from impact.errors import LogError


@dataclass(frozen=True)
class TopicSummary:
    name: str  # topic, or stream name for tables
    msgtype: str  # message type, or "rows"
    count: int
    start_ns: int | None
    end_ns: int | None

    @property
    def duration_s(self) -> float:
        if self.start_ns is None or self.end_ns is None:
            return 0.0
        return (self.end_ns - self.start_ns) * 1e-9

    @property
    def rate_hz(self) -> float | None:
        """Mean rate ``(count - 1) / duration``; None below two messages."""
        if self.count < 2 or self.duration_s <= 0:
            return None
        return (self.count - 1) / self.duration_s

    def as_dict(self) -> dict[str, Any]:
        return {"name": self.name, "type": self.msgtype, "count": self.count, "start_ns": self.start_ns,
                "end_ns": self.end_ns, "duration_s": self.duration_s, "rate_hz": self.rate_hz}


@dataclass(frozen=True)
class LogSummary:
    path: Path
    format: str
    topics: list[TopicSummary] = field(default_factory=list)

    @property
    def start_ns(self) -> int | None:
        starts = [t.start_ns for t in self.topics if t.start_ns is not None]
        return min(starts) if starts else None

    @property
    def end_ns(self) -> int | None:
        ends = [t.end_ns for t in self.topics if t.end_ns is not None]
        return max(ends) if ends else None

    def as_dict(self) -> dict[str, Any]:
        start, end = self.start_ns, self.end_ns
        return {"path": str(self.path), "format": self.format, "start_ns": start, "end_ns": end,
                "duration_s": None if start is None or end is None else (end - start) * 1e-9,
                "topics": [t.as_dict() for t in self.topics]}


def detect_format(path: Path) -> str:
    """``rosbag2-mcap``, ``rosbag2-sqlite3``, ``ros1``, ``mcap``, ``csv`` or ``parquet`` from the path."""
    if path.is_dir():
        if not (path / "metadata.yaml").is_file():
            raise LogError(f"{path} is a folder without metadata.yaml, so not a rosbag2 log")
        if any(path.glob("*.mcap*")):
            return "rosbag2-mcap"
        if any(path.glob("*.db3*")):
            return "rosbag2-sqlite3"
        raise LogError(f"{path}/metadata.yaml names no .mcap or .db3 storage file beside it")
    suffix = path.suffix.lower()
    formats = {".bag": "ros1", ".mcap": "mcap", ".csv": "csv", ".parquet": "parquet"}
    if suffix not in formats:
        raise LogError(f"cannot tell the format of {path}: expected a rosbag2 folder, .bag, .mcap, .csv or .parquet")
    return formats[suffix]


def summarize_log(path: Path | str) -> LogSummary:
    """Topics (or table streams), counts, time range and rates of the log at ``path``."""
    path = Path(path)
    if not path.exists():
        raise LogError(f"log {path} not found")
    if path.is_file() and path.name == "metadata.yaml":  # a rosbag2 folder named by its metadata file
        path = path.parent
    fmt = detect_format(path)
    try:
        if fmt in ("rosbag2-mcap", "rosbag2-sqlite3", "ros1"):
            topics = _rosbags_topics(path)
        elif fmt == "mcap":
            topics = _mcap_topics(path)
        else:  # pandas (about 0.5-0.8 s to import) only for the table logs that need it
            from impact.logs.summary_tables import table_topics

            topics = table_topics(path, fmt)
    except LogError:
        raise
    except Exception as exc:  # the readers raise many types for damaged files
        raise LogError(f"cannot read {path} as {fmt}: {_damage(exc)}; {_REMEDY.get(fmt, _REMEDY['csv'])}") from None
    return LogSummary(path, fmt, topics)


_REMEDY = {
    "rosbag2-mcap": "re-copy the log, or rebuild its metadata with `ros2 bag reindex`",
    "rosbag2-sqlite3": "re-copy the log, or rebuild its metadata with `ros2 bag reindex`",
    "ros1": "re-copy the bag, or rebuild its index with `rosbag reindex`",
    "mcap": "re-copy the file, or salvage its readable messages with `mcap recover`",
    "csv": "re-copy or re-export the log",
}


def _damage(exc: Exception) -> str:
    """What a reader's exception says about the file, in plain words."""
    name = type(exc).__name__
    text = str(exc).strip()
    if name in ("EndOfFile", "EOFError") or "end of file" in text.lower():
        return "it ends in the middle of a record (truncated, or a length field is corrupted)"
    if name == "RecordLengthLimitExceeded" or "exceeds limit" in text:
        return "a record claims a length beyond any real file (a corrupted length field)"
    if "no channel record found" in text or "no schema record found" in text:
        return f"a message refers to a record the file never defines ({text}): the file is corrupted"
    if "Invalid data stream" in text or "decompress" in text.lower():
        return "a compressed chunk cannot be decompressed: the file is corrupted"
    if "magic" in text.lower() or name == "InvalidMagic":
        return "it does not start (or end) with the format's magic bytes: not this format, or truncated"
    return f"{name}: {text}" if text else f"{name} (no detail from the reader)"


def _rosbags_topics(path: Path) -> list[TopicSummary]:
    # The default type store only serves bags that carry no definitions (older rosbag2); nothing is decoded here.
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        firsts: dict[str, int] = {}
        lasts: dict[str, int] = {}
        counts: dict[str, int] = {}
        types = {c.topic: c.msgtype for c in reader.connections}
        for conn, stamp, _ in reader.messages():
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            firsts.setdefault(conn.topic, stamp)
            lasts[conn.topic] = stamp
    return [TopicSummary(t, types[t], counts.get(t, 0), firsts.get(t), lasts.get(t)) for t in sorted(types)]


def _mcap_topics(path: Path) -> list[TopicSummary]:
    firsts: dict[int, int] = {}
    lasts: dict[int, int] = {}
    counts: dict[int, int] = {}
    with open(path, "rb") as stream:
        reader = NonSeekingReader(stream)
        channels: dict[int, Channel] = {}
        schemas: dict[int, Schema | None] = {}
        for schema, channel, message in reader.iter_messages():
            channels[channel.id], schemas[channel.id] = channel, schema
            counts[channel.id] = counts.get(channel.id, 0) + 1
            firsts[channel.id] = min(firsts.get(channel.id, message.log_time), message.log_time)
            lasts[channel.id] = max(lasts.get(channel.id, message.log_time), message.log_time)
    out = [TopicSummary(ch.topic, _schema_name(schemas[cid]), counts[cid], firsts[cid], lasts[cid])
           for cid, ch in channels.items()]
    return sorted(out, key=lambda t: t.name)


def _schema_name(schema: Schema | None) -> str:
    return schema.name if schema else ""
