"""`impact tables build`: solve the MPC over a grid spec and write a table file (resumable).

The options and help only: :mod:`impact.cli.tables_build_run` does the work and is imported when the command runs,
so that --help imports none of the heavy lower layers (see :mod:`impact.cli.lazy`).
"""
from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from impact.cli.bounds import MAX_WORKERS
from impact.cli.options import ForceFileOption, JsonTextOption

GridArg = Annotated[Path, typer.Argument(help="Grid spec (TOML); see docs/grid-example.toml.", show_default=False)]
OutputOption = Annotated[Path, typer.Option("-o", "--output", help="Table file to write.", show_default=False)]
WorkersOption = Annotated[int | None, typer.Option(
    "--workers", help=f"Processes of the local pool (default: all cores; 1 runs in this process; at most "
    f"{MAX_WORKERS}).", show_default=False, min=1)]
SchedulerOption = Annotated[str | None, typer.Option(
    "--scheduler", help="Address of a Dask distributed scheduler (e.g. tcp://10.0.0.5:8786) that runs the "
    "chunks instead of the local pool; its workers need impact installed.", show_default=False)]
RobustOption = Annotated[bool | None, typer.Option(
    "--robust/--nominal", help="Plan every node against the materials' 95 % intervals (smallest optimum over "
    "the nominal point and the interval box's corners and centre); default: the spec's build.robust.",
    show_default=False)]
MaxChunksOption = Annotated[int | None, typer.Option(
    "--max-chunks", help="Stop after computing this many chunks (the build resumes on the next run); "
    "exit code 3 when stopped early.", show_default=False, min=0)]


def build(grid: GridArg, output: OutputOption, workers: WorkersOption = None, scheduler: SchedulerOption = None,
          robust: RobustOption = None, force: ForceFileOption = False, max_chunks: MaxChunksOption = None,
          json_out: JsonTextOption = False) -> None:
    """Solve the MPC over a grid and write a table file.

    Finished chunks are kept in OUTPUT.parts/ while the build runs: after an
    interrupt, run the same command again and it resumes from them. The same
    spec always gives the same bytes, whichever scheduler runs it.
    """
    from impact.cli.tables_build_run import run_build  # heavy (NumPy, the planner, the pools): on a run, not for --help

    run_build(grid=grid, output=output, workers=workers, scheduler=scheduler, robust=robust, force=force,
        max_chunks=max_chunks, json_out=json_out)


def register(parent: typer.Typer) -> None:
    """Add `build` to ``parent`` (the `tables` group)."""
    parent.command()(build)
