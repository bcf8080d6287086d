"""Build throughput of `impact tables build` on the paper's parameters: process pool vs Dask, side by side.

The paper's problem: h = 20, dt = 25 ms, DAQP, the Panda over a bin-picking box,
20 x 20 x 10 tool positions x 5 materials = 20 000 nodes (goal: <= 60 s on 2 cores).

By default the script measures a real fraction of that build: evenly spaced
chunks of the full grid (so every region of the workspace is represented),
run once through a 2-process pool and once through a 2-worker Dask
LocalCluster on the same chunks, and extrapolates the full build time from the
measured rate (it says so). ``--full`` builds the whole table instead
(both schedulers, expect minutes).

Usage: .venv/bin/python bench/tables_build.py [--fraction 0.05] [--workers 2] [--interior faces] [--full]
"""
from __future__ import annotations

import argparse
from dataclasses import dataclass
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from rich.console import Console

from impact.material import Material, MaterialDocument, write_material
from impact.tables.build import ChunkResult, RichProgress, build_table, lattice, run_chunks
from impact.tables.grid import load_grid

MATERIALS = [  # k (N/m), d (N s/m), z_max (m): a spread of soft contacts around the paper's dice
    Material("dice", 1000.0, 20.0, 0.05),
    Material("sponge", 300.0, 8.0, 0.03),
    Material("foam", 150.0, 3.0, 0.08),
    Material("rubber", 5000.0, 50.0, 0.01),
    Material("suction_cup", 2500.0, 15.0, 0.02),
]

GRID = """
[configuration]
x = {{ min = 0.35, max = 0.65, count = 20 }}
y = {{ min = -0.25, max = 0.25, count = 20 }}
z = {{ min = 0.10, max = 0.40, count = 10 }}
[material]
files = [{files}]
[planner]
horizon = 20
dt = 0.025
solver = "daqp"
[build]
interior = "{interior}"
chunk_size = 32
"""

GOAL_NODES, GOAL_SECONDS = 20_000, 60.0


def write_inputs(folder: Path, interior: str) -> Path:
    for m in MATERIALS:
        write_material(folder / f"{m.name}.toml", MaterialDocument(m), force=True)
    files = ", ".join(f'"{m.name}.toml"' for m in MATERIALS)
    grid = folder / "grid.toml"
    grid.write_text(GRID.format(files=files, interior=interior))
    return grid


@dataclass
class Run:
    """One scheduler's run over the measured chunks."""

    name: str
    seconds: float  # wall clock of the whole run
    solves: int
    startup: float  # wall clock until every worker delivered its first chunk (spawn, imports, planner)
    steady_rate: float  # solves/s after that
    results: list


def timed(name: str, spec, indices, workers: int, **kw) -> Run:
    t0 = time.perf_counter()
    stamps, results = [], []
    for r in run_chunks(spec, indices, workers=workers, **kw):
        results.append(r)
        stamps.append((time.perf_counter() - t0, len(r.flat)))
    first = min(workers, len(stamps) - 1)
    startup = stamps[first - 1][0] if first > 0 else stamps[0][0]
    later = sum(n for _, n in stamps[first:])
    rate = later / (stamps[-1][0] - startup) if later else float("nan")
    return Run(name, stamps[-1][0], sum(n for _, n in stamps), startup, rate, results)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fraction", type=float, default=0.05, help="share of the full build's chunks to run")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--interior", default="faces", help="sub-samples per cell (none, centres, faces, ...)")
    ap.add_argument("--full", action="store_true", help="build the whole 20 000-node table (both schedulers)")
    args = ap.parse_args()

    from distributed import LocalCluster

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        spec = load_grid(write_inputs(folder, args.interior))
        lat = lattice(spec)
        nodes, samples, chunks = spec.node_count(), lat.sample_count(), lat.chunk_count
        print(f"grid: 20 x 20 x 10 positions x {len(MATERIALS)} materials = {nodes} nodes; interior "
              f"sub-samples '{args.interior}': {samples} MPC solves ({samples / nodes:.2f} per node), "
              f"{len(lat.config_points)} IK solves, {chunks} chunks; h = {spec.horizon}, dt = {spec.dt} s, "
              f"{spec.solver}; {args.workers} workers")
        for level in ("none", "centres", "faces"):
            other = lattice(load_grid(write_inputs(folder, level)))
            print(f"  (interior '{level}': {other.sample_count() / nodes:.2f} solves per node, "
                  f"{len(other.config_points)} IK solves)")
        write_inputs(folder, args.interior)

        if args.full:
            t0 = time.perf_counter()
            build_table(spec, folder / "pool.tbl", workers=args.workers, progress=RichProgress(Console(stderr=True)))
            pool_s = time.perf_counter() - t0
            with LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                              dashboard_address=None) as cluster:
                t0 = time.perf_counter()
                build_table(spec, folder / "dask.tbl", scheduler=cluster.scheduler_address, progress=RichProgress(Console(stderr=True)))
                dask_s = time.perf_counter() - t0
            same = (folder / "pool.tbl").read_bytes() == (folder / "dask.tbl").read_bytes()
            print(f"full builds identical byte for byte: {same}")
            print(f"{'scheduler':<20}{'solves/s':>10}{'nodes/s':>10}{'full build (s)':>16}{'/ 60 s goal':>12}")
            for name, sec in (("process pool", pool_s), ("dask LocalCluster", dask_s)):
                print(f"{name:<20}{samples / sec:>10.0f}{nodes / sec:>10.0f}{sec:>16.1f}{sec / GOAL_SECONDS:>11.2f}x"
                      "  (measured)")
            print(f"dask / pool throughput ratio: {pool_s / dask_s:.2f}")
            indices = [0, chunks // 2]
        else:
            k = max(args.workers * 4, int(round(args.fraction * chunks)))
            indices = sorted(set(np.linspace(0, chunks - 1, k).round().astype(int).tolist()))
            part = sum(len(lat.chunk(i)) for i in indices)
            print(f"measuring {len(indices)} of {chunks} chunks, evenly spaced ({part} of "
                  f"{len(lat.config_points)} configuration points); full-build times below are EXTRAPOLATED "
                  "(start-up + all solves at the steady rate; run with --full to measure them)")
            pool = timed("process pool", spec, indices, args.workers)
            t0 = time.perf_counter()
            with LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                              dashboard_address=None) as cluster:
                cluster_s = time.perf_counter() - t0
                dask = timed("dask LocalCluster", spec, indices, args.workers, scheduler=cluster.scheduler_address)
            key = {r.index: r.to_bytes() for r in pool.results}
            same = all(key[r.index] == r.to_bytes() for r in dask.results)
            print(f"chunk results identical between the schedulers: {same}; starting the LocalCluster took "
                  f"{cluster_s:.1f} s (not counted: a build on a running cluster does not pay it)")
            print(f"{'scheduler':<20}{'start-up (s)':>13}{'steady solves/s':>17}{'nodes/s':>9}"
                  f"{'full build (s)':>16}{'/ 60 s goal':>12}")
            for run in (pool, dask):
                total = run.startup + samples / run.steady_rate
                print(f"{run.name:<20}{run.startup:>13.1f}{run.steady_rate:>17.0f}"
                      f"{run.steady_rate * nodes / samples:>9.0f}{total:>16.1f}{total / GOAL_SECONDS:>11.2f}x"
                      "  (extrapolated)")
            print(f"dask / pool steady throughput ratio: {dask.steady_rate / pool.steady_rate:.2f}")

        # CPU cost per solve in this process (the machine may be shared: wall-clock rates above include waiting)
        from impact.tables.evaluate import evaluate_chunk

        probe = indices[: max(1, len(indices) // 7)]
        evaluate_chunk(spec.to_json(), probe[0])  # build the planner once
        c0 = time.process_time()
        n_probe = sum(len(lat.chunk(i)) for i in probe)
        solves = sum(len(ChunkResult.from_bytes(evaluate_chunk(spec.to_json(), i)).flat) for i in probe)
        cpu = (time.process_time() - c0) / solves
        print(f"CPU time per solve (IK share included), one process: {cpu * 1e3:.2f} ms over {solves} solves "
              f"({n_probe} configuration points); ideal 2-core full build: {samples * cpu / 2:.0f} s")
        # ... and its split: inverse kinematics per configuration point, the rest per MPC solve
        from impact.errors import UnreachableError
        from impact.tables.evaluate import _WORKER

        evaluator = next(iter(_WORKER.evaluators.values()))
        points = [p for i in probe for p in lat.chunk(i)]
        c0 = time.process_time()
        for p in points:
            try:
                evaluator.configuration(lat.config_value(p))
            except UnreachableError:
                pass
        ik = (time.process_time() - c0) / len(points)
        rest = cpu - ik * len(points) / solves
        print(f"  of which IK: {ik * 1e3:.2f} ms per configuration point ({ik * len(points) / solves * 1e3:.2f} ms "
              f"per solve); MPC and bookkeeping: {rest * 1e3:.2f} ms per solve")
        print(f"goal: {GOAL_NODES} nodes in <= {GOAL_SECONDS:.0f} s on 2 cores = {GOAL_NODES / GOAL_SECONDS:.0f} nodes/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
