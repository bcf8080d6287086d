"""Logs: writers for ROS 2 / ROS 1 / MCAP / CSV / Parquet, message definitions, summaries.

See ``docs/log-formats.md`` for every topic, field, column, unit, frame and sign.

The writers' names are resolved on first use (PEP 562): they need pandas and the ROS type store, and
``impact logs info`` on a bag or an MCAP file, which needs only the summaries, then starts without them
(importing this package: 3.6 s -> 0.6 s, ``python -X importtime`` at load 4).
"""
from __future__ import annotations

from typing import Any

from impact.logs.summary import LogSummary, TopicSummary, detect_format, summarize_log

_WRITERS = ("FORMATS", "WriteSummary", "log_table", "table_columns", "write_log")

__all__ = ["FORMATS", "LogSummary", "TopicSummary", "WriteSummary", "detect_format", "log_table",
           "summarize_log", "table_columns", "write_log"]


def __getattr__(name: str) -> Any:
    if name in _WRITERS:
        from impact.logs import writers  # the package boundary's one lazy import (see the module text)

        return getattr(writers, name)
    raise AttributeError(f"module 'impact.logs' has no attribute {name!r}")
