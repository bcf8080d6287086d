"""Summaries of the CSV and Parquet table logs (pandas), apart from the bag and MCAP summaries of
:mod:`impact.logs.summary` so that those do not pay for importing pandas."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from impact.errors import LogError
from impact.logs.summary import TopicSummary


def table_topics(path: Path, fmt: str) -> list[TopicSummary]:
    cols = ["stream", "log_time_ns"]
    try:
        df = pd.read_csv(path, usecols=cols) if fmt == "csv" else pd.read_parquet(path, columns=cols)
    except ValueError as exc:
        raise LogError(f"{path} lacks the columns {cols} of an impact table log ({exc})") from None
    stamps = _log_times_ns(path, df["log_time_ns"])
    if df["stream"].isna().any():
        row = int(np.flatnonzero(df["stream"].isna().to_numpy())[0])
        raise LogError(f"{path}: row {row + 1} has no stream name; every row needs one (joint, wrench, pose)")
    out = []
    for stream, rows in df.groupby("stream", sort=True).indices.items():
        t = stamps[rows]
        out.append(TopicSummary(str(stream), "rows", len(t), int(t.min()), int(t.max())))
    return out


def _log_times_ns(path: Path, column: pd.Series) -> np.ndarray:
    """The log_time_ns column as int64, refusing what would print as a nonsense time range.

    A NaN (an empty cell), a fraction, a text or a negative value is an error naming the first bad row (1 =
    the first data row); casting NaN to an integer would give -9.2e18 ns, a range of -292 years.
    """
    values = pd.to_numeric(column, errors="coerce").to_numpy(dtype=np.float64)
    as_int = pd.to_numeric(column, errors="coerce")
    bad = ~np.isfinite(values)
    what = "empty or not a number"
    if not bad.any():
        bad = (values < 0) | (values >= 2.0**63)
        what = "negative or beyond 2^63 ns"
    if not bad.any() and as_int.dtype.kind == "f":
        bad = values != np.round(values)
        what = "not a whole number of nanoseconds"
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise LogError(f"{path}: log_time_ns is {what} in {int(bad.sum())} row(s), first in row {row + 1} "
                       f"({'empty' if pd.isna(column.iloc[row]) else column.iloc[row]}); every row needs its log time as an integer in ns since the epoch")
    if as_int.dtype.kind in "iu":
        ints: np.ndarray = as_int.to_numpy(dtype=np.int64)
        return ints
    # whole numbers read as floats (a column with a blank cell elsewhere): exact only below 2^53 ns
    return np.array([int(v) for v in column], dtype=np.int64)
