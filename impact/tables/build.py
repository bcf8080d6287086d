"""Building a safe-velocity table: solve the MPC at every node and sub-sample.

Work is split into *chunks* of configuration points (points of the refined
lattice of the configuration axes, in C order); a chunk solves inverse
kinematics once per point and the planner for every material point needed
there. A chunk's result depends only on the spec and its index, so the table is
the same byte for byte whether the chunks run in this process, in a process
pool (the default: all cores) or on a Dask distributed cluster.

Finished chunks are saved in a sidecar folder beside the output
(``OUT.parts/``); after an interrupt, the same command resumes from them. The
sidecar is removed once the table is written.

The jobs, one module each: :mod:`~impact.tables.lattice` (which points, which chunks),
:mod:`~impact.tables.evaluate` (one chunk, in a worker), :mod:`~impact.tables.blas_threads`,
:mod:`~impact.tables.sidecar` (``OUT.parts/``), :mod:`~impact.tables.schedulers` (serial, pool, Dask),
:mod:`~impact.tables.assemble` (channels and metadata) and :mod:`~impact.tables.progress`.
"""
from __future__ import annotations

import contextlib
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from impact.atomic import check_writable
from impact.errors import TableError
from impact.pools import SignalInterrupt as BuildInterrupted  # SIGTERM/SIGHUP stopped a build (chunks kept)
from impact.pools import stop_on_signals
from impact.tables.assemble import CONSERVATIVE_RULE, assemble, table_metadata
from impact.tables.evaluate import BUILD_CORE, ChunkResult, evaluate_chunk, planner_options
from impact.tables.format import write_table
from impact.tables.grid_spec import GridSpec
from impact.tables.inputs import as_metadata
from impact.tables.lattice import Lattice, lattice
from impact.tables.progress import BuildProgress, RichProgress, reporting
from impact.tables.schedulers import check_scheduler_address, default_workers, run_chunks, scheduler_name
from impact.tables.sidecar import Sidecar

__all__ = ["CONSERVATIVE_RULE", "BuildInterrupted", "BuildProgress", "BuildReport", "ChunkResult", "Lattice",
           "RichProgress", "Sidecar", "assemble", "build_table", "default_workers", "evaluate_chunk", "lattice",
           "run_chunks", "table_metadata"]


@dataclass(frozen=True)
class BuildReport:
    """What a build did."""

    output: Path
    complete: bool
    nodes: int
    samples: int
    chunks: int
    chunks_resumed: int
    chunks_computed: int
    seconds: float
    scheduler: str
    status_counts: dict[str, int]
    discarded: tuple[str, ...] = ()  # why chunks of an earlier run were discarded (--force), one phrase per input

    @property
    def samples_per_second(self) -> float:
        return self.samples / self.seconds if self.seconds > 0 else math.inf


def build_table(spec: GridSpec, out: Path | str, *, workers: int | None = None, scheduler: str | None = None,
                force: bool = False, progress: BuildProgress | Literal[False] | None = None,
                max_chunks: int | None = None, core: str = BUILD_CORE) -> BuildReport:
    """Build the table of ``spec`` into ``out``.

    ``workers``: processes of the local pool (default: all cores; 1 runs in this
    process). ``scheduler``: address of a Dask distributed scheduler instead.
    ``progress``: receives the progress (e.g. :class:`RichProgress` on the caller's console); None or
    False: silent. ``max_chunks``: stop after computing that many chunks (the build stays
    resumable; ``BuildReport.complete`` is False and no table is written). ``core``: the planner path
    (:data:`impact.tables.evaluate.BUILD_CORE`); the table's bytes do not depend on it.
    """
    out = Path(out)
    check_writable(out, force)
    planner_options(spec, core)  # a bad solver or setting fails here, before any work
    if scheduler is not None:
        check_scheduler_address(scheduler)  # before the sidecar opens and the progress starts
    lat = lattice(spec)
    sidecar = Sidecar(out, spec)
    results = sidecar.open(discard_other=force)
    resumed = len(results)
    todo = [i for i in range(lat.chunk_count) if i not in results]
    if max_chunks is not None:
        todo = todo[:max(0, max_chunks)]
    workers = default_workers() if workers is None else workers
    if workers < 1:
        raise TableError(f"--workers {workers}: give at least 1")
    total = lat.sample_count()
    how = scheduler_name(len(todo), workers, scheduler)
    start = time.perf_counter()
    computed = _compute(spec, sidecar, results, todo, (workers, scheduler, core), progress or None,
                        (f"{spec.node_count()} nodes ({how})", total))
    seconds = time.perf_counter() - start
    complete = len(results) == lat.chunk_count
    status_counts: dict[str, int] = {}
    if complete:
        status_counts = _write(spec, lat, sidecar, results, out, force)
        sidecar.remove()
    return BuildReport(out, complete, spec.node_count(), total, lat.chunk_count, resumed, computed, seconds, how,
                       status_counts, sidecar.discarded)


def _compute(spec: GridSpec, sidecar: Sidecar, results: dict[int, ChunkResult], todo: list[int],
             where: tuple[int, str | None, str], progress: BuildProgress | None, task: tuple[str, int]) -> int:
    """Run the chunks ``todo``, saving each in the sidecar and adding it to ``results``; how many ran."""
    description, total = task
    workers, scheduler, core = where
    done_samples = sum(len(r.flat) for r in results.values())
    computed = 0
    try:
        with stop_on_signals(), reporting(progress, description, total, done_samples) as advance:
            stream = run_chunks(spec, todo, workers=workers, scheduler=scheduler, core=core)
            with contextlib.closing(stream):  # shuts the pool or the Dask client down, also on Ctrl-C
                for result in stream:
                    sidecar.save(result)  # finished chunks survive an interrupt
                    results[result.index] = result
                    computed += 1
                    advance(len(result.flat))
    except BaseException:
        if not results:  # nothing to resume from: leave no empty sidecar behind
            sidecar.remove()
        raise
    return computed


def _write(spec: GridSpec, lat: Lattice, sidecar: Sidecar, results: dict[int, ChunkResult], out: Path,
           force: bool) -> dict[str, int]:
    """Assemble and write the table; the sample status counts."""
    with stop_on_signals():  # SIGTERM while assembling or writing: no table, the chunks kept, no staging left
        sidecar.check_unchanged()  # a limits file or URDF edited during the build: no table of mixed inputs
        channels, info = assemble(lat, results)
        status_counts: dict[str, int] = info["sample_status_counts"]
        meta = table_metadata(spec, {"samples": info["samples"], "sample_status_counts": status_counts,
                                     "posture": info["posture"], "inputs": as_metadata(sidecar.inputs)})
        write_table(out, lat.axes, channels, meta, force=force)
    return status_counts
