"""The table writer: validated contents to the file's bytes (deterministic), written atomically."""
from __future__ import annotations

import json
import zlib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from impact.atomic import write_bytes_atomic
from impact.errors import TableError
from impact.tables.axis import Axis
from impact.tables.layout import (
    AXIS_RECORD,
    CHANNEL_RECORD,
    CHECKSUM,
    CHECKSUM_SIZE,
    DTYPE_NUMPY,
    FIXED_HEADER,
    FIXED_HEADER_SIZE,
    FORMAT_VERSION,
    MAGIC,
    MAX_STRING,
    STANDARD_CHANNELS,
    STRING_LENGTH,
    Channel,
    DType,
    pad,
)
from impact.tables.validate import check_axis, check_contents


def _string(text: str, what: str) -> bytes:
    raw = text.encode("utf-8")
    if len(raw) > MAX_STRING:
        raise TableError(f"{what} is {len(raw)} bytes long; at most {MAX_STRING} are allowed")
    return STRING_LENGTH.pack(len(raw)) + raw


def _json_default(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"metadata value of type {type(value).__name__} cannot be written as JSON")


def encode_metadata(metadata: Mapping[str, Any]) -> bytes:
    """Canonical JSON (sorted keys, no spaces, no NaN): the same dict gives the same bytes."""
    try:
        text = json.dumps(dict(metadata), sort_keys=True, separators=(",", ":"), ensure_ascii=False,
                          allow_nan=False, default=_json_default)
    except (TypeError, ValueError) as exc:
        raise TableError(f"table metadata cannot be written: {exc}") from None
    return text.encode("utf-8")


def _channel_dtype(name: str, values: np.ndarray) -> DType:
    if name in STANDARD_CHANNELS:
        return STANDARD_CHANNELS[name][1]
    return DType.UINT8 if values.dtype.kind in "biu" else DType.FLOAT32


def _as_block(name: str, values: Any, shape: tuple[int, ...], dtype: DType) -> np.ndarray:
    array = np.asarray(values)
    if array.shape != shape:
        raise TableError(f"channel {name!r} has shape {array.shape}; the axes need {shape}")
    if dtype == DType.UINT8:
        if array.dtype.kind == "f" and not np.all(np.isfinite(array)):
            raise TableError(f"channel {name!r} holds codes that are not finite")
        if array.size and (np.any(array < 0) or np.any(array > 255) or np.any(array != np.round(array))):
            raise TableError(f"channel {name!r} holds codes that are not integers in 0..255")
        return np.ascontiguousarray(array, dtype=DTYPE_NUMPY[dtype])
    if array.dtype.kind not in "biuf":
        raise TableError(f"channel {name!r} is not numeric (dtype {array.dtype})")
    return np.ascontiguousarray(array, dtype=DTYPE_NUMPY[dtype])


def _blocks(channels: Mapping[str, Any], shape: tuple[int, ...],
            units: Mapping[str, str]) -> tuple[list[Channel], dict[str, np.ndarray]]:
    """The channels' records and their blocks (typed, C order), in the caller's order."""
    blocks: dict[str, np.ndarray] = {}
    chans: list[Channel] = []
    for name, values in channels.items():
        array = np.asarray(values)
        dtype = _channel_dtype(name, array)
        unit = STANDARD_CHANNELS[name][0] if name in STANDARD_CHANNELS else units.get(name, "")
        if name in STANDARD_CHANNELS and name in units and units[name] != unit:
            raise TableError(f"channel {name!r} has the fixed unit {unit!r}, not {units[name]!r}")
        blocks[name] = _as_block(name, array, shape, dtype)
        chans.append(Channel(str(name), unit, dtype))
    return chans, blocks


def _axis_records(axes: Sequence[Axis]) -> bytes:
    out = b""
    for a in axes:
        out += _string(a.name, f"axis name {a.name!r}") + _string(a.unit, f"unit of axis {a.name!r}")
        out += AXIS_RECORD.pack(int(a.kind), a.count, a.min, a.max)
        for label in a.labels:
            out += _string(label, f"label {label!r}")
    return out


def _channel_records(chans: Sequence[Channel], blocks: Mapping[str, np.ndarray],
                     header_len: int) -> tuple[bytes, bytes, int]:
    """Channel records, the payload (each block 16-aligned) and the offset of the payload's end."""
    offset = header_len
    records = b""
    payload = bytearray()
    for c in chans:
        raw = blocks[c.name].tobytes(order="C")
        records += _string(c.name, "channel name") + _string(c.unit, "channel unit")
        records += CHANNEL_RECORD.pack(int(c.dtype), offset, len(raw))
        payload += raw
        offset += len(raw)
        if c is not chans[-1]:
            payload += bytes(pad(offset))
            offset += pad(offset)
    return records, bytes(payload), offset


def encode_table(axes: Sequence[Axis], channels: Mapping[str, Any], metadata: Mapping[str, Any] | None = None,
                 margin: float = 0.0, units: Mapping[str, str] | None = None) -> bytes:
    """The file's bytes. Deterministic: the same inputs give the same bytes.

    ``channels`` maps names to arrays shaped by the axis counts; ``units``
    gives units of non-standard channels (standard ones have fixed units).
    Raises :class:`TableError` naming the first rule broken.
    """
    axes = tuple(axes)
    shape = tuple(a.count for a in axes)
    for axis in axes:
        check_axis(axis, "table")
    chans, blocks = _blocks(channels, shape, dict(units or {}))
    margin = float(margin)
    check_contents(axes, chans, blocks, margin, "table")

    meta = encode_metadata(metadata or {})
    axis_bytes = _axis_records(axes)
    channel_len = sum(len(_string(c.name, "channel name")) + len(_string(c.unit, "channel unit"))
                      + CHANNEL_RECORD.size for c in chans)
    header_len = FIXED_HEADER_SIZE + len(axis_bytes) + channel_len + len(meta)
    header_len += pad(header_len)
    channel_bytes, payload, end = _channel_records(chans, blocks, header_len)
    file_len = end + CHECKSUM_SIZE
    head = FIXED_HEADER.pack(MAGIC, FORMAT_VERSION, header_len, file_len, len(axes), len(chans), margin,
                             len(meta), 0)
    head += axis_bytes + channel_bytes + meta
    head += bytes(header_len - len(head))
    body = head + payload
    if len(body) + CHECKSUM_SIZE != file_len:  # pragma: no cover - the layout above guarantees it
        raise TableError(f"table: internal error, {len(body) + CHECKSUM_SIZE} bytes written for {file_len}")
    return body + CHECKSUM.pack(zlib.crc32(body))


def write_table(path: Path | str, axes: Sequence[Axis], channels: Mapping[str, Any],
                metadata: Mapping[str, Any] | None = None, force: bool = False, *, margin: float = 0.0,
                units: Mapping[str, str] | None = None) -> None:
    """Write a table file atomically (no partial file on failure; refuses an existing file unless ``force``)."""
    data = encode_table(axes, channels, metadata, margin=margin, units=units)
    write_bytes_atomic(path, data, force=force)
