"""The safe-velocity table file: byte layout, writer and validation.

One little-endian binary file, readable from C++ with ``memcpy`` and no parser
library. ``docs/table-format.md`` documents it byte by byte; this module is the
reference implementation (``encode_table`` / ``decode_table``) and the C++
reader ``runtime/include/impact/table.hpp`` mirrors ``decode_table``.

Layout (version 1)::

    fixed header (48 bytes) | axis records | channel records | metadata JSON
    | zero padding to a multiple of 16 | channel blocks (each 16-aligned) | CRC-32

Strings are a ``u16`` byte length followed by that many UTF-8 bytes.
"""
from __future__ import annotations

import enum
import json
import math
import struct
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from impact.atomic import write_bytes_atomic
from impact.errors import TableError
from impact.tables.strict_json import loads_object

MAGIC = b"IMPTABLE"
FORMAT_VERSION = 1
FIXED_HEADER = struct.Struct("<8sIIQIIdII")  # magic, version, header_len, file_len, n_axes, n_ch, margin, meta_len, reserved
FIXED_HEADER_SIZE = FIXED_HEADER.size  # 48
CHECKSUM_SIZE = 4
ALIGN = 16
MAX_AXES = 8  # the C++ reader keeps 2**MAX_AXES corner values on the stack
MAX_STRING = 0xFFFF
MAX_COUNT = 2 ** 30  # nodes per axis (both readers)
MAX_MARGIN = float(np.finfo(np.float32).max)  # m/s: the margin is rounded to float32 for lookups
_MIN_CHANNEL_RECORD = 2 + 2 + 4 + 8 + 8  # two empty strings, dtype + padding, offset, nbytes
_MIN_LABEL = 2  # an empty string


class AxisKind(enum.IntEnum):
    """How an axis is queried: interpolated (regular) or indexed exactly (discrete)."""

    REGULAR = 0
    DISCRETE = 1


class DType(enum.IntEnum):
    """Element type of a channel block."""

    FLOAT32 = 1
    UINT8 = 2


DTYPE_NUMPY: dict[DType, np.dtype[Any]] = {DType.FLOAT32: np.dtype("<f4"), DType.UINT8: np.dtype("u1")}


class Status(enum.IntEnum):
    """Status of a lookup (codes 0-3, 9-11) or of a grid node (0, 4-7); same codes in C++.

    A lookup whose status is not ``OK`` returns the value 0.
    """

    OK = 0
    OUT_OF_RANGE = 1  # a continuous coordinate lies outside [min, max] of its axis
    BAD_INDEX = 2  # a discrete coordinate is not an integer in [0, count - 1]
    NOT_FINITE = 3  # a coordinate is NaN or infinite
    UNREACHABLE = 4  # node: inverse kinematics found no configuration
    INFEASIBLE = 5  # node: the planning problem has no feasible solution
    SOLVER_FAILED = 6  # node: the solver failed (neither optimum nor proof of infeasibility)
    NOT_COMPUTED = 7  # node: never computed
    NOT_OPEN = 8  # C++ only: lookup on a table that is not open
    BAD_QUERY = 9  # the query does not fit the table (C++: wrong coordinate count or channel)
    POSTURE_MISMATCH = 10  # posture-checked lookup: a measured joint angle is outside the certified tolerance
    POSTURE_UNAVAILABLE = 11  # posture-checked lookup on a table without posture data (an older build)


NODE_STATUSES = frozenset({Status.OK, Status.UNREACHABLE, Status.INFEASIBLE, Status.SOLVER_FAILED,
                           Status.NOT_COMPUTED})

# Channels with a fixed meaning; others may be added (float32 or uint8).
STANDARD_CHANNELS: dict[str, tuple[str, DType]] = {
    "v_safe": ("m/s", DType.FLOAT32),  # conservative value that lookups interpolate
    "v_max": ("m/s", DType.FLOAT32),  # raw optimum at the node
    "effective_mass": ("kg", DType.FLOAT32),
    "binding": ("", DType.UINT8),  # code of the binding limit (defined by the builder)
    "status": ("", DType.UINT8),  # node status, a NODE_STATUSES code
    "posture_tolerance": ("rad", DType.FLOAT32),  # certified posture tolerance at the node (docs/tables.md)
}
# Posture channels "q_node_<i>" (float32, rad): joint i's angle (0-based, robot order) at the node; see reader.
POSTURE_CHANNEL_PREFIX = "q_node_"
REQUIRED_CHANNELS = ("v_safe", "status")


@dataclass(frozen=True)
class Axis:
    """One grid axis.

    A regular axis has ``count`` nodes evenly spaced from ``min`` to ``max``
    (inclusive; ``count == 1`` needs ``min == max``) and is interpolated. A
    discrete axis (e.g. material files) is indexed by an integer ``0..count-1``
    and has one label per node; its ``min``/``max`` are ``0``/``count - 1``.
    """

    name: str
    unit: str
    kind: AxisKind
    count: int
    min: float
    max: float
    labels: tuple[str, ...] = ()

    @staticmethod
    def regular(name: str, unit: str, min: float, max: float, count: int) -> Axis:
        return Axis(name, unit, AxisKind.REGULAR, int(count), float(min), float(max))

    @staticmethod
    def discrete(name: str, labels: Sequence[str], unit: str = "") -> Axis:
        labels = tuple(str(s) for s in labels)
        return Axis(name, unit, AxisKind.DISCRETE, len(labels), 0.0, float(len(labels) - 1), labels)

    def nodes(self) -> np.ndarray:
        """Node coordinates (float64): ``min + (max - min) * j / (count - 1)``, the last one exactly ``max``;
        indices ``0..count-1`` for a discrete axis."""
        if self.kind == AxisKind.DISCRETE or self.count == 1:
            return np.arange(self.count, dtype=np.float64) + (self.min if self.kind == AxisKind.REGULAR else 0.0)
        nodes = self.min + (self.max - self.min) * np.arange(self.count, dtype=np.float64) / (self.count - 1)
        nodes[-1] = self.max  # exactly the bound (the formula can round past it)
        return nodes

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"name": self.name, "unit": self.unit, "kind": self.kind.name.lower(),
                               "count": self.count}
        if self.kind == AxisKind.REGULAR:
            out.update(min=self.min, max=self.max)
        else:
            out["labels"] = list(self.labels)
        return out


@dataclass(frozen=True)
class Channel:
    """One channel: a block of ``prod(counts)`` values in C order over the axes."""

    name: str
    unit: str
    dtype: DType

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "unit": self.unit, "dtype": self.dtype.name.lower()}


@dataclass(frozen=True)
class TableContents:
    """Everything a table file holds, decoded and validated."""

    axes: tuple[Axis, ...]
    channels: tuple[Channel, ...]
    data: dict[str, np.ndarray]  # name -> array shaped by the axis counts (read-only)
    metadata: dict[str, Any]
    margin: float  # m/s, subtracted from interpolated v_safe
    version: int = FORMAT_VERSION
    size: int = 0
    checksum: int = 0
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(a.count for a in self.axes)


# ----------------------------------------------------------------------------- encoding


def _string(text: str, what: str) -> bytes:
    raw = text.encode("utf-8")
    if len(raw) > MAX_STRING:
        raise TableError(f"{what} is {len(raw)} bytes long; at most {MAX_STRING} are allowed")
    return struct.pack("<H", len(raw)) + raw


def _pad(n: int) -> int:
    return (-n) % ALIGN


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


def _check_axis(axis: Axis, where: str) -> None:
    if not axis.name:
        raise TableError(f"{where}: an axis has an empty name")
    if not 1 <= axis.count <= MAX_COUNT:
        raise TableError(f"{where}: axis {axis.name!r} has {axis.count} nodes; it needs 1 to {MAX_COUNT}")
    if axis.kind == AxisKind.REGULAR:
        if not (math.isfinite(axis.min) and math.isfinite(axis.max)):
            raise TableError(f"{where}: axis {axis.name!r} has a bound that is not finite")
        if axis.count == 1 and axis.min != axis.max:
            raise TableError(f"{where}: axis {axis.name!r} has 1 node but min {axis.min} != max {axis.max}")
        if axis.count >= 2 and not axis.min < axis.max:
            raise TableError(f"{where}: axis {axis.name!r} needs min < max, got [{axis.min}, {axis.max}]")
        if axis.count >= 2 and not math.isfinite(axis.max - axis.min):
            raise TableError(f"{where}: axis {axis.name!r} spans [{axis.min}, {axis.max}], whose width overflows "
                             "a double; give a range whose width is finite")
        if axis.count >= 2 and not np.all(np.diff(axis.nodes()) > 0.0):
            raise TableError(f"{where}: axis {axis.name!r} has {axis.count} nodes in [{axis.min}, {axis.max}], "
                             "closer than the double resolution (degenerate spacing); use fewer nodes or a wider range")
        if axis.labels:
            raise TableError(f"{where}: regular axis {axis.name!r} must not have labels")
    elif axis.kind == AxisKind.DISCRETE:
        if len(axis.labels) != axis.count:
            raise TableError(f"{where}: discrete axis {axis.name!r} has {len(axis.labels)} labels "
                             f"for {axis.count} nodes")
        if axis.min != 0.0 or axis.max != float(axis.count - 1):
            raise TableError(f"{where}: discrete axis {axis.name!r} must span 0..{axis.count - 1}")
    else:  # pragma: no cover - enum guards it
        raise TableError(f"{where}: axis {axis.name!r} has an unknown kind {axis.kind}")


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


def check_contents(axes: Sequence[Axis], channels: Sequence[Channel], data: Mapping[str, np.ndarray],
                   margin: float, where: str) -> None:
    """The rules every table obeys; the writer and both readers enforce the same ones."""
    if not 1 <= len(axes) <= MAX_AXES:
        raise TableError(f"{where}: a table needs 1 to {MAX_AXES} axes, got {len(axes)}")
    names = [a.name for a in axes]
    if len(set(names)) != len(names):
        raise TableError(f"{where}: axis names repeat: {names}")
    for axis in axes:
        _check_axis(axis, where)
    if not (math.isfinite(margin) and 0.0 <= margin <= MAX_MARGIN):
        raise TableError(f"{where}: margin {margin} m/s must be finite, >= 0 and at most {MAX_MARGIN:g} "
                         "(lookups subtract it in float32)")
    ch_names = [c.name for c in channels]
    if len(set(ch_names)) != len(ch_names):
        raise TableError(f"{where}: channel names repeat: {ch_names}")
    for c in channels:
        if not c.name:
            raise TableError(f"{where}: a channel has an empty name")
        if c.name in STANDARD_CHANNELS and STANDARD_CHANNELS[c.name][1] != c.dtype:
            raise TableError(f"{where}: channel {c.name!r} must be {STANDARD_CHANNELS[c.name][1].name.lower()}")
    for required in REQUIRED_CHANNELS:
        if required not in ch_names:
            raise TableError(f"{where}: the table has no {required!r} channel (channels: {ch_names})")
    status = data["status"]
    bad = ~np.isin(status, np.array(sorted(NODE_STATUSES), dtype=np.uint8))
    if np.any(bad):
        raise TableError(f"{where}: channel 'status' holds {int(status[bad].flat[0])}, "
                         f"which is not a node status {sorted(int(s) for s in NODE_STATUSES)}")
    ok = status == Status.OK
    v_safe = data["v_safe"]
    if not np.all(np.isfinite(v_safe)):
        raise TableError(f"{where}: channel 'v_safe' holds values that are not finite")
    if np.any(v_safe[ok] < 0):
        raise TableError(f"{where}: channel 'v_safe' is negative at a node whose status is ok")
    for c in channels:
        if c.dtype == DType.FLOAT32:
            values = data[c.name]
            if np.any(np.isinf(values)) or not np.all(np.isfinite(values[ok])):
                raise TableError(f"{where}: channel {c.name!r} is not finite at a node whose status is ok "
                                 "(NaN is allowed only at nodes that are not ok)")
    if "v_max" in data and np.any(v_safe[ok] > data["v_max"][ok]):
        raise TableError(f"{where}: 'v_safe' exceeds 'v_max' at a node; v_safe must be the lowered value")


def encode_table(axes: Sequence[Axis], channels: Mapping[str, Any], metadata: Mapping[str, Any] | None = None,
                 margin: float = 0.0, units: Mapping[str, str] | None = None) -> bytes:
    """The file's bytes. Deterministic: the same inputs give the same bytes.

    ``channels`` maps names to arrays shaped by the axis counts; ``units``
    gives units of non-standard channels (standard ones have fixed units).
    Raises :class:`TableError` naming the first rule broken.
    """
    axes = tuple(axes)
    units = dict(units or {})
    shape = tuple(a.count for a in axes)
    for axis in axes:
        _check_axis(axis, "table")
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
    margin = float(margin)
    check_contents(axes, chans, blocks, margin, "table")

    meta = encode_metadata(metadata or {})
    axis_bytes = b""
    for a in axes:
        axis_bytes += _string(a.name, f"axis name {a.name!r}") + _string(a.unit, f"unit of axis {a.name!r}")
        axis_bytes += struct.pack("<B3xIdd", int(a.kind), a.count, a.min, a.max)
        for label in a.labels:
            axis_bytes += _string(label, f"label {label!r}")
    record = struct.Struct("<B3xQQ")
    channel_len = sum(len(_string(c.name, "channel name")) + len(_string(c.unit, "channel unit")) + record.size
                      for c in chans)
    header_len = FIXED_HEADER_SIZE + len(axis_bytes) + channel_len + len(meta)
    header_len += _pad(header_len)
    offset = header_len
    channel_bytes = b""
    payload = bytearray()
    for c in chans:
        raw = blocks[c.name].tobytes(order="C")
        channel_bytes += _string(c.name, "channel name") + _string(c.unit, "channel unit")
        channel_bytes += record.pack(int(c.dtype), offset, len(raw))
        payload += raw
        offset += len(raw)
        if c is not chans[-1]:
            payload += bytes(_pad(offset))
            offset += _pad(offset)
    file_len = offset + CHECKSUM_SIZE
    head = FIXED_HEADER.pack(MAGIC, FORMAT_VERSION, header_len, file_len, len(axes), len(chans), margin,
                             len(meta), 0)
    head += axis_bytes + channel_bytes + meta
    head += bytes(header_len - len(head))
    body = head + bytes(payload)
    assert len(body) + CHECKSUM_SIZE == file_len
    return body + struct.pack("<I", zlib.crc32(body))


def write_table(path: Path | str, axes: Sequence[Axis], channels: Mapping[str, Any],
                metadata: Mapping[str, Any] | None = None, force: bool = False, *, margin: float = 0.0,
                units: Mapping[str, str] | None = None) -> None:
    """Write a table file atomically (no partial file on failure; refuses an existing file unless ``force``)."""
    data = encode_table(axes, channels, metadata, margin=margin, units=units)
    write_bytes_atomic(path, data, force=force)


# ----------------------------------------------------------------------------- decoding


def _length_mismatch(data: bytes, file_len: int, where: str) -> None:
    """Raise the error for a file whose size differs from its header's length field (bytes 16-23)."""
    size = len(data)
    sizes = f"{size} bytes, the header says {file_len}"
    real = data[:16] + struct.pack("<Q", size) + data[24:size - CHECKSUM_SIZE]
    if zlib.crc32(real) == struct.unpack_from("<I", data, size - CHECKSUM_SIZE)[0]:
        raise TableError(f"{where}: the length field of the header is corrupt (the file has {sizes}; the checksum "
                         "matches the real size); copy it again or rebuild it")
    if size < file_len:
        raise TableError(f"{where}: file is truncated or its length field is corrupt ({sizes}); "
                         "copy it again or rebuild it")
    raise TableError(f"{where}: file has {size - file_len} unexpected bytes after its end, or its length field is "
                     f"corrupt ({sizes}); copy it again or rebuild it")


class _Cursor:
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
        (n,) = struct.unpack("<H", self.take(2, what))
        raw = self.take(n, what)
        try:
            return raw.decode("utf-8")
        except UnicodeDecodeError:
            raise TableError(f"{self.where}: header is malformed: {what} is not UTF-8") from None


_AXIS_REC = struct.Struct("<B3xIdd")
_CHANNEL_REC = struct.Struct("<B3xQQ")


def decode_table(data: bytes, where: str = "table") -> TableContents:
    """Verify and decode a table file's bytes; :class:`TableError` names the problem."""
    size = len(data)
    if size < len(MAGIC) or data[:len(MAGIC)] != MAGIC:
        if size < len(MAGIC) and MAGIC.startswith(data):
            raise TableError(f"{where}: file is truncated ({size} bytes); rebuild or copy it again")
        raise TableError(f"{where}: not an impact table (wrong magic bytes {data[:8]!r}, expected {MAGIC!r})")
    if size < len(MAGIC) + 4:
        raise TableError(f"{where}: file is truncated ({size} bytes); rebuild or copy it again")
    (version,) = struct.unpack_from("<I", data, len(MAGIC))
    if version != FORMAT_VERSION:
        raise TableError(f"{where}: format version {version} is not supported (this reader reads version "
                         f"{FORMAT_VERSION}); rebuild the table with this version of impact")
    if size < FIXED_HEADER_SIZE + CHECKSUM_SIZE:
        raise TableError(f"{where}: file is truncated ({size} bytes); rebuild or copy it again")
    (_, _, header_len, file_len, n_axes, n_channels, margin, meta_len, reserved) = FIXED_HEADER.unpack_from(data)
    if size != file_len:
        _length_mismatch(data, file_len, where)
    (stored_crc,) = struct.unpack_from("<I", data, size - CHECKSUM_SIZE)
    crc = zlib.crc32(memoryview(data)[:size - CHECKSUM_SIZE])
    if crc != stored_crc:
        raise TableError(f"{where}: checksum mismatch (stored {stored_crc:08x}, computed {crc:08x}); "
                         "the file is corrupted")
    if reserved != 0 or header_len % ALIGN or not FIXED_HEADER_SIZE <= header_len <= size - CHECKSUM_SIZE:
        raise TableError(f"{where}: header is malformed (header length {header_len}, reserved {reserved})")
    if not 1 <= n_axes <= MAX_AXES:
        raise TableError(f"{where}: header is malformed: {n_axes} axes (1 to {MAX_AXES} allowed)")
    cur = _Cursor(data, FIXED_HEADER_SIZE, header_len, where)
    payload_end = size - CHECKSUM_SIZE
    axes = []
    n_nodes = 1
    for i in range(n_axes):
        name = cur.string(f"name of axis {i}")
        unit = cur.string(f"unit of axis {name!r}")
        kind_code, count, lo, hi = cur.unpack(_AXIS_REC, f"record of axis {name!r}")
        if kind_code not in (AxisKind.REGULAR, AxisKind.DISCRETE):
            raise TableError(f"{where}: header is malformed: axis {name!r} has unknown kind {kind_code}")
        kind = AxisKind(kind_code)
        labels: tuple[str, ...] = ()
        if kind == AxisKind.DISCRETE:
            if count > (cur.end - cur.pos) // _MIN_LABEL:
                raise TableError(f"{where}: header is malformed: axis {name!r} claims {count} labels, more than the "
                                 "header holds (its count field is corrupt)")
            labels = tuple(cur.string(f"label {j} of axis {name!r}") for j in range(count))
        axes.append(Axis(name, unit, kind, count, lo, hi, labels))
        n_nodes *= max(count, 1)
        if n_nodes > payload_end:  # every node has a byte in the status block
            raise TableError(f"{where}: header is malformed: the axis counts give more nodes than the file holds "
                             "(a count field is corrupt)")
    shape = tuple(a.count for a in axes)
    n_nodes = math.prod(shape)
    if n_channels > (cur.end - cur.pos) // _MIN_CHANNEL_RECORD:
        raise TableError(f"{where}: header is malformed: it claims {n_channels} channels, more than the header "
                         "holds (the channel count field is corrupt)")
    chans = []
    blocks: dict[str, np.ndarray] = {}
    spans_of: list[tuple[int, int, str]] = []
    for i in range(n_channels):
        name = cur.string(f"name of channel {i}")
        unit = cur.string(f"unit of channel {name!r}")
        dtype_code, offset, nbytes = cur.unpack(_CHANNEL_REC, f"record of channel {name!r}")
        if dtype_code not in (DType.FLOAT32, DType.UINT8):
            raise TableError(f"{where}: header is malformed: channel {name!r} has unknown dtype {dtype_code}")
        dtype = DType(dtype_code)
        np_dtype = DTYPE_NUMPY[dtype]
        if nbytes != n_nodes * np_dtype.itemsize or offset % ALIGN or offset < header_len \
                or offset + nbytes > payload_end:
            raise TableError(f"{where}: header is malformed: channel {name!r} block (offset {offset}, "
                             f"{nbytes} bytes) does not fit {n_nodes} nodes inside the payload")
        block = np.frombuffer(data, dtype=np_dtype, count=n_nodes, offset=offset).reshape(shape)
        chans.append(Channel(name, unit, dtype))
        blocks[name] = block
        spans_of.append((offset, offset + nbytes, name))
    spans = sorted(spans_of)
    for (_, end_a, name_a), (start_b, _, name_b) in zip(spans, spans[1:]):
        if start_b < end_a:
            raise TableError(f"{where}: header is malformed: blocks of channels {name_a!r} and {name_b!r} overlap")
    meta_raw = cur.take(meta_len, "metadata")
    if any(cur.data[cur.pos:header_len]):
        raise TableError(f"{where}: header is malformed: padding after the metadata is not zero")
    try:
        metadata = loads_object(meta_raw.decode("utf-8")) if meta_len else {}
    except UnicodeDecodeError:
        raise TableError(f"{where}: metadata is not UTF-8 (the metadata must be a strict JSON object)") from None
    except ValueError as exc:
        raise TableError(f"{where}: metadata is not a strict JSON object: {exc}") from None
    check_contents(axes, chans, blocks, margin, where)
    return TableContents(tuple(axes), tuple(chans), blocks, metadata, margin, version, size, stored_crc)
