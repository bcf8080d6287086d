"""Node rules side by side: the plain min rule against the node programme, on the same samples and points.

Solves the chunks of a grid spec once, assembles the table twice (``node_rule = "min"`` and ``"lp"``: same
nodes, same samples), solves the exact MPC once at N random off-grid points and looks both tables up there.
Prints, per rule: the median and 5th percentile of lookup / optimum (points with a positive optimum and an ok
lookup), the violations (lookup > optimum + 1e-6 m/s) and the worst overshoot of the margin-free interpolant
(the margin ``tables verify --certify`` would set is twice that when positive).

Usage: .venv/bin/python bench/tables_node_rule.py GRID.toml [--samples 400] [--seed 0] [--workers 2]
"""
from __future__ import annotations

import argparse
import os
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from impact.tables.build import assemble, lattice, run_chunks, table_metadata
from impact.tables.format import Status, write_table
from impact.tables.grid import load_grid
from impact.tables.reader import Table
from impact.tables.verify import compare, random_points


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("grid")
    ap.add_argument("--samples", type=int, default=400)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    print(f"load average at start: {os.getloadavg()}")
    spec = load_grid(args.grid)
    lat = lattice(spec)
    t0 = time.perf_counter()
    results = {r.index: r for r in run_chunks(spec, list(range(lat.chunk_count)), workers=args.workers)}
    print(f"{spec.node_count()} nodes, {lat.sample_count()} samples (x posture solves), interior={spec.interior}, "
          f"posture_tolerance={spec.posture_tolerance} rad: chunks solved in {time.perf_counter() - t0:.1f} s")
    tables = {}
    with tempfile.TemporaryDirectory() as tmp:
        for rule in ("min", "lp"):
            s = replace(spec, node_rule=rule)
            t1 = time.perf_counter()
            channels, info = assemble(replace(lat, spec=s), results)
            dt = time.perf_counter() - t1
            path = Path(tmp) / f"{rule}.table"
            write_table(path, lat.axes, channels, table_metadata(s, {"samples": info["samples"]}))
            tables[rule] = (Table.open(path), channels["v_safe"], dt)
        nodes_min, nodes_lp = tables["min"][1], tables["lp"][1]
        print(f"lp nodes >= min nodes everywhere: {bool(np.all(nodes_lp >= nodes_min))}; "
              f"mean node value min {nodes_min.mean():.4f}, lp {nodes_lp.mean():.4f} m/s; "
              f"assembly min {tables['min'][2]:.2f} s, lp {tables['lp'][2]:.2f} s")
        table = tables["min"][0]
        points = random_points(table, args.samples, args.seed)
        t2 = time.perf_counter()
        c = compare(table, points, args.workers)
        print(f"exact optimum at {args.samples} random points (seed {args.seed}) in {time.perf_counter() - t2:.1f} s; "
              f"load average {os.getloadavg()}")
        r = c.reachable
        for rule in ("min", "lp"):
            t = tables[rule][0].with_margin(0.0)
            look = t.lookup(points)
            value = look.value.astype(float)
            ok = r & (c.optimum > 0) & (look.status == Status.OK)
            ratio = value[ok] / c.optimum[ok]
            over = value[r] - c.optimum[r]
            print(f"{rule:>3}: median {np.median(ratio):.3f}  p05 {np.percentile(ratio, 5):.3f}  "
                  f"min {ratio.min():.3f}  max {ratio.max():.4f}  (n={ok.sum()})  violations {(over > 1e-6).sum()}  "
                  f"worst raw overshoot {over.max():+.2e} m/s -> certified margin {2 * max(0.0, over.max()):.2e} m/s")


if __name__ == "__main__":
    main()
