"""`impact tables build` run: the grid solved chunk by chunk and the table written.

The options and help are declared in :mod:`impact.cli.tables_build`, whose command imports this module when it runs
(and not for --help: see :mod:`impact.cli.lazy`).
"""
from __future__ import annotations

from pathlib import Path

import typer

from impact.atomic import check_outputs
from impact.cli.bounds import MAX_WORKERS, at_most
from impact.cli.common import err_console, files_only, print_json
from impact.cli.streams import say
from impact.robot.presets import is_limits_file
from impact.tables.build import BuildInterrupted, BuildReport, RichProgress, build_table, lattice
from impact.tables.grid import GridSpec, load_grid
from impact.tables.schedulers import check_scheduler_address


def run_build(
    *, grid: Path, output: Path, workers: int | None, scheduler: str | None, robust: bool | None, force: bool,
    max_chunks: int | None, json_out: bool,
) -> None:
    """`impact tables build` with the values of its options (declared in :mod:`impact.cli.tables_build`)."""
    at_most("--workers", workers, MAX_WORKERS, "processes")
    if scheduler is not None:
        check_scheduler_address(scheduler)  # the one error line, before the grid's summary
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
