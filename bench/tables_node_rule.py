"""Node rules side by side on the same samples, nodes and random points.

Solves the chunks of a grid spec once and assembles the table once per node rule (``build.node_rule`` =
``min``, ``lp``, ``lp_subcell``; plus ``corners_min``: the min rule over the nodes' samples alone, i.e. what
``interior = "none"`` builds). Then solves the exact MPC once at N random off-grid points (the same IK,
posture and planner as ``tables verify``) and looks every table up there. Per rule it prints the median and
5th percentile of lookup / optimum (points with a positive optimum and an ok lookup), the violations
(lookup > optimum + 1e-6 m/s) and the worst overshoot of the margin-free interpolant, then the same ratios
after the margin ``tables verify --certify`` would set from these points (2 x the worst overshoot).

Usage: .venv/bin/python bench/tables_node_rule.py GRID.toml [--samples 400] [--seed 1] [--workers 2]
"""
from __future__ import annotations

import argparse
import math
import os
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from impact.tables.build import assemble, lattice, run_chunks, table_metadata
from impact.tables.conservative import conservative_nodes, odd_count, round_down_float32
from impact.tables.format import Status, write_table
from impact.tables.grid import load_grid
from impact.tables.node_fit import node_values
from impact.tables.reader import Table
from impact.tables.verify import compare, random_points


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("grid")
    ap.add_argument("--samples", type=int, default=400)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    print(f"load average at start: {os.getloadavg()}")
    spec = load_grid(args.grid)
    lat = lattice(spec)
    t0 = time.perf_counter()
    results = {r.index: r for r in run_chunks(spec, list(range(lat.chunk_count)), workers=args.workers)}
    print(f"{spec.node_count()} nodes, {lat.sample_count()} samples, interior={spec.interior}, "
          f"posture_tolerance={spec.posture_tolerance} rad, robust={spec.robust}: solved in "
          f"{time.perf_counter() - t0:.1f} s")
    base_spec = replace(spec, node_rule="min")
    channels, _info = assemble(replace(lat, spec=base_spec), results)
    v_cert = np.full(math.prod(lat.refined), np.inf)
    for r in results.values():
        v_cert[r.flat] = r.v_cert
    v_cert = v_cert.reshape(lat.refined)
    corners = np.where(odd_count(v_cert.shape, lat.continuous) == 0, v_cert, np.inf)
    nodes = {"corners_min": conservative_nodes(corners, lat.continuous)}
    for rule in ("min", "lp", "lp_subcell"):
        t1 = time.perf_counter()
        nodes[rule] = node_values(rule, v_cert, lat.continuous)
        print(f"node rule {rule}: {time.perf_counter() - t1:.2f} s; lowest node minus the min rule's "
              f"{np.min(nodes[rule] - nodes['min']):+.2e} m/s")
    with tempfile.TemporaryDirectory() as tmp:
        tables = {}
        for rule, v in nodes.items():
            path = Path(tmp) / f"{rule}.table"
            write_table(path, lat.axes, {**channels, "v_safe": round_down_float32(v)}, table_metadata(base_spec, {}))
            tables[rule] = Table.open(path).with_margin(0.0)
        points = random_points(tables["min"], args.samples, args.seed)
        t2 = time.perf_counter()
        c = compare(tables["min"], points, args.workers)
        print(f"exact optimum at {args.samples} random points (seed {args.seed}) in {time.perf_counter() - t2:.1f} s; "
              f"load average {os.getloadavg()}")
        r = c.reachable
        for rule, table in tables.items():
            look = table.lookup(points)
            value = look.value.astype(float)
            ok = r & (c.optimum > 0) & (look.status == Status.OK)
            over = value[r] - c.optimum[r]
            margin = 2.0 * max(0.0, float(over.max()))
            ratio = value[ok] / c.optimum[ok]
            after = np.maximum(value[ok] - margin, 0.0) / c.optimum[ok]
            print(f"{rule:>11}: lookup/optimum median {np.median(ratio):.3f} p05 {np.percentile(ratio, 5):.3f} "
                  f"(n={ok.sum()}); violations {(over > 1e-6).sum()}, worst raw overshoot {over.max():+.2e} m/s; "
                  f"after a margin of {margin:.2e} m/s: median {np.median(after):.3f} p05 {np.percentile(after, 5):.3f}")


if __name__ == "__main__":
    main()
