"""`impact plan` command (see issue for its scope)."""
from __future__ import annotations

import typer


def register(app: typer.Typer) -> None:
    """Add the `plan` command to the application."""
