"""Table lookup speed: Python vectorised lookups per second and the C++ lookup median, side by side.

Run: ``.venv/bin/python bench/tables_lookup.py [--points N] [--json]``. Builds
two 4-D tables in a temporary folder (the paper-sized grid 20 x 20 x 10 over
x, y, z with a discrete axis of 5 materials, and a fully continuous
x, y, z, stiffness grid whose cells have 16 distinct corners), then

* Python: ``Table.lookup`` on N random in-range points, median of 5 runs;
* C++: ``runtime/build/table_bench`` (built with CMake when missing),
  median time per ``impact::Table::lookup`` over 2001 batches of 1000.

Goals (issue 5): Python >= 1e6 lookups/s; C++ median <= 100 ns, reported
with its headroom factor to the 1 ms control cycle.
"""
from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from impact.tables import Axis, Table, write_table

ROOT = Path(__file__).resolve().parents[1]
BUILD = ROOT / "runtime" / "build"


def paper_grid(rng: np.random.Generator) -> tuple[list[Axis], dict[str, np.ndarray]]:
    axes = [Axis.regular("x", "m", 0.3, 0.7, 20), Axis.regular("y", "m", -0.3, 0.3, 20),
            Axis.regular("z", "m", 0.1, 0.5, 10),
            Axis.discrete("material", ["dice", "sponge", "cup 30 mm", "cup 50 mm", "foam"])]
    return axes, _channels(axes, rng)


def continuous_grid(rng: np.random.Generator) -> tuple[list[Axis], dict[str, np.ndarray]]:
    axes = [Axis.regular("x", "m", 0.3, 0.7, 20), Axis.regular("y", "m", -0.3, 0.3, 20),
            Axis.regular("z", "m", 0.1, 0.5, 10), Axis.regular("stiffness", "N/m", 500.0, 20000.0, 8)]
    return axes, _channels(axes, rng)


def _channels(axes: list[Axis], rng: np.random.Generator) -> dict[str, np.ndarray]:
    shape = tuple(a.count for a in axes)
    v_max = rng.uniform(0.2, 1.5, shape).astype(np.float32)
    return {"v_safe": (v_max * np.float32(0.9)).astype(np.float32), "v_max": v_max,
            "status": np.zeros(shape, np.uint8)}


def random_points(table: Table, n: int, rng: np.random.Generator) -> np.ndarray:
    return np.column_stack([rng.integers(0, a.count, n).astype(float) if a.kind.name == "DISCRETE"
                            else rng.uniform(a.min, a.max, n) for a in table.axes])


def python_rate(table: Table, n: int, rng: np.random.Generator, repeats: int = 5) -> float:
    pts = random_points(table, n, rng)
    table.lookup(pts[:1000])  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        table.lookup(pts)
        times.append(time.perf_counter() - t0)
    return n / float(np.median(times))


def cpp_bench_binary() -> Path | None:
    exe = BUILD / "table_bench"
    if exe.exists():
        return exe
    if shutil.which("cmake") is None:
        return None
    gen = ["-G", "Ninja"] if shutil.which("ninja") and not (BUILD / "CMakeCache.txt").exists() else []
    subprocess.run(["cmake", "-S", str(ROOT / "runtime"), "-B", str(BUILD), *gen, "-DCMAKE_BUILD_TYPE=Release"],
                   check=True, stdout=subprocess.DEVNULL)
    subprocess.run(["cmake", "--build", str(BUILD), "--target", "table_bench"], check=True, stdout=subprocess.DEVNULL)
    return exe if exe.exists() else None


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=1_000_000, help="points per Python lookup call")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    args = parser.parse_args()
    rng = np.random.default_rng(7)
    exe = cpp_bench_binary()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, make in (("20x20x10 x 5 materials", paper_grid), ("20x20x10x8 continuous", continuous_grid)):
            axes, channels = make(rng)
            path = Path(tmp) / f"{len(rows)}.imptab"
            write_table(path, axes, channels, {"bench": name})
            table = Table.open(path)
            row = {"table": name, "nodes": int(np.prod(table.shape)), "python_lookups_per_s": python_rate(table, args.points, rng)}
            if exe is not None:
                out = subprocess.run([str(exe), str(path)], check=True, capture_output=True, text=True).stdout
                row.update({f"cpp_{k}": v for k, v in json.loads(out).items() if k in ("median_ns", "p99_ns", "headroom_vs_1ms", "single_call_median_ns", "single_call_max_ns")})
            rows.append(row)
    if args.json:
        print(json.dumps({"rows": rows, "goals": {"python_lookups_per_s": 1e6, "cpp_median_ns": 100.0}}))
        return 0
    print(f"{'table':26s} {'nodes':>7s} {'Python lookups/s':>17s} {'vs 1e6':>7s} {'C++ median ns':>14s} "
          f"{'p99 ns':>8s} {'vs 100 ns':>9s} {'headroom to 1 ms':>17s} {'1 call ns':>9s}")
    for r in rows:
        cpp = (f"{r['cpp_median_ns']:14.1f} {r['cpp_p99_ns']:8.1f} {100.0 / r['cpp_median_ns']:8.1f}x "
               f"{r['cpp_headroom_vs_1ms']:16.0f}x {r['cpp_single_call_median_ns']:9.1f}") if "cpp_median_ns" in r else "   (C++ bench not built: no cmake)"
        print(f"{r['table']:26s} {r['nodes']:7d} {r['python_lookups_per_s']:17.3e} "
              f"{r['python_lookups_per_s'] / 1e6:6.2f}x {cpp}")
    print("C++ per lookup = one impact::Table::lookup (v_safe) on random in-range 4-D points; Python = Table.lookup "
          f"over {args.points} points in one call (median of 5).\n'1 call' = median of single lookups timed one by one "
          "(clock overhead subtracted), as a 1 kHz loop makes them.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
