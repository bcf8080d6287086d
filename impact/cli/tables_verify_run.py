"""`impact tables verify` run: the exact MPC against the lookups, --certify.

The options and help are declared in :mod:`impact.cli.tables_verify`, whose command imports this module when it runs
(and not for --help: see :mod:`impact.cli.lazy`).
"""
from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import typer

from impact.atomic import check_output
from impact.cli.bounds import MAX_VERIFY_SAMPLES, MAX_WORKERS, at_most
from impact.cli.common import print_json
from impact.cli.streams import result_line
from impact.errors import InputError
from impact.tables.build import default_workers
from impact.tables.reader import Table
from impact.tables.verify import Comparison, VerifyReport, summarise, verify_table
from impact.tables.verify import certify as certify_file


def run_verify(
    *, table_file: Path, samples: int, seed: int, tolerance: float, certify: bool, safety_factor: float,
    workers: int | None, json_out: bool,
) -> None:
    """`impact tables verify` with the values of its options (declared in :mod:`impact.cli.tables_verify`)."""
    at_most("--samples", samples, MAX_VERIFY_SAMPLES, "", "one exact MPC solve each")
    at_most("--workers", workers, MAX_WORKERS, "processes")
    if certify and not (math.isfinite(safety_factor) and safety_factor >= 1.0):
        raise InputError(f"--safety-factor {safety_factor}: give a finite factor >= 1")
    if certify:  # --certify rewrites the table (through a symlink, keeping its mode): refuse now, not after the work
        check_output(table_file, True)
    report, comparison = verify_table(table_file, samples, seed, tolerance,
                                      default_workers() if workers is None else workers)
    out = report.to_dict()
    violations = report.violations + report.posture_violations
    after = None
    if certify:
        out["certified_margin"] = certify_file(table_file, report, safety_factor)
        after = _recheck(table_file, comparison, seed, tolerance)
        out["after_certify"] = after.to_dict()
        violations = after.violations + after.posture_violations
    if json_out:
        print_json(out)
    else:
        result_line(_text(table_file, report, after, out, violations))
    if violations:
        raise typer.Exit(1)


def _recheck(table_file: Path, comparison: Comparison, seed: int, tolerance: float) -> VerifyReport:
    """The same points and optima, looked up in the rewritten file (and the moved postures, posture-checked)."""
    table = Table.open(table_file)
    looked = table.lookup(comparison.points)
    again = replace(comparison, lookup=looked.value.astype(float), status=looked.status)
    if comparison.posture is not None:
        p = comparison.posture
        checked = table.lookup_checked(p.points, np.where(p.solved[:, None], p.q, 0.0))
        again = replace(again, posture=replace(p, lookup=checked.value.astype(float), status=checked.status))
    return summarise(table, again, seed, tolerance)


def _ratios(r: VerifyReport | None) -> str:
    if r is None or r.conservatism_median is None:
        return "n/a"
    return f"median {r.conservatism_median:.3f}, 5th percentile {r.conservatism_p05:.3f}"


def _text(table_file: Path, report: VerifyReport, after: VerifyReport | None, out: dict[str, Any],
          violations: int) -> str:
    return (
        f"{table_file}: {report.samples} random points ({report.solved} solved, {report.unreachable} unreachable); "
        f"violations {report.violations} (tolerance {report.tolerance:g} m/s); worst overshoot "
        f"{report.worst_overshoot:+.6f} m/s; lookup/optimum {_ratios(report)}"
        + (f"; postures moved within +-{report.posture_tolerance:.4g} rad: {report.posture_samples} accepted, "
           f"violations {report.posture_violations}, worst raw overshoot {report.posture_raw_worst_overshoot:+.6f} m/s"
           if report.posture_tolerance else "")
        + (f"; margin now {out['certified_margin']:.6g} m/s, violations after: {violations}, lookup/optimum "
           f"after: {_ratios(after)}" if after is not None else ""))
