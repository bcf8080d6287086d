"""`impact tables build`: solve the MPC over a grid spec and write a table file (resumable)."""
from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from impact.atomic import check_outputs
from impact.cli.bounds import MAX_WORKERS, at_most
from impact.cli.common import err_console, files_only, print_json
from impact.cli.options import ForceFileOption, JsonTextOption
from impact.cli.streams import say
from impact.robot.presets import is_limits_file
from impact.tables.build import BuildInterrupted, BuildReport, RichProgress, build_table, lattice
from impact.tables.grid import GridSpec, load_grid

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
    at_most("--workers", workers, MAX_WORKERS, "processes")
    spec = load_grid(grid)
    if robust is not None:
        spec = spec.with_robust(robust)
    check_outputs(files_only({"-o": output}), force, inputs=_spec_inputs(grid, spec))  # before any work
    lat = lattice(spec)
    chunks = lat.chunk_count
    if not json_out:
        err_console.print(
            f"grid {grid}: {spec.node_count()} nodes, {lat.sample_count()} MPC solves "
            f"(interior sub-samples: {spec.interior}), {chunks} chunks" + (", robust" if spec.robust else ""),
            highlight=False)
    parts = Path(str(output) + ".parts")
    try:
        report = build_table(spec, output, workers=workers, scheduler=scheduler, force=force,
                             progress=None if json_out else RichProgress(err_console), max_chunks=max_chunks)
    except BuildInterrupted as stop:
        say(f"stopped by {stop.signal_name}: no table written (no worker process left running); {_kept(parts)} of "
            f"{chunks} chunks are kept in {parts}/; run the same command to resume")
        raise typer.Exit(128 + stop.signum) from None
    except KeyboardInterrupt:
        say(f"interrupted: no table written; {_kept(parts)} of {chunks} chunks are kept in {parts}/; run the same "
            "command to resume")
        raise typer.Exit(130) from None
    _report(report, output, json_out)
    if not report.complete:
        raise typer.Exit(3)


def register(parent: typer.Typer) -> None:
    """Add `build` to ``parent`` (the `tables` group)."""
    parent.command()(build)


def _kept(parts: Path) -> int:
    """How many finished chunks a stopped build left in ``parts``."""
    return len(list(parts.glob("chunk-*.npz"))) if parts.is_dir() else 0


def _report(report: BuildReport, output: Path, json_out: bool) -> None:
    """What the build did: one JSON object on stdout, or lines on stderr."""
    if report.discarded and not json_out:
        err_console.print(f"discarded the chunks of an earlier build in {output}.parts/ (--force): "
                          + "; ".join(report.discarded), highlight=False, markup=False)
    if json_out:
        print_json({
            "output": str(report.output), "complete": report.complete, "nodes": report.nodes,
            "samples": report.samples, "chunks": report.chunks, "chunks_resumed": report.chunks_resumed,
            "chunks_computed": report.chunks_computed, "seconds": report.seconds, "scheduler": report.scheduler,
            "sample_status_counts": report.status_counts, "discarded_because": list(report.discarded),
        })
    elif report.complete:
        err_console.print(
            f"wrote {output}: {report.nodes} nodes from {report.samples} solves in {report.seconds:.1f} s "
            f"({report.scheduler}; {report.chunks_resumed} chunks resumed); sample status: {report.status_counts}",
            highlight=False)
    else:
        err_console.print(f"stopped after {report.chunks_computed} chunks ({report.chunks_resumed + report.chunks_computed}"
                          f" of {report.chunks} done, kept in {output}.parts/); run the same command to resume. "
                          "No table written yet.", highlight=False)


def _spec_inputs(grid: Path, spec: GridSpec) -> list[Path]:
    """The files a grid spec reads: itself, its limits file, URDF and material files."""
    files = [grid]
    if spec.urdf:
        files.append(Path(spec.urdf))
    if is_limits_file(spec.limits):
        files.append(Path(spec.limits))
    files += [Path(grid).parent / m.source for m in spec.materials if getattr(m, "source", None)]
    return files
