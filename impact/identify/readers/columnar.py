"""Whole-chunk decoding of JointState and WrenchStamped: the fast twin of rosbags' deserializer.

The plain path deserialises one message at a time (``typestore.deserialize_cdr`` or
``deserialize_ros1``) and hands the object to a collector. Here a chunk of raw
payloads of one topic is decoded at once: the layout of the chunk's first message
is walked field by field (CDR alignment rules, or ROS 1's packed layout), and the
chunk is accepted only when every message has the same length and the same bytes
outside the header stamp and the float64 fields (so the same joint names, frame
id and sequence counts). The floats are then numpy views over the joined bytes:
bit-identical to the deserializer. Any chunk whose layout cannot be proven that
way returns ``None``, and the caller falls back to the plain path for it.

``tests/test_columnar_decode.py`` checks both paths agree on every sample log and
every real log; ``bench/identify.py`` shows what it buys.
"""
from __future__ import annotations

import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

JOINT_FIELDS = ("position", "velocity", "effort")
Payload = bytes | memoryview  # one message's serialised bytes
_U32 = struct.Struct("<I")


@dataclass(frozen=True)
class JointColumns:
    """One chunk of sensor_msgs/JointState, decoded (``None``: the field is empty in every message)."""

    stamp_ns: np.ndarray  # int64, header stamps
    names: tuple[str, ...]
    frame_id: str
    values: dict[str, np.ndarray | None]  # position / velocity / effort -> (k, n) float64


@dataclass(frozen=True)
class WrenchColumns:
    """One chunk of geometry_msgs/WrenchStamped, decoded."""

    stamp_ns: np.ndarray
    frame_id: str
    force: np.ndarray  # (k, 3)
    torque: np.ndarray  # (k, 3)


class _Walker:
    """Offsets of the fields of one message (CDR: aligned from the body start; ROS 1: packed)."""

    def __init__(self, raw: bytes, ros1: bool) -> None:
        self.raw, self.ros1 = raw, ros1
        self.base = 0 if ros1 else 4  # the CDR encapsulation header precedes the body
        self.pos = self.base

    def align(self, n: int) -> None:
        if not self.ros1:
            rel = self.pos - self.base
            self.pos = self.base + ((rel + n - 1) & -n)

    def u32(self) -> int:
        self.align(4)
        if self.pos + 4 > len(self.raw):
            raise ValueError("short message")
        (value,) = _U32.unpack_from(self.raw, self.pos)
        self.pos += 4
        return int(value)

    def string(self) -> str:
        length = self.u32()
        end = self.pos + length
        if end > len(self.raw):
            raise ValueError("short string")
        text = self.raw[self.pos:end - (0 if self.ros1 else 1)]
        if not self.ros1 and (length == 0 or self.raw[end - 1] != 0):
            raise ValueError("CDR string without its terminating NUL")
        self.pos = end
        return text.decode()

    def header(self) -> tuple[int, str]:
        """Offset of the stamp (sec, nanosec as two 32-bit words) and the frame id."""
        if self.ros1:
            self.pos += 4  # seq
        self.align(4)
        stamp_at = self.pos
        self.pos += 8
        return stamp_at, self.string()

    def float64s(self, count: int, aligned_if_empty: bool = False) -> int:
        if count or aligned_if_empty:
            self.align(8)
        at = self.pos
        self.pos += 8 * count
        if self.pos > len(self.raw):
            raise ValueError("short float sequence")
        return at


@dataclass(frozen=True)
class _Layout:
    length: int
    stamp_at: int
    floats: tuple[tuple[int, int], ...]  # (offset, count) of each float64 block
    names: tuple[str, ...]
    frame_id: str
    ros1: bool

    def constant_mask(self) -> np.ndarray:
        """Bytes that must equal the first message's in every message of the chunk."""
        mask = np.ones(self.length, dtype=bool)
        mask[self.stamp_at:self.stamp_at + 8] = False
        if self.ros1:  # the header's sequence number (before the stamp) varies too
            mask[self.stamp_at - 4:self.stamp_at] = False
        for at, count in self.floats:
            mask[at:at + 8 * count] = False
        return mask


def _joint_layout(raw: bytes, ros1: bool) -> _Layout:
    w = _Walker(raw, ros1)
    stamp_at, frame_id = w.header()
    names = tuple(w.string() for _ in range(w.u32()))
    floats = []
    for _ in JOINT_FIELDS:
        count = w.u32()
        floats.append((w.float64s(count), count))
    if w.pos != len(raw):
        raise ValueError("trailing bytes")
    return _Layout(len(raw), stamp_at, tuple(floats), names, frame_id, ros1)


def _wrench_layout(raw: bytes, ros1: bool) -> _Layout:
    w = _Walker(raw, ros1)
    stamp_at, frame_id = w.header()
    at = w.float64s(6, aligned_if_empty=True)  # geometry_msgs/Wrench: two Vector3 of float64
    if w.pos != len(raw):
        raise ValueError("trailing bytes")
    return _Layout(len(raw), stamp_at, ((at, 6),), (), frame_id, ros1)


def payload_matrix(buffer: bytes | memoryview, starts: np.ndarray, ends: np.ndarray) -> np.ndarray | None:
    """The payloads ``buffer[starts[i]:ends[i]]`` as a (k, length) byte matrix when they share one
    length: a view when they are evenly spaced, else one gather. ``None`` when the lengths differ."""
    if not len(starts):
        return None
    length = int(ends[0] - starts[0])
    if length <= 0 or ((ends - starts) != length).any():
        return None
    data = np.frombuffer(buffer, dtype=np.uint8)
    if len(starts) > 1:
        stride = int(starts[1] - starts[0])
        if stride >= length and (np.diff(starts) == stride).all():
            return np.lib.stride_tricks.as_strided(data[int(starts[0]):], (len(starts), length), (stride, 1),
                                                   writeable=False)
    return np.asarray(np.lib.stride_tricks.sliding_window_view(data, length)[starts])


def _matrix(raws: Sequence[Payload] | np.ndarray) -> np.ndarray | None:
    if isinstance(raws, np.ndarray):
        return raws if raws.ndim == 2 and len(raws) else None
    if not raws or any(len(r) != len(raws[0]) for r in raws):
        return None
    return np.frombuffer(b"".join(raws), dtype=np.uint8).reshape(len(raws), len(raws[0]))


def _rows(raws: Sequence[Payload] | np.ndarray, layout_of: Callable[[bytes, bool], _Layout], ros1: bool
          ) -> tuple[_Layout, np.ndarray] | None:
    """The chunk as a (k, length) byte matrix when every message shares the first one's layout
    (``raws``: the payloads, or already their matrix)."""
    rows = _matrix(raws)
    if rows is None:
        return None
    first = rows[0].tobytes()
    if not ros1 and first[:2] != b"\x00\x01":  # only little-endian plain CDR
        return None
    try:
        layout = layout_of(first, ros1)
    except (ValueError, UnicodeDecodeError, struct.error):
        return None
    mask = layout.constant_mask()
    if not (rows[:, mask] == rows[0, mask]).all():
        return None
    return layout, rows


def _stamps(rows: np.ndarray, at: int, ros1: bool) -> np.ndarray:
    words = np.ascontiguousarray(rows[:, at:at + 8]).view("<u4")
    sec = words[:, 0].view("<i4") if not ros1 else words[:, 0]
    return sec.astype(np.int64) * 1_000_000_000 + words[:, 1].astype(np.int64)


def _floats(rows: np.ndarray, at: int, count: int) -> np.ndarray:
    return np.ascontiguousarray(rows[:, at:at + 8 * count]).view("<f8").astype(float, copy=False)


def decode_joint_states(raws: Sequence[Payload] | np.ndarray, ros1: bool) -> JointColumns | None:
    """A chunk of raw sensor_msgs/JointState payloads, or ``None`` when its layout is not uniform."""
    found = _rows(raws, _joint_layout, ros1)
    if found is None:
        return None
    layout, rows = found
    values = {key: (_floats(rows, at, count) if count else None) for key, (at, count) in zip(JOINT_FIELDS, layout.floats)}
    return JointColumns(_stamps(rows, layout.stamp_at, ros1), layout.names, layout.frame_id, values)


def decode_wrenches(raws: Sequence[Payload] | np.ndarray, ros1: bool) -> WrenchColumns | None:
    """A chunk of raw geometry_msgs/WrenchStamped payloads, or ``None`` when its layout is not uniform."""
    found = _rows(raws, _wrench_layout, ros1)
    if found is None:
        return None
    layout, rows = found
    ((at, _),) = layout.floats
    six = _floats(rows, at, 6)
    return WrenchColumns(_stamps(rows, layout.stamp_at, ros1), layout.frame_id, six[:, :3].copy(), six[:, 3:].copy())


CHUNK = 4096  # messages of one topic decoded together


class ColumnSink(Protocol):
    """A collector of readers.messages that takes decoded chunks as well as single messages."""

    def add(self, msg: Any, log_ns: int) -> None: ...  # a deserialised message (rosbags or mcap_ros2 object)

    def add_columns(self, columns: Any, log_ns: np.ndarray) -> bool: ...  # JointColumns or WrenchColumns


class ColumnBatcher:
    """Gathers one topic's raw payloads and moves each full chunk into its collector.

    ``collector.add_columns(columns, log_ns)`` takes a decoded chunk (returns False
    when it cannot, e.g. joints in another order); otherwise, and for chunks whose
    layout is not uniform, each message goes the plain way: ``deserialize`` then
    ``collector.add``.
    """

    def __init__(self, collector: ColumnSink, decode: Callable[[Sequence[Payload] | np.ndarray, bool], object | None],
                 deserialize: Callable[[Payload, str], object], msgtype: str, ros1: bool) -> None:
        self.collector, self.decode, self.deserialize = collector, decode, deserialize
        self.msgtype, self.ros1 = msgtype, ros1
        self.raws: list[Payload] = []
        self.logs: list[int] = []
        self.decoded = 0  # messages that took the whole-chunk path

    def add(self, raw: Payload, log_ns: int) -> None:
        self.raws.append(raw)
        self.logs.append(log_ns)
        if len(self.raws) >= CHUNK:
            self.flush()

    def add_batch(self, buffer: bytes | memoryview, starts: np.ndarray, ends: np.ndarray, log_ns: np.ndarray) -> None:
        """Messages found by the MCAP scan (payload ``i`` is ``buffer[starts[i]:ends[i]]``), decoded straight
        from the chunk's bytes when they share one layout; else one at a time, as :meth:`add` takes them."""
        self.flush()  # what came before, first
        rows = payload_matrix(buffer, starts, ends)
        columns = self.decode(rows, self.ros1) if rows is not None else None
        if columns is not None and self.collector.add_columns(columns, log_ns):
            self.decoded += len(starts)
            return
        view = memoryview(buffer)
        for a, b, t in zip(starts.tolist(), ends.tolist(), log_ns.tolist()):
            self.add(view[a:b], t)
        self.flush()

    def flush(self) -> None:
        if not self.raws:
            return
        raws, logs = self.raws, self.logs
        self.raws, self.logs = [], []
        columns = self.decode(raws, self.ros1)
        if columns is not None and self.collector.add_columns(columns, np.array(logs, dtype=np.int64)):
            self.decoded += len(raws)
            return
        add = self.collector.add
        for raw, log_ns in zip(raws, logs):
            add(self.deserialize(raw, self.msgtype), log_ns)
