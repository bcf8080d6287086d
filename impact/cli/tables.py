"""`impact tables ...` commands."""
from __future__ import annotations

import typer

app = typer.Typer(help="Precomputed safe-velocity tables: build, inspect, lookup, verify, export, plot.",
                  no_args_is_help=True)
