"""A lean, linear scan of the message records of one MCAP file: the fast twin of rosbags' MCAP storage.

rosbags reads an MCAP storage file through several layers of generators per message
(about 8 us each here). This scan walks the records once, in file order, and yields
``(topic, log_time_ns, payload)`` with the payload as a memoryview into the chunk it
came from: a handful of struct reads per message. It understands exactly what it needs
(Header, Schema, Channel, Message and uncompressed or zstd Chunk records; everything
else is skipped by its length) and raises :class:`ScanRefused` for anything else:
another compression, a record that runs past its container, message times that go
backwards within a topic (rosbags would reorder them). The caller then reads the file
the plain way. ``tests/test_columnar_decode.py`` checks both give the same streams.
"""
from __future__ import annotations

import struct
from collections.abc import Iterator
from pathlib import Path

MAGIC = b"\x89MCAP0\r\n"
OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_DATA_END = 0x03, 0x04, 0x05, 0x06, 0x0F
_RECORD = struct.Struct("<BQ")
_MESSAGE = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_CHUNK = struct.Struct("<QQQI")  # start, end, uncompressed size, uncompressed crc
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")


class ScanRefused(Exception):
    """The file uses something this scan does not handle: read it the plain way."""


def _string(buf: memoryview, pos: int, end: int) -> tuple[str, int]:
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    if pos + n > end:
        raise ScanRefused("string past its record")
    return bytes(buf[pos:pos + n]).decode(), pos + n


class McapScan:
    """Messages of the chosen topics, in file order; ``topics`` maps channel ids to topic names as found."""

    def __init__(self, path: Path, wanted: frozenset[str]) -> None:
        self.path, self.wanted = path, wanted
        self.topics: dict[int, str] = {}  # every channel seen
        self._keep: dict[int, str] = {}  # channels of wanted topics with CDR messages
        self._last: dict[int, int] = {}

    def messages(self) -> Iterator[tuple[str, int, memoryview]]:
        data = memoryview(self.path.read_bytes())
        if bytes(data[:8]) != MAGIC:
            raise ScanRefused("no MCAP magic")
        yield from self._records(data, 8, len(data), top=True)

    def _records(self, buf: memoryview, pos: int, end: int, top: bool) -> Iterator[tuple[str, int, memoryview]]:
        keep, last, unpack_record, unpack_message = self._keep, self._last, _RECORD.unpack_from, _MESSAGE.unpack_from
        while pos + 9 <= end:
            op, length = unpack_record(buf, pos)
            body, pos = pos + 9, pos + 9 + length
            if pos > end:
                raise ScanRefused("record past its container")
            if op == OP_MESSAGE:
                channel, _, log_ns, _ = unpack_message(buf, body)
                topic = keep.get(channel)
                if topic is not None:
                    if log_ns < last.get(channel, -1):
                        raise ScanRefused("message times go backwards")
                    last[channel] = log_ns
                    yield topic, log_ns, buf[body + 22:pos]
            elif op == OP_CHUNK and top:
                yield from self._chunk(buf, body, pos)
            elif op == OP_CHANNEL:
                self._channel(buf, body, pos)
            elif op == OP_DATA_END and top:
                return
        if top:
            raise ScanRefused("no DataEnd record: the file is truncated")

    def _channel(self, buf: memoryview, body: int, end: int) -> None:
        (cid,) = _U16.unpack_from(buf, body)
        topic, pos = _string(buf, body + 4, end)
        encoding, _ = _string(buf, pos, end)
        self.topics[cid] = topic
        if topic in self.wanted:
            if encoding != "cdr":
                raise ScanRefused(f"{topic}: message encoding {encoding!r}")
            self._keep[cid] = topic

    def _chunk(self, buf: memoryview, body: int, end: int) -> Iterator[tuple[str, int, memoryview]]:
        _, _, size, _ = _CHUNK.unpack_from(buf, body)
        compression, pos = _string(buf, body + _CHUNK.size, end)
        (n,) = _U64.unpack_from(buf, pos)
        pos += 8
        if pos + n > end:
            raise ScanRefused("chunk records past the chunk")
        records = buf[pos:pos + n]
        if compression == "zstd":
            import zstandard

            try:
                records = memoryview(zstandard.ZstdDecompressor().decompress(records, max_output_size=size))
            except zstandard.ZstdError as exc:
                raise ScanRefused(f"zstd: {exc}") from None
        elif compression != "":
            raise ScanRefused(f"chunk compression {compression!r}")
        if len(records) != size:
            raise ScanRefused("chunk size differs from its header")
        yield from self._records(records, 0, len(records), top=False)
