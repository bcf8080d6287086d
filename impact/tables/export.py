"""Tables as data frames: one row per node, for analysis in pandas, CSV or Parquet."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from impact.atomic import atomic_path
from impact.errors import TableError
from impact.tables.format import AxisKind, Status
from impact.tables.reader import Table


def _names(table: Table, key: str) -> dict[int, str]:
    codes = table.metadata.get(key, {})
    return {int(k): str(v) for k, v in codes.items()} if isinstance(codes, dict) else {}


def to_frame(table: Table) -> pd.DataFrame:
    """Columns: one per axis (its coordinate; a label column beside discrete axes), one per channel,
    and the names of the binding and status codes. Units go in the column names (``x_m``, ``v_safe_m_per_s``)."""
    grids = np.meshgrid(*[a.nodes() for a in table.axes], indexing="ij")
    cols: dict[str, np.ndarray] = {}
    for a, g in zip(table.axes, grids, strict=True):
        if a.kind == AxisKind.DISCRETE:
            idx = g.reshape(-1).astype(int)
            cols[f"{a.name}_index"] = idx
            cols[a.name] = np.array(a.labels, dtype=object)[idx]
        else:
            cols[_with_unit(a.name, a.unit)] = g.reshape(-1)
    for c in table.channels:
        cols[_with_unit(c.name, c.unit)] = np.asarray(table.channel(c.name)).reshape(-1)
    frame = pd.DataFrame(cols)
    if "binding" in frame:
        names = _names(table, "binding_codes")
        frame["binding_name"] = frame["binding"].map(lambda b: names.get(int(b), str(int(b))))
    frame["status_name"] = frame["status"].map(lambda s: Status(int(s)).name.lower())
    return frame


def _with_unit(name: str, unit: str) -> str:
    if not unit:
        return name
    return f"{name}_{unit.replace(' ', '_').replace('/', '_per_')}"


def export_table(path: Path | str, out: Path | str, fmt: str, force: bool = False) -> int:
    """Write the table as ``csv`` or ``parquet`` atomically; return the number of rows."""
    if fmt not in ("csv", "parquet"):
        raise TableError(f"unknown export format {fmt!r}; choose csv or parquet")
    frame = to_frame(Table.open(path))
    with atomic_path(out, force, suffix=f".{fmt}") as tmp:
        if fmt == "csv":
            frame.to_csv(tmp, index=False, float_format="%.9g")
        else:
            frame.to_parquet(tmp, index=False)
    return len(frame)
