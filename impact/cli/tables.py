"""`impact tables ...`: the group; each command is in its own module (build, query, verify, export, plot)."""
from __future__ import annotations

import typer

from impact.cli.lazy import Lazy, lazy_group

COMMANDS = (
    Lazy("build", "impact.cli.tables_build", "Solve the MPC over a grid and write a table file."),
    Lazy("inspect", "impact.cli.tables_query", "Print a table's header: axes, channels, margin, checksum, metadata, "
         "and a summary of its values."),
    Lazy("lookup", "impact.cli.tables_query", "Answer one query through the runtime reader: the safe pre-impact "
         "velocity (m/s) and its status."),
    Lazy("verify", "impact.cli.tables_verify", "Solve the exact MPC at random points inside the grid and compare "
         "with the table's lookups."),
    Lazy("export", "impact.cli.tables_export", "Export the nodes (axis coordinates, every channel, code names) for "
         "analysis in pandas or NumPy."),
    Lazy("plot", "impact.cli.tables_plot", "Draw velocity maps over the workspace: one heat map over the first two "
         "axes per slice of the third."),
)

HELP = (
    "Precomputed safe-velocity tables: build, inspect, lookup, verify, export, plot.\n\n"
    "A table holds the largest robot-safe pre-impact velocity (m/s) over a grid of tool positions (m, base "
    "frame) or joint angles (rad) and materials, lowered so that interpolating it never exceeds the "
    "sampled optimum of a cell (see docs/tables.md). Lookups outside the grid return 0 with a status."
)


def register(parent: typer.Typer) -> None:
    """Add the `tables` group to ``parent``."""
    group = typer.Typer(cls=lazy_group(*COMMANDS), help=HELP, no_args_is_help=True, rich_markup_mode="rich")
    parent.add_typer(group, name="tables")
