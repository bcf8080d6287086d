"""`impact simulate ...` commands."""
from __future__ import annotations

import typer

app = typer.Typer(help="Physics simulation of the Panda against a Kelvin-Voigt material: logs, impacts, campaigns.",
                  no_args_is_help=True)
