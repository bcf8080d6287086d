"""Build throughput per core: the planner's reference path against the build's path, side by side in one run.

A build's cost is its solves: every sample of the refined lattice is solved at its posture and at the
2 x 7 postures of the posture certificate, for every material point (docs/tables.md "Posture"). This
bench evaluates the same chunks of the issue's joint-space example (``panda_joint2`` x ``panda_joint4`` x
stiffness x damping, 5 x 6 x 5 x 5 nodes, as in docs/tables.md) in one process with two evaluators, one
per planner core, in alternating blocks of chunks (the shared machine's load hits both alike), and prints:

* CPU seconds per solve (``time.process_time``: one core) and solves per second per core of each path,
  and their ratio (the goal of issue #13: at least 3);
* whether the chunk results agree as the table stores them (``v_max`` and the certified values rounded
  down to float32, the masses in float32, the binding codes and the statuses: what reaches the table's
  bytes; the float64 values may differ in the last bits, as two LP methods do);
* the load average seen at the start and at the end.

Usage: .venv/bin/python bench/tables_paths.py [--chunks 12] [--block 2] [--grid GRID.toml]
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from impact.plan import fast
from impact.tables.conservative import round_down_float32
from impact.tables.evaluate import ChunkResult, Evaluator
from impact.tables.grid import load_grid
from impact.tables.posture import perturbed_postures

JOINT_EXAMPLE = """
[configuration]
mode = "joint"
joints = { panda_joint2 = { min = -0.6, max = 0.6, count = 5 }, panda_joint4 = { min = -2.6, max = -1.6, count = 6 } }
[material]
stiffness = { min = 300.0, max = 3000.0, count = 5 }
damping = { min = 5.0, max = 40.0, count = 5 }
max_penetration = 0.03
[planner]
horizon = 20
dt = 0.025
solver = "daqp"
[build]
chunk_size = 4
"""


def solves_of(ev: Evaluator, result: ChunkResult) -> int:
    """Planner solves a chunk made: each sample at its posture and at the certificate's perturbations."""
    per_sample = len(perturbed_postures(np.zeros(ev.robot.nq), ev.free_joints, ev.spec.posture_tolerance,
                                        np.full(ev.robot.nq, -10.0), np.full(ev.robot.nq, 10.0)))
    reachable = int(np.sum(result.status != 4))  # UNREACHABLE samples are not solved
    return reachable * per_sample


def as_stored(r: ChunkResult) -> bytes:
    """What of a chunk result reaches a table's bytes (impact.tables.assemble)."""
    return b"".join((r.flat.tobytes(), round_down_float32(r.v_max).tobytes(), round_down_float32(r.v_cert).tobytes(),
                     r.effective_mass.astype(np.float32).tobytes(), r.binding.tobytes(), r.status.tobytes(),
                     r.config_q.astype(np.float32).tobytes()))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--chunks", type=int, default=12, help="chunks measured (evenly spaced over the lattice)")
    ap.add_argument("--block", type=int, default=2, help="chunks per turn of each path")
    ap.add_argument("--grid", type=Path, default=None, help="another grid spec (default: the joint example)")
    args = ap.parse_args()
    print(f"load average at start: {os.getloadavg()}")
    if not fast.available():
        print("the compiled planner core is not built (pip install -e .): nothing to compare")
        return 1
    with tempfile.TemporaryDirectory() as tmp:
        grid = args.grid
        if grid is None:
            grid = Path(tmp) / "joint.toml"
            grid.write_text(JOINT_EXAMPLE)
        spec = load_grid(grid)
    paths = {"reference": Evaluator(spec, core="reference"), "fast": Evaluator(spec, core="fast")}
    n_chunks = paths["reference"].lattice.chunk_count
    chosen = sorted(set(np.linspace(0, n_chunks - 1, min(args.chunks, n_chunks)).round().astype(int).tolist()))
    for ev in paths.values():  # warm-up: first-call costs (imports, buffers) are not a build's steady cost
        ev.run(chosen[0])
    cpu = dict.fromkeys(paths, 0.0)
    solves = dict.fromkeys(paths, 0)
    results: dict[str, dict[int, ChunkResult]] = {name: {} for name in paths}
    for start in range(0, len(chosen), args.block):
        block = chosen[start:start + args.block]
        for name, ev in paths.items():
            for index in block:
                c0 = time.process_time()
                r = ev.run(index)
                cpu[name] += time.process_time() - c0
                solves[name] += solves_of(ev, r)
                results[name][index] = r
    same = all(as_stored(results["reference"][i]) == as_stored(results["fast"][i]) for i in chosen)
    worst = max(float(np.max(np.abs(results["reference"][i].v_cert - results["fast"][i].v_cert), initial=0.0))
                for i in chosen)
    print(f"{spec.node_count()} nodes; {len(chosen)} of {n_chunks} chunks, {solves['reference']} solves per path "
          f"(posture tolerance {spec.posture_tolerance} rad), alternating blocks of {args.block} chunks")
    print(f"{'path':<12}{'CPU ms/solve':>14}{'solves/s/core':>15}")
    for name in paths:
        per = cpu[name] / max(1, solves[name])
        print(f"{name:<12}{per * 1e3:>14.4f}{1.0 / per:>15.0f}")
    ratio = (cpu["reference"] / solves["reference"]) / (cpu["fast"] / solves["fast"])
    print(f"throughput ratio fast / reference: {ratio:.2f} (goal >= 3); chunk results identical as stored: "
          f"{same} (largest float64 difference of a certified value: {worst:.1e} m/s)")
    print(f"load average at end: {os.getloadavg()}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
