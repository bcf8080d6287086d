"""The table reader's first step: verify a file's bytes and decode them (TableError names the problem).

The C++ reader ``runtime/include/impact/table.hpp`` mirrors :func:`decode_table` check for check.
"""
from __future__ import annotations

import math
import struct
import zlib
from dataclasses import dataclass
from typing import Any

import numpy as np

from impact.errors import TableError
from impact.tables.axis import Axis, AxisKind
from impact.tables.layout import (
    ALIGN,
    AXIS_RECORD,
    CHANNEL_RECORD,
    CHECKSUM,
    CHECKSUM_SIZE,
    DTYPE_NUMPY,
    FILE_LENGTH_FIELD,
    FIXED_HEADER,
    FIXED_HEADER_SIZE,
    FORMAT_VERSION,
    MAGIC,
    MAX_AXES,
    MIN_CHANNEL_RECORD,
    MIN_LABEL,
    STRING_LENGTH,
    VERSION_FIELD,
    Channel,
    DType,
    TableContents,
)
from impact.tables.strict_json import loads_object
from impact.tables.validate import check_contents


@dataclass(frozen=True)
class _Header:
    """The fixed header's fields that the rest of the decoding needs."""

    header_len: int
    n_axes: int
    n_channels: int
    margin: float
    meta_len: int
    checksum: int


def _length_mismatch(data: bytes, file_len: int, where: str) -> None:
    """Raise the error for a file whose size differs from its header's length field (bytes 16-23)."""
    size = len(data)
    sizes = f"{size} bytes, the header says {file_len}"
    real = data[:16] + FILE_LENGTH_FIELD.pack(size) + data[24:size - CHECKSUM_SIZE]
    if zlib.crc32(real) == CHECKSUM.unpack_from(data, size - CHECKSUM_SIZE)[0]:
        raise TableError(f"{where}: the length field of the header is corrupt (the file has {sizes}; the checksum "
                         "matches the real size); copy it again or rebuild it")
    if size < file_len:
        raise TableError(f"{where}: file is truncated or its length field is corrupt ({sizes}); "
                         "copy it again or rebuild it")
    raise TableError(f"{where}: file has {size - file_len} unexpected bytes after its end, or its length field is "
                     f"corrupt ({sizes}); copy it again or rebuild it")


class _Cursor:
    """Reads the header's records in order, never past the header's end."""

    def __init__(self, data: bytes, start: int, end: int, where: str) -> None:
        self.data, self.pos, self.end, self.where = data, start, end, where

    def take(self, n: int, what: str) -> bytes:
        if self.pos + n > self.end:
            raise TableError(f"{self.where}: header is malformed: {what} runs past the header's end "
                             f"(byte {self.pos}); the file is damaged or not written by impact")
        out = self.data[self.pos:self.pos + n]
        self.pos += n
        return out

    def unpack(self, fmt: struct.Struct, what: str) -> tuple[Any, ...]:
        return fmt.unpack(self.take(fmt.size, what))

    def string(self, what: str) -> str:
        (n,) = STRING_LENGTH.unpack(self.take(STRING_LENGTH.size, what))
        raw = self.take(n, what)
        try:
            return raw.decode("utf-8")
        except UnicodeDecodeError:
            raise TableError(f"{self.where}: header is malformed: {what} is not UTF-8") from None


def _fixed_header(data: bytes, where: str) -> _Header:
    """Magic, version, size, checksum and the fixed header's fields, in the order the C++ reader checks them."""
    size = len(data)
    if size < len(MAGIC) or data[:len(MAGIC)] != MAGIC:
        if size < len(MAGIC) and MAGIC.startswith(data):
            raise TableError(f"{where}: file is truncated ({size} bytes); rebuild or copy it again")
        raise TableError(f"{where}: not an impact table (wrong magic bytes {data[:8]!r}, expected {MAGIC!r})")
    if size < len(MAGIC) + VERSION_FIELD.size:
        raise TableError(f"{where}: file is truncated ({size} bytes); rebuild or copy it again")
    (version,) = VERSION_FIELD.unpack_from(data, len(MAGIC))
    if version != FORMAT_VERSION:
        raise TableError(f"{where}: format version {version} is not supported (this reader reads version "
                         f"{FORMAT_VERSION}); rebuild the table with this version of impact")
    if size < FIXED_HEADER_SIZE + CHECKSUM_SIZE:
        raise TableError(f"{where}: file is truncated ({size} bytes); rebuild or copy it again")
    (_, _, header_len, file_len, n_axes, n_channels, margin, meta_len, reserved) = FIXED_HEADER.unpack_from(data)
    if size != file_len:
        _length_mismatch(data, file_len, where)
    (stored_crc,) = CHECKSUM.unpack_from(data, size - CHECKSUM_SIZE)
    crc = zlib.crc32(memoryview(data)[:size - CHECKSUM_SIZE])
    if crc != stored_crc:
        raise TableError(f"{where}: checksum mismatch (stored {stored_crc:08x}, computed {crc:08x}); "
                         "the file is corrupted")
    if reserved != 0 or header_len % ALIGN or not FIXED_HEADER_SIZE <= header_len <= size - CHECKSUM_SIZE:
        raise TableError(f"{where}: header is malformed (header length {header_len}, reserved {reserved})")
    if not 1 <= n_axes <= MAX_AXES:
        raise TableError(f"{where}: header is malformed: {n_axes} axes (1 to {MAX_AXES} allowed)")
    return _Header(header_len, n_axes, n_channels, margin, meta_len, stored_crc)


def _axes(cur: _Cursor, n_axes: int, payload_end: int) -> list[Axis]:
    where = cur.where
    axes = []
    n_nodes = 1
    for i in range(n_axes):
        name = cur.string(f"name of axis {i}")
        unit = cur.string(f"unit of axis {name!r}")
        kind_code, count, lo, hi = cur.unpack(AXIS_RECORD, f"record of axis {name!r}")
        if kind_code not in (AxisKind.REGULAR, AxisKind.DISCRETE):
            raise TableError(f"{where}: header is malformed: axis {name!r} has unknown kind {kind_code}")
        kind = AxisKind(kind_code)
        labels: tuple[str, ...] = ()
        if kind == AxisKind.DISCRETE:
            if count > (cur.end - cur.pos) // MIN_LABEL:
                raise TableError(f"{where}: header is malformed: axis {name!r} claims {count} labels, more than the "
                                 "header holds (its count field is corrupt)")
            labels = tuple(cur.string(f"label {j} of axis {name!r}") for j in range(count))
        axes.append(Axis(name, unit, kind, count, lo, hi, labels))
        n_nodes *= max(count, 1)
        if n_nodes > payload_end:  # every node has a byte in the status block
            raise TableError(f"{where}: header is malformed: the axis counts give more nodes than the file holds "
                             "(a count field is corrupt)")
    return axes


def _channels(cur: _Cursor, head: _Header, shape: tuple[int, ...],
              payload_end: int) -> tuple[list[Channel], dict[str, np.ndarray]]:
    where = cur.where
    n_nodes = math.prod(shape)
    if head.n_channels > (cur.end - cur.pos) // MIN_CHANNEL_RECORD:
        raise TableError(f"{where}: header is malformed: it claims {head.n_channels} channels, more than the header "
                         "holds (the channel count field is corrupt)")
    chans = []
    blocks: dict[str, np.ndarray] = {}
    spans_of: list[tuple[int, int, str]] = []
    for i in range(head.n_channels):
        name = cur.string(f"name of channel {i}")
        unit = cur.string(f"unit of channel {name!r}")
        dtype_code, offset, nbytes = cur.unpack(CHANNEL_RECORD, f"record of channel {name!r}")
        if dtype_code not in (DType.FLOAT32, DType.UINT8):
            raise TableError(f"{where}: header is malformed: channel {name!r} has unknown dtype {dtype_code}")
        dtype = DType(dtype_code)
        np_dtype = DTYPE_NUMPY[dtype]
        if nbytes != n_nodes * np_dtype.itemsize or offset % ALIGN or offset < head.header_len \
                or offset + nbytes > payload_end:
            raise TableError(f"{where}: header is malformed: channel {name!r} block (offset {offset}, "
                             f"{nbytes} bytes) does not fit {n_nodes} nodes inside the payload")
        blocks[name] = np.frombuffer(cur.data, dtype=np_dtype, count=n_nodes, offset=offset).reshape(shape)
        chans.append(Channel(name, unit, dtype))
        spans_of.append((offset, offset + nbytes, name))
    spans = sorted(spans_of)
    for (_, end_a, name_a), (start_b, _, name_b) in zip(spans, spans[1:]):
        if start_b < end_a:
            raise TableError(f"{where}: header is malformed: blocks of channels {name_a!r} and {name_b!r} overlap")
    return chans, blocks


def _metadata(cur: _Cursor, head: _Header) -> dict[str, Any]:
    where = cur.where
    meta_raw = cur.take(head.meta_len, "metadata")
    if any(cur.data[cur.pos:head.header_len]):
        raise TableError(f"{where}: header is malformed: padding after the metadata is not zero")
    try:
        return loads_object(meta_raw.decode("utf-8")) if head.meta_len else {}
    except UnicodeDecodeError:
        raise TableError(f"{where}: metadata is not UTF-8 (the metadata must be a strict JSON object)") from None
    except ValueError as exc:
        raise TableError(f"{where}: metadata is not a strict JSON object: {exc}") from None


def decode_table(data: bytes, where: str = "table") -> TableContents:
    """Verify and decode a table file's bytes; :class:`TableError` names the problem."""
    head = _fixed_header(data, where)
    payload_end = len(data) - CHECKSUM_SIZE
    cur = _Cursor(data, FIXED_HEADER_SIZE, head.header_len, where)
    axes = _axes(cur, head.n_axes, payload_end)
    shape = tuple(a.count for a in axes)
    chans, blocks = _channels(cur, head, shape, payload_end)
    metadata = _metadata(cur, head)
    check_contents(axes, chans, blocks, head.margin, where)
    return TableContents(tuple(axes), tuple(chans), blocks, metadata, head.margin, FORMAT_VERSION, len(data),
                         head.checksum)
