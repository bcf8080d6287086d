"""Logs: writers for ROS 2 / ROS 1 / MCAP / CSV / Parquet, message definitions, summaries.

See ``docs/log-formats.md`` for every topic, field, column, unit, frame and sign.
"""
from impact.logs.summary import LogSummary, TopicSummary, detect_format, summarize_log
from impact.logs.writers import FORMATS, WriteSummary, log_table, table_columns, write_log

__all__ = ["FORMATS", "LogSummary", "TopicSummary", "WriteSummary", "detect_format", "log_table",
           "summarize_log", "table_columns", "write_log"]
