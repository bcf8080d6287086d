"""The safe-velocity table file: byte layout, writer and validation (one import for all of them).

One little-endian binary file, readable from C++ with ``memcpy`` and no parser
library. ``docs/table-format.md`` documents it byte by byte; the reference
implementation is split by job:

- :mod:`impact.tables.axis`: the axis type (:class:`Axis`, :class:`AxisKind`);
- :mod:`impact.tables.layout`: constants, the record structs, :class:`DType`,
  :class:`Status`, :class:`Channel`, :class:`TableContents`;
- :mod:`impact.tables.validate`: the rules every table obeys;
- :mod:`impact.tables.encode`: :func:`encode_table`, :func:`write_table`;
- :mod:`impact.tables.decode`: :func:`decode_table`, which the C++ reader
  ``runtime/include/impact/table.hpp`` mirrors.
"""
from __future__ import annotations

from impact.tables.axis import Axis, AxisKind
from impact.tables.decode import decode_table
from impact.tables.encode import encode_metadata, encode_table, write_table
from impact.tables.layout import (
    ALIGN,
    AXIS_RECORD,
    CHANNEL_RECORD,
    CHECKSUM_SIZE,
    DTYPE_NUMPY,
    FIXED_HEADER,
    FIXED_HEADER_SIZE,
    FORMAT_VERSION,
    MAGIC,
    MAX_AXES,
    MAX_COUNT,
    MAX_MARGIN,
    MAX_STRING,
    NODE_STATUSES,
    POSTURE_CHANNEL_PREFIX,
    REQUIRED_CHANNELS,
    STANDARD_CHANNELS,
    Channel,
    DType,
    Status,
    TableContents,
)
from impact.tables.validate import check_contents

__all__ = [
    "ALIGN",
    "AXIS_RECORD",
    "CHANNEL_RECORD",
    "CHECKSUM_SIZE",
    "DTYPE_NUMPY",
    "FIXED_HEADER",
    "FIXED_HEADER_SIZE",
    "FORMAT_VERSION",
    "MAGIC",
    "MAX_AXES",
    "MAX_COUNT",
    "MAX_MARGIN",
    "MAX_STRING",
    "NODE_STATUSES",
    "POSTURE_CHANNEL_PREFIX",
    "REQUIRED_CHANNELS",
    "STANDARD_CHANNELS",
    "Axis",
    "AxisKind",
    "Channel",
    "DType",
    "Status",
    "TableContents",
    "check_contents",
    "decode_table",
    "encode_metadata",
    "encode_table",
    "write_table",
]
