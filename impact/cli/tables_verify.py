"""`impact tables verify`: the exact MPC at random points against the table's lookups; --certify sets the margin.

The options and help only: :mod:`impact.cli.tables_verify_run` does the work and is imported when the command runs,
so that --help imports none of the heavy lower layers (see :mod:`impact.cli.lazy`).
"""
from __future__ import annotations

from typing import Annotated

import typer

from impact.cli.bounds import MAX_VERIFY_SAMPLES, MAX_WORKERS
from impact.cli.options import JsonTextOption, TableArg

SamplesOption = Annotated[int, typer.Option("--samples", help="Random off-grid points to check with the exact MPC "
                                            f"(at most {MAX_VERIFY_SAMPLES}).", min=1)]
SeedOption = Annotated[int, typer.Option("--seed", help="Seed of the random points, >= 0.", min=0)]
ToleranceOption = Annotated[float, typer.Option(
    "--tolerance", help="m/s: a lookup above the optimum by more than this is a violation (solver accuracy).")]
CertifyOption = Annotated[bool, typer.Option(
    "--certify", help="Rewrite the file (atomically) with margin = safety factor x worst overshoot of the "
    "margin-free interpolant found at the samples, or the table's current margin if that is larger "
    "(certifying never lowers a margin; only a rebuild resets it).")]
SafetyFactorOption = Annotated[float, typer.Option("--safety-factor", help="Factor on the measured overshoot "
                                                   "for --certify (>= 1).")]
WorkersOption = Annotated[int | None, typer.Option(
    "--workers", help=f"Processes solving the exact MPC (default: all cores; 1 runs in this process; at most "
    f"{MAX_WORKERS}).", show_default=False, min=1)]


def verify(table_file: TableArg, samples: SamplesOption = 200, seed: SeedOption = 0, tolerance: ToleranceOption = 1e-6,
           certify: CertifyOption = False, safety_factor: SafetyFactorOption = 2.0, workers: WorkersOption = None,
           json_out: JsonTextOption = False) -> None:
    """Solve the exact MPC at random points inside the grid and compare with the table's lookups.

    Reports violations (lookup above the optimum), the worst overshoot (m/s)
    and the conservatism (median lookup/optimum). Exit code 1 when there is a
    violation (after --certify: when one remains).
    """
    from impact.cli.tables_verify_run import run_verify  # heavy (NumPy, the planner): on a run, not for --help

    run_verify(table_file=table_file, samples=samples, seed=seed, tolerance=tolerance, certify=certify,
        safety_factor=safety_factor, workers=workers, json_out=json_out)


def register(parent: typer.Typer) -> None:
    """Add `verify` to ``parent`` (the `tables` group)."""
    parent.command()(verify)
