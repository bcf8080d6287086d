"""Bench: one-point table lookups (the 1 kHz runtime's call), scalar `lookup_one` against the vectorised path.

    .venv/bin/python bench/lookup_one.py [TABLE]

Prints microseconds per call for `Table.lookup_one` and for `Table.lookup` with a
single point, measured side by side (interleaved repeats), and their ratio.
"""
from __future__ import annotations

import sys
import time

import numpy as np

from impact.tables import Axis, Table, encode_table


def demo_table() -> Table:
    axes = [Axis.regular("x", "m", 0.36, 0.6, 7), Axis.regular("y", "m", -0.04, 0.04, 3),
            Axis.regular("z", "m", 0.05, 0.55, 11), Axis.discrete("material", ["foam", "suction", "soft_soft"])]
    rng = np.random.default_rng(0)
    shape = tuple(a.count for a in axes)
    v = rng.uniform(0.2, 1.0, shape).astype(np.float32)
    return Table.from_bytes(encode_table(axes, {"v_safe": v, "v_max": v, "status": np.zeros(shape, np.uint8)}, {}))


def main() -> None:
    table = Table.open(sys.argv[1]) if len(sys.argv) > 1 else demo_table()
    rng = np.random.default_rng(1)
    pts = np.column_stack([rng.uniform(a.min, a.max, 2000) if a.kind.name != "DISCRETE"
                           else rng.integers(0, a.count, 2000).astype(float) for a in table.axes])
    best = {"lookup_one": np.inf, "lookup (1 point)": np.inf}
    for _ in range(5):
        t0 = time.perf_counter()
        for p in pts:
            table.lookup_one(p)
        best["lookup_one"] = min(best["lookup_one"], (time.perf_counter() - t0) / len(pts))
        t0 = time.perf_counter()
        for p in pts:
            table.lookup(p.reshape(1, -1))
        best["lookup (1 point)"] = min(best["lookup (1 point)"], (time.perf_counter() - t0) / len(pts))
    for k, v in best.items():
        print(f"{k:18s} {v * 1e6:8.1f} us per call")
    print(f"speed-up {best['lookup (1 point)'] / best['lookup_one']:.1f}x")


if __name__ == "__main__":
    main()
