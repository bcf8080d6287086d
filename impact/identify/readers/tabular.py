"""CSV and Parquet tables with the columns of docs/log-formats.md (read with pandas).

One row per sample of any stream; the ``stream`` column says which (``joint``,
``wrench``, ``pose``). A table without that column is read as wide: each
stream takes the rows where its columns are filled. Times: ``stamp_ns`` and
``log_time_ns`` (integer ns), or ``time_s`` (s) when those are absent.
Joint columns ``q1_rad..``, ``qd1_rad_s..``, ``tau_J1_Nm..``, ``tau_ext1_Nm..``
belong to ``panda_joint1..``; ``tau_ext`` is the torque of the material's
force on the robot (``J_p^T F_ext``).
"""
from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from impact.errors import LogError
from impact.identify.readers.parts import check_spans
from impact.identify.readers.messages import TopicRequest
from impact.identify.readers.rosbags_common import Extracted
from impact.identify.streams import JointStream, PoseStream, Stream, WrenchStream

FORCE = [f"force_{a}_N" for a in "xyz"]
TORQUE = [f"torque_{a}_Nm" for a in "xyz"]
POS = [f"pos_{a}_m" for a in "xyz"]
QUAT = [f"quat_{a}" for a in "xyzw"]


def _load(path: Path, fmt: str) -> pd.DataFrame:
    try:
        if fmt == "csv":
            # pandas < 3 (the newest on Python 3.10) parses floats with a fast converter that can miss the last
            # bit; round_trip reads a 17-digit CSV exactly, as pandas 3's default does
            exact = {"float_precision": "round_trip"} if int(pd.__version__.split(".")[0]) < 3 else {}
            return pd.read_csv(path, low_memory=False, **exact)
        return pd.read_parquet(path)
    except FileNotFoundError:
        raise LogError(f"{path} not found") from None
    except Exception as exc:
        raise LogError(f"{path}: not a readable {fmt.upper()} table: truncated or corrupted ({type(exc).__name__}: {exc})") from None


def _log_span(df: pd.DataFrame) -> tuple[int, int] | None:
    """First and last log time (ns) of a table's rows; None without a finite time column."""
    if "log_time_ns" in df.columns:
        t = df["log_time_ns"].to_numpy(dtype=float)
    elif "time_s" in df.columns:
        t = df["time_s"].to_numpy(dtype=float) * 1e9
    else:
        return None
    t = t[np.isfinite(t)]
    return (int(t.min()), int(t.max())) if len(t) else None


def _joint_columns(columns: list[str], prefix: str, unit: str) -> list[str]:
    pat = re.compile(rf"^{re.escape(prefix)}(\d+)_{re.escape(unit)}$")
    found = sorted(((int(m.group(1)), c) for c in columns if (m := pat.match(c))), key=lambda x: x[0])
    return [c for _, c in found]


def _times(df: pd.DataFrame, rows: np.ndarray, what: str) -> tuple[np.ndarray, np.ndarray, bool]:
    cols = df.columns
    if "log_time_ns" in cols:
        log = df["log_time_ns"].to_numpy()[rows]
    elif "time_s" in cols:
        log = np.round(df["time_s"].to_numpy(dtype=float)[rows] * 1e9)
    else:
        raise LogError(f"{what}: the table has no time column (stamp_ns, log_time_ns or time_s); "
                       f"columns there: {', '.join(map(str, cols))}")
    has_header = "stamp_ns" in cols
    stamp = df["stamp_ns"].to_numpy()[rows] if has_header else log
    stamp = np.where(np.isfinite(stamp.astype(float)), stamp, log) if has_header else stamp
    return stamp.astype(np.int64), np.asarray(log).astype(np.int64), has_header


def read_table(paths: Sequence[Path], fmt: str, request: TopicRequest) -> Extracted:
    """Joint, wrench and pose streams of one or several tables (concatenated)."""
    frames = [_load(p, fmt) for p in paths]
    if len(frames) > 1:  # the parts of one recording: no two overlapping in time (readers.parts)
        check_spans([(span, p) for p, f in zip(paths, frames) if (span := _log_span(f)) is not None])
    df = pd.concat(frames, ignore_index=True) if len(frames) > 1 else frames[0]
    what = paths[0].name if len(paths) == 1 else f"{len(paths)} tables"
    if len(df) == 0:
        raise LogError(f"{what} is empty: it holds no rows")
    columns = [str(c) for c in df.columns]
    q_cols = _joint_columns(columns, "q", "rad")
    qd_cols = _joint_columns(columns, "qd", "rad_s")
    tau_cols = _joint_columns(columns, "tau_J", "Nm")
    ext_cols = _joint_columns(columns, "tau_ext", "Nm")
    has_stream = "stream" in columns
    kinds = df["stream"].astype(str).to_numpy() if has_stream else None

    def rows_of(kind: str, cols: list[str]) -> np.ndarray:
        if kinds is not None:
            return np.flatnonzero(kinds == kind)
        return np.flatnonzero(df[cols].notna().all(axis=1).to_numpy())

    def block(cols: list[str], rows: np.ndarray) -> np.ndarray:
        return np.asarray(df[cols].to_numpy(dtype=float)[rows])

    frame_col = df["frame_id"].fillna("").astype(str).to_numpy() if "frame_id" in columns else None
    streams: dict[str, Stream | None] = {"joints": None, "wrench": None, "pose": None}
    chosen: dict[str, str] = {}
    available: dict[str, str] = {}
    counts: dict[str, int] = {}

    def header(role: str, rows: np.ndarray) -> tuple[str, str, np.ndarray, np.ndarray, str, bool]:
        """A stream's leading fields: topic (the role), type, stamps, log times, frame id, has_header."""
        stamp, log, has_header = _times(df, rows, what)
        return role, "table", stamp, log, str(frame_col[rows[0]]) if frame_col is not None else "", has_header

    def found(role: str, key: str, rows: np.ndarray, stream: Stream, label: str) -> None:
        streams[key], chosen[role] = stream, role
        available[role], counts[role] = f"table rows ({label})", len(rows)

    r = rows_of("joint", q_cols) if q_cols else np.zeros(0, dtype=int)
    if len(r):
        n = len(q_cols)
        stamp, log, hh = _times(df, r, what)
        names = tuple(f"panda_joint{i}" for i in range(1, n + 1))
        found("joint", "joints", r, JointStream(
            "joint", "table", stamp, log, "", hh, names=names, position=block(q_cols, r),
            velocity=block(qd_cols, r) if len(qd_cols) == n else None,
            effort=block(tau_cols, r) if len(tau_cols) == n else None,
            external_torque=block(ext_cols, r) if len(ext_cols) == n else None), "q*_rad")
    r = rows_of("wrench", FORCE) if all(c in columns for c in FORCE) else np.zeros(0, dtype=int)
    if len(r):
        found("wrench", "wrench", r, WrenchStream(*header("wrench", r), force=block(FORCE, r),
                                                  torque=block(TORQUE, r) if all(c in columns for c in TORQUE) else None),
              "force_*_N")
    r = rows_of("pose", POS) if all(c in columns for c in POS) else np.zeros(0, dtype=int)
    if len(r):
        found("pose", "pose", r, PoseStream(*header("pose", r), position=block(POS, r),
                                            orientation=block(QUAT, r) if all(c in columns for c in QUAT) else None),
              "pos_*_m")
    if not chosen:
        raise LogError(
            f"{what}: no usable columns (docs/log-formats.md: q1_rad.., force_x_N.., pos_x_m..); "
            f"columns there: {', '.join(columns)}"
        )
    notes = [f"{k}: {len(df)} table rows, {counts[k]} {k} samples" for k in chosen]
    return Extracted(available, counts, streams, chosen, notes, int(len(df)))
