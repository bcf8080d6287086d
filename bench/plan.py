"""Benchmark of one full plan solve (limits, polygon, LP, secondary QP), back ends side by side.

    .venv/bin/python bench/plan.py [--n 1000] [--solvers daqp,piqp,highs] [--highs-n 100]

Prints the median time of each stage over N random configurations and materials (the
same ones for every back end, interleaved so that machine load hits all alike), the
ratio of the median full solve to the 1 ms budget in which the paper re-solved online,
and the goal of 0.25 ms. The machine is shared: compare the columns, not absolute numbers.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from impact.errors import ModelError
from impact.material import Material
from impact.plan import PlanOptions, Planner
from impact.robot import RobotModel

STAGES = ("model_terms", "polygon", "assembly", "lp", "binding", "qp", "total")


def cases(robot: RobotModel, n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    lim = robot.limits
    out = []
    while len(out) < n:
        q = lim.q_min + (0.02 + 0.96 * rng.uniform(size=7)) * (lim.q_max - lim.q_min)
        try:
            robot.contact_terms(q, np.array([0.0, 0.0, -1.0]))
        except ModelError:
            continue
        mat = Material("bench", 10 ** rng.uniform(2, 4.5), rng.uniform(0, 60), 10 ** rng.uniform(-3, -1.2))
        out.append((q, mat))
    return out


def reference_workload_us() -> float:
    """Median time of a fixed small numpy workload (100 products of 20 x 20 matrices): a load gauge."""
    A = np.random.default_rng(1).normal(size=(20, 20))
    out = []
    for _ in range(50):
        t = time.perf_counter()
        for _ in range(100):
            A @ A
        out.append(time.perf_counter() - t)
    return 1e6 * float(np.median(out))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=1000, help="random configurations (default 1000)")
    ap.add_argument("--solvers", default="daqp,daqp-qpsolvers,piqp,highs",
                    help="back ends to compare (daqp-qpsolvers: DAQP through qpsolvers' interface)")
    ap.add_argument("--highs-n", type=int, default=100, help="configurations for HiGHS (slow; default 100)")
    ap.add_argument("--secondary", default="force", help="force | effort | none")
    args = ap.parse_args()
    robot = RobotModel()
    names = args.solvers.split(",")
    planners = {s: Planner(robot, PlanOptions(solver=s.split("-")[0], via_qpsolvers=s.endswith("-qpsolvers"),
                                              secondary=args.secondary)) for s in names}
    todo = cases(robot, args.n)
    gauge_before = reference_workload_us()
    for s, p in planners.items():  # warm up (imports, first calls)
        for q, mat in todo[:5]:
            p.solve(q, mat)
    times = {s: {k: [] for k in STAGES} for s in names}
    v = {s: [] for s in names}
    cpu = {s: [] for s in names}
    for i, (q, mat) in enumerate(todo):
        for s in names:
            if s == "highs" and i >= args.highs_n:
                continue
            c0 = time.process_time()
            res = planners[s].solve(q, mat)
            cpu[s].append(time.process_time() - c0)
            for k in STAGES:
                times[s][k].append(res.timings.get(k, 0.0))
            v[s].append(res.v_max)
    print(f"median time per stage (us) over {args.n} random configurations and materials, h = 20, dt = 25 ms, "
          f"secondary = {args.secondary}")
    print(f"{'stage':<14}" + "".join(f"{s:>12}" for s in names))
    for k in STAGES:
        print(f"{k:<14}" + "".join(f"{1e6 * np.median(times[s][k]):12.1f}" for s in names))
    print(f"{'p90 total':<14}" + "".join(f"{1e6 * np.percentile(times[s]['total'], 90):12.1f}" for s in names))
    print(f"{'CPU total':<14}" + "".join(f"{1e6 * np.median(cpu[s]):12.1f}" for s in names))
    print(f"{'n solves':<14}" + "".join(f"{len(times[s]['total']):12d}" for s in names))
    print("(stages: wall-clock perf_counter inside solve; CPU total: process_time of the whole call, which a busy"
          " shared machine inflates less; process_time ticks are coarse, the median is what counts)")
    for s in names:
        med = np.median(times[s]["total"]) * 1e3
        med_cpu = np.median(cpu[s]) * 1e3
        print(f"{s}: median full solve {med:.3f} ms wall ({med_cpu:.3f} ms CPU) = {med / 1.0:.2f} x the 1 ms budget "
              f"({med_cpu:.2f} x by CPU), {med / 0.25:.2f} x the 0.25 ms goal")
    print(f"load gauge (100 products of 20 x 20 matrices): {gauge_before:.0f} us before, "
          f"{reference_workload_us():.0f} us after (compare between runs: higher means a busier machine)")
    ref = names[0]
    for s in names[1:]:
        m = min(len(v[s]), len(v[ref]))
        diff = np.max(np.abs(np.array(v[s][:m]) - np.array(v[ref][:m])) / np.maximum(np.array(v[ref][:m]), 1e-3))
        print(f"largest relative difference of v_max, {s} vs {ref}: {diff:.1e}")
    # The polygon by Bretl-Lall (repeated LPs) against the direct construction, same configurations
    bl = Planner(robot, PlanOptions(polygon="bretl-lall"))
    direct = planners[names[0]]
    tb, td = [], []
    for q, _ in todo[:200]:
        t = time.perf_counter()
        bl.limits(q)
        tb.append(time.perf_counter() - t)
        t = time.perf_counter()
        direct.limits(q)
        td.append(time.perf_counter() - t)
    print(f"limits incl. polygon, median of 200: direct {1e6 * np.median(td):.1f} us, "
          f"Bretl-Lall (daqp LPs of eq. 12) {1e6 * np.median(tb):.1f} us")


if __name__ == "__main__":
    main()
