"""Precomputed safe-velocity tables: the file format, its writer and the runtime reader.

``write_table`` writes a table file (see ``docs/table-format.md``);
``Table.open`` reads and verifies one and answers vectorised ``lookup``s.
The C++ reader in ``runtime/include/impact/table.hpp`` reads the same files
and returns the same float32 bits.
"""
from impact.tables.format import (
    FORMAT_VERSION,
    MAGIC,
    MAX_AXES,
    NODE_STATUSES,
    STANDARD_CHANNELS,
    Axis,
    AxisKind,
    Channel,
    DType,
    Status,
    TableContents,
    decode_table,
    encode_table,
    write_table,
)
from impact.tables.reader import LookupResult, PointResult, Table, open_table

__all__ = [
    "FORMAT_VERSION",
    "MAGIC",
    "MAX_AXES",
    "NODE_STATUSES",
    "STANDARD_CHANNELS",
    "Axis",
    "AxisKind",
    "Channel",
    "DType",
    "LookupResult",
    "PointResult",
    "Status",
    "Table",
    "TableContents",
    "decode_table",
    "encode_table",
    "open_table",
    "write_table",
]
