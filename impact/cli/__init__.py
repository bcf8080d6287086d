"""The ``impact`` command line (typer)."""
