"""`impact simulate info`: the deprecated spelling of `impact logs info` (same output, and a warning)."""
from __future__ import annotations

import typer

from impact.cli.logs_info import show_info
from impact.cli.options import JsonSummaryOption, LogArg
from impact.cli.streams import say

HELP = ("Deprecated: use `impact logs info LOG` (same output). Prints a log's topics, types, counts, time range and "
        "rates.")


def info_command(log: LogArg, json_out: JsonSummaryOption = False) -> None:
    say("warning: `impact simulate info` is deprecated and will be removed; use `impact logs info` (same output)")
    show_info(log, json_out)


def register(parent: typer.Typer) -> None:
    """Add `info` to ``parent`` (the `simulate` group)."""
    parent.command("info", help=HELP)(info_command)
