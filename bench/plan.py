"""Benchmark of one full plan solve (limits, polygon, LP, secondary QP), back ends side by side.

    .venv/bin/python bench/plan.py [--n 1000] [--solvers daqp,fast,piqp,highs] [--highs-n 100]
                                   [--baseline REV] [--blas-threads 1|default|1,default] [--gc freeze|default]

Prints the median time of each stage over N random configurations and materials, the ratio
of the median full solve to the 1 ms budget in which the paper re-solved online, and the goal
of 0.25 ms. ``fast`` is the fast path (``PlanOptions(core="fast")``, impact/plan/fast.py: one call into
the compiled core for limits, polygon, the certified simplex LP, the binding sums and the Goldfarb-Idnani
secondary QP) beside the reference path ``daqp``: both in the same run, with their ratio, p99 and how many
fast solves the core certified itself. The fast path's stages: model_terms (Pinocchio, Python), assembly
(the core's limits, polygon and rows), lp (the core's LP, certificate and binding sums), binding (ranking
and wording, Python), qp (the core's QP, KKT check and trajectory, then the result objects, Python). Every column runs in its own worker process on the same configurations, and the
workers take turns in blocks of 50 solves, so that the load of the shared machine hits all
columns alike: compare the columns, not absolute numbers.

``--baseline REV`` adds columns for the planner as it was at git revision REV (exported with
``git archive`` into a temporary folder, its compiled core built there when it has one): before/after
from one run, and a check that both give the same v_max. ``--blas-threads``: OpenBLAS threads of the workers (OPENBLAS_NUM_THREADS).
Threads cannot help on these tiny matrices and may cost, so the default is 1 (measured here
with ``1,default``: no difference beyond noise); ``default`` leaves the library's own choice.
"""
from __future__ import annotations

import argparse
import gc
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

STAGES = ("model_terms", "polygon", "assembly", "lp", "binding", "qp", "total")
HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
BLOCK = 50


# -- worker: runs solves on request, in the package found on sys.path[0] ---------------------------
def cases(robot, n: int, seed: int = 0):
    import numpy as np

    from impact.errors import ModelError
    from impact.material import Material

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


def worker(n: int, solvers: list[str], secondary: str, gc_mode: str) -> None:
    """Answer one JSON request per stdin line with one JSON line on stdout."""
    import numpy as np

    from impact.plan import PlanOptions, Planner
    from impact.robot import RobotModel

    robot = RobotModel()
    try:
        from impact.plan import fast

        certified = fast.SOLVER_LABEL
    except ImportError:  # a --baseline tree from before the fast path: its "fast" column is its daqp path
        fast, certified = None, None

    def options(s: str) -> PlanOptions:
        if s == "fast" and fast is not None:
            return PlanOptions(core="fast", secondary=secondary)
        if s == "fast":
            return PlanOptions(secondary=secondary)
        return PlanOptions(solver=s.split("-")[0], via_qpsolvers=s.endswith("-qpsolvers"), secondary=secondary)

    planners = {s: Planner(robot, options(s)) for s in solvers}
    todo = cases(robot, n)
    for p in planners.values():  # warm up (imports, first calls)
        for q, mat in todo[:5]:
            p.solve(q, mat)
    if gc_mode == "freeze":  # as a 1 kHz loop would: the set-up's objects out of the collector's reach
        gc.freeze()
    print(json.dumps({"ready": True}), flush=True)
    for line in sys.stdin:
        req = json.loads(line)
        if req["kind"] == "solve":
            out = {}
            for s in req["solvers"]:
                p = planners[s]
                rows = []
                for q, mat in todo[req["start"]:req["stop"]]:
                    c0 = time.process_time()
                    res = p.solve(q, mat)
                    cpu = time.process_time() - c0
                    rows.append([res.timings.get(k, 0.0) for k in STAGES] + [cpu, res.v_max,
                                                                             float(res.solver == certified)])
                out[s] = rows
            print(json.dumps(out), flush=True)
        elif req["kind"] == "gauge":
            A = np.random.default_rng(1).normal(size=(20, 20))
            ts = []
            for _ in range(50):
                t = time.perf_counter()
                for _ in range(100):
                    A @ A
                ts.append(time.perf_counter() - t)
            print(json.dumps({"us": 1e6 * float(np.median(ts))}), flush=True)
        elif req["kind"] == "bretl":
            # the polygon by Bretl-Lall (repeated LPs) against the direct construction, same configurations
            bl = Planner(robot, PlanOptions(polygon="bretl-lall"))
            direct = Planner(robot, PlanOptions())
            tb, td = [], []
            for q, _ in todo[:req["n"]]:
                t = time.perf_counter()
                bl.limits(q)
                tb.append(time.perf_counter() - t)
                t = time.perf_counter()
                direct.limits(q)
                td.append(time.perf_counter() - t)
            print(json.dumps({"direct": float(np.median(td)), "bretl": float(np.median(tb))}), flush=True)
        elif req["kind"] == "quit":
            return


# -- parent: starts the workers, hands out blocks, prints the tables -------------------------------
class Worker:
    def __init__(self, label: str, root: Path, threads: str, n: int, solvers: list[str], secondary: str,
                 gc_mode: str) -> None:
        env = dict(os.environ)
        env.pop("OPENBLAS_NUM_THREADS", None)
        if threads != "default":
            env["OPENBLAS_NUM_THREADS"] = threads
        env["PYTHONPATH"] = str(root)
        self.label = label
        self.proc = subprocess.Popen(
            [sys.executable, str(HERE / "plan.py"), "--worker", "--n", str(n), "--solvers", ",".join(solvers),
             "--secondary", secondary, "--gc", gc_mode], stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env, text=True, cwd=root)
        assert json.loads(self.proc.stdout.readline())["ready"]

    def ask(self, **req) -> dict:
        self.proc.stdin.write(json.dumps(req) + "\n")
        self.proc.stdin.flush()
        return json.loads(self.proc.stdout.readline())

    def close(self) -> None:
        self.proc.stdin.write(json.dumps({"kind": "quit"}) + "\n")
        self.proc.stdin.close()
        self.proc.wait()


def export_revision(rev: str, into: Path) -> Path:
    """The ``impact`` package as it was at ``rev`` (git archive), for a side-by-side baseline."""
    archive = subprocess.run(["git", "archive", rev, "impact"], cwd=ROOT, capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    setup = subprocess.run(["git", "show", f"{rev}:setup.py"], cwd=ROOT, capture_output=True)
    if setup.returncode == 0:  # a revision with the compiled core: built in place there
        (into / "setup.py").write_bytes(setup.stdout)
        subprocess.run([sys.executable, "setup.py", "-q", "build_ext", "--inplace"], cwd=into, check=True,
                       capture_output=True)
    return into


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=1000, help="random configurations (default 1000)")
    ap.add_argument("--solvers", default="daqp,fast,daqp-qpsolvers,piqp,highs",
                    help="back ends to compare (daqp-qpsolvers: DAQP through qpsolvers' interface; fast: the fast "
                         "path, core='fast')")
    ap.add_argument("--highs-n", type=int, default=100, help="configurations for HiGHS (slow; default 100)")
    ap.add_argument("--secondary", default="force", help="force | effort | none")
    ap.add_argument("--baseline", default=None, help="git revision to compare with (before/after columns)")
    ap.add_argument("--blas-threads", default="1", help="OPENBLAS_NUM_THREADS of the workers: 1 | default | 1,default")
    ap.add_argument("--gc", default="freeze", choices=("freeze", "default"),
                    help="freeze: the workers call gc.freeze() after their set-up, as a 1 kHz loop would, so that "
                         "Python's cyclic collector does not walk the libraries' objects during solves (default); "
                         "default: the collector as it comes")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    solvers = args.solvers.split(",")
    if args.worker:
        worker(args.n, solvers, args.secondary, args.gc)
        return
    import numpy as np

    tmp = tempfile.TemporaryDirectory()
    trees = [("now", ROOT)]
    if args.baseline:
        trees.insert(0, (f"at {args.baseline}", export_revision(args.baseline, Path(tmp.name))))
    workers, pairs = [], []  # pairs: (baseline column, current column) with the same BLAS setting
    for threads in args.blas_threads.split(","):
        for name, root in trees:
            label = name + ("" if threads == "1" else f", BLAS {threads}")
            workers.append(Worker(label, root, threads, args.n, solvers, args.secondary, args.gc))
        if len(trees) == 2:
            pairs.append((len(workers) - 2, len(workers) - 1))
    print(f"{len(workers)} worker process(es), OPENBLAS_NUM_THREADS = {args.blas_threads} of the workers "
          f"('default': the library's choice); blocks of {BLOCK} solves in turn; garbage collector: {args.gc}",
          flush=True)
    gauge_before = workers[0].ask(kind="gauge")["us"]
    load_before = os.getloadavg()
    data = {(w.label, s): [] for w in workers for s in solvers}
    for start in range(0, args.n, BLOCK):
        stop = min(start + BLOCK, args.n)
        todo = [s for s in solvers if s != "highs" or start < args.highs_n]
        for w in workers:
            for s, rows in w.ask(kind="solve", start=start, stop=stop, solvers=todo).items():
                data[(w.label, s)].extend(rows)
    gauge_after = workers[0].ask(kind="gauge")["us"]
    load_after = os.getloadavg()
    bretl = workers[-1].ask(kind="bretl", n=200)
    for w in workers:
        w.close()

    print(f"median time per stage (us) over {args.n} random configurations and materials, h = 20, dt = 25 ms, "
          f"secondary = {args.secondary}")
    for s in solvers:
        cols = [(w.label, np.array(data[(w.label, s)])) for w in workers]
        width = max(12, *(len(lab) + 2 for lab, _ in cols))
        print(f"\n{s} (n = {cols[0][1].shape[0]})" + ("; ratio = now / baseline, same BLAS setting" if pairs else ""))
        print(f"{'stage':<14}" + "".join(f"{lab:>{width}}" for lab, _ in cols) + "".join(f"{'ratio':>8}" for _ in pairs))
        for i, k in enumerate(STAGES + ("p90 total", "p99 total", "CPU total")):
            if k in ("p90 total", "p99 total"):
                meds = [1e6 * np.percentile(a[:, 6], int(k[1:3])) for _, a in cols]
            elif k == "CPU total":  # column 7: process_time of the whole call
                meds = [1e6 * np.median(a[:, 7]) for _, a in cols]
            else:
                meds = [1e6 * np.median(a[:, i]) for _, a in cols]
            ratios = "".join(f"{meds[b] / meds[a]:8.2f}" if meds[a] > 0 else f"{'':8}" for a, b in pairs)
            print(f"{k:<14}" + "".join(f"{m:{width}.1f}" for m in meds) + ratios)
        for lab, a in cols:
            med, med_cpu = np.median(a[:, 6]) * 1e3, np.median(a[:, 7]) * 1e3
            print(f"  {lab}: median full solve {med:.3f} ms wall ({med_cpu:.3f} ms CPU) = {med / 1.0:.2f} x the 1 ms "
                  f"budget ({med_cpu:.2f} x by CPU), {med / 0.25:.2f} x the 0.25 ms goal")
        ref = cols[0][1][:, 8]
        for lab, a in cols[1:]:
            diff = np.max(np.abs(a[:, 8] - ref) / np.maximum(np.abs(ref), 1e-3))
            print(f"  largest relative difference of v_max, {lab} vs {cols[0][0]}: {diff:.1e}")
    print("\n(stages: wall-clock perf_counter inside solve; CPU total: process_time of the whole call, which a busy"
          " shared machine inflates less; process_time ticks are coarse, the median is what counts)")
    ref_lab = workers[0].label
    for s in solvers[1:]:
        a, b = np.array(data[(ref_lab, s)])[:, 8], np.array(data[(ref_lab, solvers[0])])[:, 8]
        m = min(a.size, b.size)
        diff = np.max(np.abs(a[:m] - b[:m]) / np.maximum(np.abs(b[:m]), 1e-3))
        print(f"largest relative difference of v_max, {s} vs {solvers[0]} ({ref_lab}): {diff:.1e}")
    if "fast" in solvers and "daqp" in solvers:
        print("\nfast path vs reference path (daqp), same run, same cases, alternating blocks:")
        for w in workers:
            a, b = np.array(data[(w.label, "daqp")]), np.array(data[(w.label, "fast")])
            m = min(a.shape[0], b.shape[0])
            diff = np.max(np.abs(b[:m, 8] - a[:m, 8]) / np.maximum(np.abs(a[:m, 8]), 1e-3))
            print(f"  {w.label}: median {1e6 * np.median(b[:, 6]):.1f} / {1e6 * np.median(a[:, 6]):.1f} us = "
                  f"{np.median(b[:, 6]) / np.median(a[:, 6]):.2f}; p99 {1e6 * np.percentile(b[:, 6], 99):.1f} / "
                  f"{1e6 * np.percentile(a[:, 6], 99):.1f} us; CPU median {np.median(b[:, 7]) / np.median(a[:, 7]):.2f}"
                  f"; certified by the core {int(b[:, 9].sum())} of {b.shape[0]}; largest relative v_max "
                  f"difference {diff:.1e}; goal 0.1 ms: {1e3 * np.median(b[:, 6]) / 0.1:.2f} x, "
                  f"p99 goal 0.25 ms: {1e3 * np.percentile(b[:, 6], 99) / 0.25:.2f} x")
    print(f"load gauge (100 products of 20 x 20 matrices): {gauge_before:.0f} us before, {gauge_after:.0f} us after "
          "(compare between runs: higher means a busier machine)")
    print(f"load average (1, 5, 15 min): {', '.join(f'{x:.2f}' for x in load_before)} before, "
          f"{', '.join(f'{x:.2f}' for x in load_after)} after, on {os.cpu_count()} cores")
    print(f"limits incl. polygon, median of 200 ({workers[-1].label}): direct {1e6 * bretl['direct']:.1f} us, "
          f"Bretl-Lall (daqp LPs of eq. 12) {1e6 * bretl['bretl']:.1f} us")


if __name__ == "__main__":
    main()
