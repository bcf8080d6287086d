"""`impact logs info`: the topics, types, counts, time range and rates of a log."""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import typer
from rich.console import Console
from rich.table import Table

from impact.cli.common import out_console, print_json
from impact.cli.options import JsonSummaryOption, LogArg
from impact.cli.streams import result_line

if TYPE_CHECKING:  # the log layer (NumPy, the readers) is imported when a summary is made, not for --help
    from impact.logs.summary import LogSummary


def info_command(log: LogArg, json_out: JsonSummaryOption = False) -> None:
    """Print the topics (or table streams), message types, counts, time range and rates (Hz) of a log."""
    show_info(log, json_out)


def register(parent: typer.Typer) -> None:
    """Add `info` to ``parent`` (the `logs` group)."""
    parent.command("info")(info_command)


def show_info(log: Path, json_out: bool) -> None:
    """The summary of ``log`` on stdout: a table, or one JSON object."""
    from impact.logs.summary import summarize_log  # heavy (NumPy, the log readers): on a run, not for --help

    summary = summarize_log(log)
    if json_out:
        print_json(summary.as_dict())
        return
    # the result: on stdout, so that `impact logs info LOG > FILE` keeps it; in a file or pipe the table is as wide
    # as its content (a terminal's width does not fold topic names there)
    console = out_console if out_console.is_terminal else Console(markup=False, highlight=False, width=200)
    console.print(_table(summary))
    if summary.start_ns:
        result_line(f"log times start at {summary.start_ns} ns since the epoch")


def _table(summary: LogSummary) -> Table:
    duration = summary.as_dict()["duration_s"]
    table = Table(title=f"{summary.path} ({summary.format}, {0.0 if duration is None else duration:.3f} s)")
    for col in ("topic", "type", "count", "start (s)", "end (s)", "rate (Hz)"):
        table.add_column(col, justify="left" if col in ("topic", "type") else "right", overflow="fold")
    t0 = summary.start_ns or 0
    for t in summary.topics:
        rate = t.rate_hz
        table.add_row(t.name, t.msgtype, str(t.count),
                      "" if t.start_ns is None else f"{(t.start_ns - t0) * 1e-9:.3f}",
                      "" if t.end_ns is None else f"{(t.end_ns - t0) * 1e-9:.3f}",
                      "" if rate is None else f"{rate:.1f}")
    return table
