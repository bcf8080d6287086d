"""The table file's byte layout: constants, record structs, enums and the decoded contents.

Layout (version 1, ``docs/table-format.md`` byte by byte)::

    fixed header (48 bytes) | axis records | channel records | metadata JSON
    | zero padding to a multiple of 16 | channel blocks (each 16-aligned) | CRC-32

Strings are a ``u16`` byte length followed by that many UTF-8 bytes. Each
record struct is declared once here and used by the encoder and the decoder.
"""
from __future__ import annotations

import enum
import struct
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from impact.tables.axis import Axis

MAGIC = b"IMPTABLE"
FORMAT_VERSION = 1
# magic, version, header_len, file_len, n_axes, n_ch, margin, meta_len, reserved
FIXED_HEADER = struct.Struct("<8sIIQIIdII")
FIXED_HEADER_SIZE = FIXED_HEADER.size  # 48
AXIS_RECORD = struct.Struct("<B3xIdd")  # after the name and unit strings: kind, padding, count, min, max
CHANNEL_RECORD = struct.Struct("<B3xQQ")  # after the name and unit strings: dtype, padding, offset, nbytes
STRING_LENGTH = struct.Struct("<H")  # the length prefix of a string
VERSION_FIELD = struct.Struct("<I")  # the version, right after the magic
FILE_LENGTH_FIELD = struct.Struct("<Q")  # bytes 16-23 of the fixed header
CHECKSUM = struct.Struct("<I")  # CRC-32 of everything before it
CHECKSUM_SIZE = CHECKSUM.size
ALIGN = 16
MAX_AXES = 8  # the C++ reader keeps 2**MAX_AXES corner values on the stack
MAX_STRING = 0xFFFF
MAX_COUNT = 2 ** 30  # nodes per axis (both readers)
MAX_MARGIN = float(np.finfo(np.float32).max)  # m/s: the margin is rounded to float32 for lookups
MIN_CHANNEL_RECORD = 2 * STRING_LENGTH.size + CHANNEL_RECORD.size  # two empty strings and the record
MIN_LABEL = STRING_LENGTH.size  # an empty string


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


def pad(n: int) -> int:
    """Zero bytes that bring ``n`` to a multiple of :data:`ALIGN`."""
    return (-n) % ALIGN
