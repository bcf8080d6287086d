"""A lean, linear scan of the message records of one MCAP file: the fast twin of rosbags' MCAP storage.

rosbags reads an MCAP storage file through several layers of generators per message
(about 8 us each here). This scan reads the file one top-level record at a time (one
chunk in memory at a time, not the whole file), walks each chunk's records once and
hands back, per chunk and topic, a :class:`MessageBatch`: where each payload lies in
the chunk and its log time, as integer arrays, so that no Python object is made per
message. It understands exactly what it needs (Header, Schema, Channel, Message and
uncompressed or zstd Chunk records; everything else is skipped by its length) and
raises :class:`ScanRefused` for anything else: another compression, a record that
runs past its container, message times that go backwards within a topic (rosbags
would reorder them). The caller then reads the file the plain way.
``tests/test_columnar_decode.py`` checks both give the same streams.
"""
from __future__ import annotations

import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import numpy as np
import zstandard

MAGIC = b"\x89MCAP0\r\n"
OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_DATA_END = 0x03, 0x04, 0x05, 0x06, 0x0F
_RECORD = struct.Struct("<BQ")  # opcode, length
_RECORD_MESSAGE = struct.Struct("<BQHIQ")  # a message record's opcode, length, channel id, sequence, log time
MESSAGE_HEAD = 9 + 22  # record header + channel id, sequence, log time, publish time: the payload follows
_PATTERN_RECORDS = 16  # message records walked one by one before their pattern is looked for
_CHUNK = struct.Struct("<QQQI")  # start, end, uncompressed size, uncompressed crc
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")


class ScanRefused(Exception):
    """The file uses something this scan does not handle: read it the plain way."""


@dataclass(frozen=True)
class MessageBatch:
    """Messages of one topic in one chunk: payload ``i`` is ``buffer[starts[i]:ends[i]]``."""

    topic: str
    buffer: bytes | memoryview
    starts: np.ndarray  # int64
    ends: np.ndarray  # int64
    log_ns: np.ndarray  # int64, non-decreasing

    def __len__(self) -> int:
        return len(self.starts)

    def payloads(self) -> Iterator[tuple[int, memoryview]]:
        """(log time, payload) of each message, one at a time (for the message-by-message path)."""
        view = memoryview(self.buffer)
        for a, b, t in zip(self.starts.tolist(), self.ends.tolist(), self.log_ns.tolist()):
            yield t, view[a:b]


def is_cut(path: Path) -> bool:
    """Whether the MCAP file at ``path`` lacks its end (footer and closing magic): the recorder was stopped
    before it closed the file (killed, the power lost). Its whole records before the cut are still data
    (:func:`impact.identify.readers.mcap.read_until_cut`)."""
    with path.open("rb") as f:
        if f.read(len(MAGIC)) != MAGIC:
            return False  # not an MCAP file at all: the readers say so
        f.seek(0, 2)
        if f.tell() < 2 * len(MAGIC):
            return True
        f.seek(-len(MAGIC), 2)
        return f.read(len(MAGIC)) != MAGIC


def _string(buf: bytes | memoryview, pos: int, end: int) -> tuple[str, int]:
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    if pos + n > end:
        raise ScanRefused("string past its record")
    return bytes(buf[pos:pos + n]).decode(), pos + n


class McapScan:
    """Messages of the chosen topics; ``topics`` maps channel ids to topic names as found."""

    def __init__(self, path: Path, wanted: frozenset[str], periodic: bool = True) -> None:
        self.path, self.wanted, self.periodic = path, wanted, periodic
        self.topics: dict[int, str] = {}  # every channel seen
        self._keep: dict[int, str] = {}  # channels of wanted topics with CDR messages
        self._last: dict[int, int] = {}  # each channel's latest log time

    def messages(self) -> Iterator[tuple[str, int, memoryview]]:
        """(topic, log time, payload) of each message, chunk by chunk (by topic within a chunk)."""
        for batch in self.batches():
            for log_ns, payload in batch.payloads():
                yield batch.topic, log_ns, payload

    def batches(self) -> Iterator[MessageBatch]:
        """The messages of the chosen topics, a :class:`MessageBatch` per chunk and topic, in file order."""
        size = self.path.stat().st_size
        with self.path.open("rb") as f:
            if f.read(8) != MAGIC:
                raise ScanRefused("no MCAP magic")
            pos = 8
            while pos + 9 <= size:
                op, length = _RECORD.unpack(f.read(9))
                pos += 9 + length
                if pos > size:
                    raise ScanRefused("record past its container")
                if op == OP_DATA_END:
                    return
                if op not in (OP_MESSAGE, OP_CHUNK, OP_CHANNEL):
                    f.seek(pos)
                    continue
                body = _read_exactly(f, length)
                if op == OP_CHANNEL:
                    self._channel(body, 0, length)
                elif op == OP_CHUNK:
                    yield from self._chunk(body)
                else:  # a message outside any chunk: its record alone
                    record = _RECORD.pack(op, length) + body
                    yield from self._index(record)
        raise ScanRefused("no DataEnd record: the file is truncated")

    def _channel(self, buf: bytes | memoryview, body: int, end: int) -> None:
        (cid,) = _U16.unpack_from(buf, body)
        topic, pos = _string(buf, body + 4, end)
        encoding, _ = _string(buf, pos, end)
        self.topics[cid] = topic
        if topic in self.wanted:
            if encoding != "cdr":
                raise ScanRefused(f"{topic}: message encoding {encoding!r}")
            self._keep[cid] = topic

    def _chunk(self, body: bytes) -> Iterator[MessageBatch]:
        _, _, size, _ = _CHUNK.unpack_from(body, 0)
        compression, pos = _string(body, _CHUNK.size, len(body))
        (n,) = _U64.unpack_from(body, pos)
        pos += 8
        if pos + n > len(body):
            raise ScanRefused("chunk records past the chunk")
        records: bytes | memoryview = memoryview(body)[pos:pos + n]
        if compression == "zstd":
            try:
                records = zstandard.ZstdDecompressor().decompress(records, max_output_size=size)
            except zstandard.ZstdError as exc:
                raise ScanRefused(f"zstd: {exc}") from None
        elif compression != "":
            raise ScanRefused(f"chunk compression {compression!r}")
        if len(records) != size:
            raise ScanRefused("chunk size differs from its header")
        yield from self._index(records)

    def _index(self, buf: bytes | memoryview) -> Iterator[MessageBatch]:
        """Walk the records of ``buf``: where the wanted messages lie, one batch per topic.

        The plain walk reads each record's header in Python. With ``periodic`` (the default), once the
        records repeat a short pattern of messages (the same channels, the same lengths, as fixed-layout
        messages logged at steady rates do), :func:`_leap` confirms the rest of the pattern in whole-array
        operations and the walk resumes where it breaks; the records found are the same."""
        spots: dict[int, list[int]] = {cid: [] for cid in self._keep}  # (start, end, log time) triples
        leapt: dict[int, list[np.ndarray]] = {cid: [] for cid in self._keep}
        unpack_message, unpack_record = _RECORD_MESSAGE.unpack_from, _RECORD.unpack_from
        pos, end = 0, len(buf)
        recent: list[tuple[int, int, int]] = []  # (position, length, channel) of the latest message records
        while pos + 9 <= end:
            if pos + _RECORD_MESSAGE.size <= end:
                op, length, channel, _, log_ns = unpack_message(buf, pos)
            else:
                (op, length), channel = unpack_record(buf, pos), -1
            nxt = pos + 9 + length
            if nxt > end:
                raise ScanRefused("record past its container")
            if op == OP_MESSAGE:
                mine = spots.get(channel)
                if mine is not None:
                    mine += (pos + MESSAGE_HEAD, nxt, log_ns)
                if self.periodic:
                    recent.append((pos, length, channel))
                    if len(recent) == _PATTERN_RECORDS:
                        nxt = self._leap(buf, recent, nxt, spots, leapt)
                        recent = []
            else:
                recent = []
                if op == OP_CHANNEL:
                    self._channel(buf, pos + 9, nxt)
                    for cid in self._keep:
                        spots.setdefault(cid, [])
                        leapt.setdefault(cid, [])
            pos = nxt
        for cid, rest in spots.items():
            parts = [*leapt[cid], np.array(rest, dtype=np.int64).reshape(-1, 3)]
            table = np.concatenate(parts) if len(parts) > 1 else parts[0]
            if len(table):
                yield self._batch(cid, buf, table)

    def _leap(self, buf: bytes | memoryview, recent: list[tuple[int, int, int]], pos: int,
              spots: dict[int, list[int]], leapt: dict[int, list[np.ndarray]]) -> int:
        """From ``pos`` (after the ``recent`` message records): the records that continue their shortest
        repeating pattern, each confirmed by its opcode, length and channel; returns where they end."""
        pattern = _period(recent)
        if pattern is None or min(r[1] for r in pattern) < MESSAGE_HEAD - 9:
            return pos
        lengths = np.array([r[1] for r in pattern], dtype=np.int64)
        channels = np.array([r[2] for r in pattern], dtype=np.int64)
        offsets = np.concatenate([[0], np.cumsum(9 + lengths)[:-1]])
        span = int(np.sum(9 + lengths))
        repeats = (len(buf) - pos) // span
        if repeats < 1:
            return pos
        data = np.frombuffer(buf, dtype=np.uint8)
        at = (pos + span * np.arange(repeats)[:, None] + offsets[None, :]).ravel()  # predicted record starts
        ok = ((data[at] == OP_MESSAGE) & (_u64_at(data, at + 1) == np.tile(lengths.astype(np.uint64), repeats))
              & (_u16_at(data, at + 9) == np.tile(channels, repeats)))
        good = len(at) if ok.all() else int(np.argmin(ok))  # the chain holds up to its first miss
        good -= good % len(pattern)  # whole patterns only (the plain walk takes the rest)
        if not good:
            return pos
        at = at[:good]
        chan = np.tile(channels, good // len(pattern))
        ends = at + 9 + np.tile(lengths, good // len(pattern))
        times = _u64_at(data, at + 15)
        if (times >= 1 << 63).any():
            raise ScanRefused("log time beyond int64")
        log_ns = times.astype(np.int64)
        for cid, mine in spots.items():
            sel = chan == cid
            if sel.any():
                leapt[cid].append(np.array(mine, dtype=np.int64).reshape(-1, 3))  # what came before, first
                mine.clear()
                leapt[cid].append(np.stack([at[sel] + MESSAGE_HEAD, ends[sel], log_ns[sel]], axis=1))
        return int(at[-1] + 9 + lengths[-1])

    def _batch(self, cid: int, buf: bytes | memoryview, table: np.ndarray) -> MessageBatch:
        starts, ends, log_ns = table[:, 0], table[:, 1], table[:, 2]
        if (ends < starts).any():
            raise ScanRefused("message record shorter than its header")
        if log_ns[0] < self._last.get(cid, -1) or (np.diff(log_ns) < 0).any():
            raise ScanRefused("message times go backwards")
        self._last[cid] = int(log_ns[-1])
        return MessageBatch(self._keep[cid], buf, starts, ends, log_ns)


def _period(recent: list[tuple[int, int, int]]) -> list[tuple[int, int, int]] | None:
    """The shortest pattern of (position, length, channel) that the last records repeat twice, contiguously."""
    for p in range(1, len(recent) // 2 + 1):
        last, before = recent[-p:], recent[-2 * p:-p]
        if all(a[1:] == b[1:] for a, b in zip(last, before)) and before[-1][0] + 9 + before[-1][1] == last[0][0]:
            return last
    return None


def _u64_at(data: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Little-endian unsigned 64-bit words at the byte offsets ``at`` (any alignment)."""
    return np.ascontiguousarray(data[at[:, None] + np.arange(8)]).view("<u8")[:, 0]


def _u16_at(data: np.ndarray, at: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(data[at[:, None] + np.arange(2)]).view("<u2")[:, 0].astype(np.int64)


def _read_exactly(f: BinaryIO, n: int) -> bytes:
    data = f.read(n)
    if len(data) != n:
        raise ScanRefused("record past its container")
    return data
