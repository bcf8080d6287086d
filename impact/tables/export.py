"""Tables as data frames: one row per node, for analysis in pandas, CSV, Parquet or NumPy ``.npz``.

What makes the values safe travels with them: the column ``v_safe_lookup_m_per_s``
is what the runtime reader answers at the node (``max(0, v_safe - margin)``,
0 where the status is not ok: the certified margin applied), and Parquet and
``.npz`` files also carry the margin, the grid spec and the provenance (the
digests of every input and the versions of the packages that computed the
values) in their metadata (keys ``impact.*``, JSON).
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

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
    if any(c.name == "v_safe" for c in table.channels):
        node = np.asarray(table.channel("v_safe"), dtype=np.float32).reshape(-1)
        ok = np.asarray(table.channel("status")).reshape(-1) == Status.OK
        # the reader's float32 arithmetic: node value less the certified margin, never below 0
        looked = np.maximum(np.float32(0.0), node - np.float32(table.margin))
        frame[LOOKUP_COLUMN] = np.where(ok, looked, np.float32(0.0)).astype(float)
    return frame


LOOKUP_COLUMN = "v_safe_lookup_m_per_s"
FORMATS = ("csv", "parquet", "npz")


def provenance(table: Table) -> dict[str, str]:
    """The metadata an export carries (``impact.*`` keys, JSON values): margin, spec, provenance, the header."""
    meta = table.metadata
    info = {"source": table.source, "format_version": table.version, "checksum_crc32": f"{table.checksum:08x}",
            "margin_m_per_s": table.margin, "margin_source": meta.get("margin_source"),
            "margin_applied_in": LOOKUP_COLUMN,
            "axes": [a.to_dict() for a in table.axes], "channels": [c.to_dict() for c in table.channels]}
    prov = {"impact_version": meta.get("impact_version"), "inputs": meta.get("inputs"),
            "spec_sha256": meta.get("spec_sha256")}
    return {"impact.table": _dumps(info), "impact.margin_m_per_s": _dumps(table.margin),
            "impact.spec": _dumps(meta.get("spec")), "impact.provenance": _dumps(prov),
            "impact.metadata": _dumps(meta)}


def _dumps(value: Any) -> str:
    return json.dumps(value, sort_keys=True, default=str)


def _with_unit(name: str, unit: str) -> str:
    if not unit:
        return name
    return f"{name}_{unit.replace(' ', '_').replace('/', '_per_')}"


def _write_parquet(frame: pd.DataFrame, meta: dict[str, str], path: Path) -> None:
    arrow = pa.Table.from_pandas(frame, preserve_index=False)
    merged = {**(arrow.schema.metadata or {}), **{k.encode(): v.encode() for k, v in meta.items()}}
    pq.write_table(arrow.replace_schema_metadata(merged), path)


def _write_npz(frame: pd.DataFrame, meta: dict[str, str], path: Path) -> None:
    """One array per column (labels as unicode strings: loads without ``allow_pickle``) and the metadata."""
    arrays: dict[str, np.ndarray] = {}
    for name in frame.columns:
        col = frame[name].to_numpy()
        arrays[name] = col.astype(str) if col.dtype == object else col
    for key, value in meta.items():
        arrays[key] = np.array(value)
    savez: Any = np.savez  # numpy's stub types **kwds as its allow_pickle flag
    with open(path, "wb") as fh:
        savez(fh, **arrays)


def export_table(path: Path | str, out: Path | str, fmt: str, force: bool = False) -> int:
    """Write the table as ``csv``, ``parquet`` or ``npz`` atomically; return the number of rows."""
    if fmt not in FORMATS:
        raise TableError(f"unknown export format {fmt!r}; choose csv, parquet or npz")
    table = Table.open(path)
    frame = to_frame(table)
    with atomic_path(out, force) as tmp:
        if fmt == "csv":
            frame.to_csv(tmp, index=False, float_format="%.9g")
        elif fmt == "parquet":
            _write_parquet(frame, provenance(table), tmp)
        else:
            _write_npz(frame, provenance(table), tmp)
    return len(frame)
