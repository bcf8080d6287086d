"""Benchmark of the inverse kinematics with and without each small-array speed tweak, side by side.

    .venv/bin/python bench/ik.py [--n 40] [--rounds 5] [--json]

Solves IK (as a table build places its nodes: tolerance 1e-6, posture gain 0.5) at
N tool positions over a table-sized box, once per kernel set of
:mod:`impact.robot.fastmath`: ``plain`` (numpy throughout), ``plain`` plus one
tweak (``+cross``, ``+inv``, ``+clip``, ``+norm``) and ``all`` of them. The sets
take turns in rounds on the same positions so that the load of the shared machine
hits them alike (point by point, the order rotating each round); each set's time is
the sum over positions of its best solve there (and of its median), printed with the
share of the plain time it saves. A tweak is worth keeping when it saves at least
10 % of the IK time. Every set must give the same configurations (checked, to
1e-12 rad): the tweaks change speed, not answers.

The candidates are defined here; the kept ones (cross product, private inverse) are also
impact.robot.fastmath.cross_fast / inv_fast, the others (clip, norm) were removed from the
package after this measurement (< 10 % of the IK time).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from impact.robot import fastmath  # noqa: E402
from impact.robot.fastmath import IKKernels  # noqa: E402
from impact.robot.ik import solve_ik  # noqa: E402
from impact.robot.model import READY_POSE  # noqa: E402
from impact.robot.presets import resolve_robot  # noqa: E402


def cross_tolist(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def inv_private(a: np.ndarray) -> np.ndarray:
    from numpy.linalg import _umath_linalg

    return _umath_linalg.inv(a, signature="d->d")


def clip_minmax(q: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    return np.minimum(np.maximum(q, low), high)


def norm_dot(v: np.ndarray) -> float:
    return math.sqrt(float(v.dot(v)))


TWEAKS = {"cross": cross_tolist, "inv": inv_private, "clip": clip_minmax, "norm": norm_dot}


def kernel_sets() -> dict[str, IKKernels]:
    plain = fastmath.PLAIN
    sets = {"plain": plain}
    for name, fn in TWEAKS.items():
        sets[f"+{name}"] = IKKernels(**{**plain.__dict__, name: fn})
    sets["all"] = IKKernels(**TWEAKS)
    for name in TWEAKS:  # leave one out: what the tweak adds on top of the others
        sets[f"all-{name}"] = IKKernels(**{**TWEAKS, name: getattr(plain, name)})
    sets["package"] = fastmath.FAST  # what solve_ik uses by default
    return sets


def positions(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(0.35, 0.6, n), rng.uniform(-0.2, 0.2, n), rng.uniform(0.1, 0.45, n)])


def one_round(robot, points: np.ndarray, sets: dict[str, IKKernels],
              order: list[str]) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Each set's time per point (s); the sets alternate point by point (in ``order``)."""
    normal = np.array([0.0, 0.0, -1.0])
    times = {name: np.empty(len(points)) for name in sets}
    qs: dict[str, list[np.ndarray]] = {name: [] for name in sets}
    for i, p in enumerate(points):
        for name in order:
            t0 = time.perf_counter()
            q = solve_ik(robot, p, normal, READY_POSE, tol=1e-6, posture_gain=0.5, kernels=sets[name])
            times[name][i] = time.perf_counter() - t0
            qs[name].append(q)
    return times, {name: np.array(v) for name, v in qs.items()}


def call_counts(robot, points: np.ndarray) -> dict[str, float]:
    """Calls of each kernel per IK solve (plain kernels, counted)."""
    counts = {name: 0 for name in TWEAKS}
    plain = fastmath.PLAIN

    def counted(name):
        fn = getattr(plain, name)

        def wrapper(*a):
            counts[name] += 1
            return fn(*a)
        return wrapper

    kernels = IKKernels(**{name: counted(name) for name in TWEAKS})
    for p in points:
        solve_ik(robot, p, np.array([0.0, 0.0, -1.0]), READY_POSE, tol=1e-6, posture_gain=0.5, kernels=kernels)
    return {name: c / len(points) for name, c in counts.items()}


def call_costs(repeat: int = 7, number: int = 3000) -> dict[str, tuple[float, float]]:
    """Best time of one call (s), plain and tweak, on the IK's own shapes (3-vectors, 6 x 6, 7-vectors)."""
    import timeit

    rng = np.random.default_rng(1)
    a, b, v7, lo, hi = rng.normal(size=3), rng.normal(size=3), rng.normal(size=7), -np.ones(7), np.ones(7)
    m = rng.normal(size=(6, 6))
    m = m @ m.T + np.eye(6)
    args = {"cross": (a, b), "inv": (m,), "clip": (v7, lo, hi), "norm": (v7,)}
    out = {}
    for name, fn in TWEAKS.items():
        plain = getattr(fastmath.PLAIN, name)
        t = [min(timeit.repeat(lambda f=f: f(*args[name]), repeat=repeat, number=number)) / number
             for f in (plain, fn)]
        out[name] = (t[0], t[1])
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=40, help="tool positions")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    robot = resolve_robot()
    points = positions(args.n)
    sets = kernel_sets()
    times: dict[str, list[np.ndarray]] = {name: [] for name in sets}
    answers: dict[str, np.ndarray] = {}
    order = list(sets)
    for k in range(args.rounds):
        per_point, answers = one_round(robot, points, sets, order[k % len(order):] + order[:k % len(order)])
        for name, dt in per_point.items():
            times[name].append(dt)
    ref = answers["plain"]
    for name, qs in answers.items():
        gap = float(np.max(np.abs(qs - ref)))
        if gap > 1e-12:
            raise SystemExit(f"{name}: configurations differ from plain numpy by {gap:.3g} rad")
    # each point's least disturbed solve over the rounds, summed: load bursts of the shared machine drop out
    best = {name: float(np.min(np.array(t), axis=0).sum()) for name, t in times.items()}
    median = {name: float(np.median(np.array(t), axis=0).sum()) for name, t in times.items()}
    report: dict[str, dict[str, float]] = {
        name: {"best_s": t, "median_s": median[name], "per_solve_us": t / args.n * 1e6,
               "saves_fraction": 1.0 - t / best["plain"]} for name, t in best.items()}
    if args.json:
        print(json.dumps({"n": args.n, "rounds": args.rounds, "sets": report}, indent=2))
        return
    print(f"IK of {args.n} positions, per position the best of {args.rounds} rounds, summed (numpy {np.__version__}); saves: share of "
          "the plain numpy time")
    for name, r in report.items():
        print(f"  {name:10s} {r['best_s'] * 1e3:8.1f} ms (median {r['median_s'] * 1e3:6.1f})  "
              f"{r['per_solve_us']:6.0f} us/solve  "
              f"saves {r['saves_fraction']:6.1%}")
    print("each tweak: share of the plain IK time it saves alone (+X vs plain), on top of the others (all vs "
          "all-X), and estimated from its calls per solve x the per-call saving (timeit, best of 7)")
    counts, costs = call_counts(robot, points[:5]), call_costs()
    t_plain = report["plain"]["per_solve_us"] * 1e-6
    for name in TWEAKS:
        alone, top = report[f"+{name}"]["saves_fraction"], report["all"]["best_s"]
        on_top = 1.0 - top / report[f"all-{name}"]["best_s"]
        c_plain, c_fast = costs[name]
        estimate = counts[name] * (c_plain - c_fast) / t_plain
        verdict = "keep" if min(alone, on_top) >= 0.10 else "< 10 %: plain numpy"
        print(f"  {name:6s} alone {alone:6.1%}  on top {on_top:6.1%}  estimate {estimate:6.1%} "
              f"({counts[name]:.0f} calls/solve, {c_plain * 1e6:.2f} -> {c_fast * 1e6:.2f} us)  {verdict}")


if __name__ == "__main__":
    main()
