"""`impact logs ...`: inspect recorded logs (like `ros2 bag info` or `mcap info`)."""
from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from impact.cli.common import out_console, print_json, result_line

app = typer.Typer(help="Inspect robot logs: rosbag2 folders, ROS 1 bags, MCAP, CSV, Parquet.", no_args_is_help=True)

LogArg = Annotated[Path, typer.Argument(help="A log: rosbag2 folder (or its metadata.yaml), .bag, .mcap, .csv, "
                                        ".parquet.", show_default=False)]


@app.command("info")
def info_command(
    log: LogArg,
    json_out: Annotated[bool, typer.Option("--json", help="Print a JSON summary on stdout.")] = False,
) -> None:
    """Print the topics (or table streams), message types, counts, time range and rates (Hz) of a log."""
    show_info(log, json_out)


def show_info(log: Path, json_out: bool) -> None:
    """The summary of ``log`` on stdout: a table, or one JSON object."""
    from rich.console import Console
    from rich.table import Table

    from impact.logs.summary import summarize_log

    summary = summarize_log(log)
    if json_out:
        print_json(summary.as_dict())
        return
    data = summary.as_dict()
    duration = data["duration_s"]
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
    # the result: on stdout, so that `impact logs info LOG > FILE` keeps it; in a file or pipe the table is as wide
    # as its content (a terminal's width does not fold topic names there)
    console = out_console if out_console.is_terminal else Console(markup=False, highlight=False, width=200)
    console.print(table)
    if t0:
        result_line(f"log times start at {t0} ns since the epoch")
