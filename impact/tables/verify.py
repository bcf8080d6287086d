"""Checking a table against the exact MPC at random off-grid points, and certifying a margin.

``verify`` draws N points uniformly inside the grid (continuous axes) and
uniformly over the labels (discrete axes), solves the exact problem there (the
same IK, reference posture, planner options and robust setting as the build,
read from the table's metadata) and compares the lookup with the optimum:

* a **violation** is a point where ``lookup > optimum + tolerance``
  (``tolerance`` = 1e-6 m/s by default: the solvers' accuracy, not a safety allowance);
* the **worst overshoot** is ``max(lookup - optimum)`` (negative when the table
  is below the optimum everywhere it was tested);
* **conservatism** is the median of ``lookup / optimum`` over points with a
  positive optimum and an ok lookup (1 = no speed given away).

The project's approach: tables are conservative *by construction* (the cell
minimum rule of :mod:`impact.tables.conservative`), and ``verify`` checks it.
``--certify`` is the second line of defence: it measures the raw interpolant
(margin 0) and rewrites the file atomically with
``margin = safety_factor * max(0, worst raw overshoot)`` (safety factor 2 by
default), which every lookup subtracts. With no overshoot found, the margin
stays 0 and the file records that it was certified, with how many samples.
Certifying again never lowers the margin: the file keeps the larger of its
margin and the newly measured one (a rebuilt table starts from 0).

A posture-checked table (posture channels and a recorded tolerance) is also
checked where a robot may really be: each point's posture is moved at random
inside the recorded tolerance box (clipped to the joint limits), the table is
looked up posture-checked at that posture's own coordinates (its tool position,
or its axis joints) and compared with the exact MPC at that posture. Those
overshoots count in the certified margin too (``posture_*`` in the report).
"""
from __future__ import annotations

import math
import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from impact.errors import TableError, UnreachableError
from impact.pools import ending
from impact.tables.evaluate import Evaluator
from impact.tables.grid import table_spec
from impact.tables.grid_spec import GridSpec
from impact.tables.inputs import changes, from_mapping, input_digests
from impact.tables.schedulers import pool_worker_init
from impact.tables.format import AxisKind, Status, write_table
from impact.tables.reader import Table

DEFAULT_TOLERANCE = 1e-6  # m/s
DEFAULT_SAFETY_FACTOR = 2.0


@dataclass(frozen=True)
class VerifyReport:
    """Outcome of checking a table at random points (speeds in m/s)."""

    table: str
    samples: int
    seed: int
    tolerance: float
    margin: float  # the margin the lookups used
    solved: int  # points where the exact problem was solved (reachable)
    unreachable: int  # points where IK found no configuration
    unreachable_with_value: int  # of those, points where the table still gives a positive speed
    lookup_not_ok: int  # points whose lookup status is not ok (value 0)
    violations: int
    worst_overshoot: float  # max(lookup - optimum); -inf when nothing was solved
    worst_point: list[float] | None
    raw_worst_overshoot: float  # the same for the interpolant without margin
    conservatism_median: float | None
    conservatism_p05: float | None
    # postures inside the recorded tolerance (posture-checked tables): each point again with the joint
    # angles moved at random within the tolerance box, the lookup posture-checked, the optimum solved there
    posture_samples: int = 0  # of those, lookups the posture check accepted (ok)
    posture_tolerance: float | None = None  # rad, the box's half width
    posture_violations: int = 0
    posture_raw_worst_overshoot: float = -math.inf  # margin 0, m/s

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class Comparison:
    """Per-point values of one verification run."""

    points: np.ndarray  # (N, d) in the table's axis order
    optimum: np.ndarray  # exact v_max (0 where unreachable)
    reachable: np.ndarray  # bool
    lookup: np.ndarray  # with the table's margin
    raw_lookup: np.ndarray  # margin 0
    status: np.ndarray
    posture: PostureComparison | None = None


@dataclass(frozen=True)
class PostureComparison:
    """The same points with the joint angles moved inside the posture tolerance (see :func:`posture_box`)."""

    tolerance: float  # rad
    points: np.ndarray  # the table coordinates of the moved postures
    q: np.ndarray  # (N, nq) the moved postures, rad
    optimum: np.ndarray  # exact v_max there (0 where not solved)
    solved: np.ndarray  # bool
    lookup: np.ndarray  # posture-checked, with the table's margin
    raw_lookup: np.ndarray  # posture-checked, margin 0
    status: np.ndarray


def _spec_of(table: Table) -> GridSpec:
    spec = table_spec(table)
    if spec is None:
        raise TableError(f"{table.source}: the metadata holds no grid spec; only tables built by "
                         "`impact tables build` can be verified")
    return spec


def check_robot_inputs(table: Table, spec: GridSpec) -> None:
    """TableError if the limits file or the URDF the table was built from changed since (their digests are in
    the metadata of tables built by this version): the exact MPC would check the table against another robot."""
    stored = from_mapping(table.metadata.get("inputs"))
    if stored is None:  # a table from before the digests: nothing to compare with
        return
    keys = ("limits", "urdf")
    now = tuple(d for d in input_digests(spec) if d.key in keys)
    diff = changes(tuple(d for d in stored if d.key in keys), now)
    if diff:
        raise TableError(f"{table.source}: {'; '.join(diff)} since the table was built, so the exact MPC would "
                         "check it against another robot; restore the file or rebuild the table")


def random_points(table: Table, samples: int, seed: int) -> np.ndarray:
    """Uniform points inside the grid (axis order of the table); labels drawn uniformly."""
    rng = np.random.default_rng(seed)
    cols = []
    for a in table.axes:
        if a.kind == AxisKind.DISCRETE:
            cols.append(rng.integers(0, a.count, samples).astype(float))
        else:
            cols.append(rng.uniform(a.min, a.max, samples))
    return np.column_stack(cols)


def exact_optima(spec_json: str, points: np.ndarray, offsets: np.ndarray | None = None,
                 tolerance: float = 0.0) -> tuple[np.ndarray, ...]:
    """Exact ``v_max`` (0 where not ok) and reachability at table coordinates (runs in a worker).

    With ``offsets`` ((N, nq) in [-1, 1]) and ``tolerance`` (rad): also the posture ``q + tolerance * offset``
    (clipped to the joint limits) of each reachable point, its table coordinates (the tool position of that
    posture, or its axis joints) and the exact ``v_max`` there: what a robot inside the tolerance gets."""
    spec = GridSpec.from_json(spec_json)
    ev = Evaluator(spec, core="reference")  # the exact MPC on the reference path: independent of the build's
    nc = len(spec.config_axes)
    names = [a.name for a in ev.lattice.axes]
    optimum = np.zeros(len(points))
    reachable = np.ones(len(points), dtype=bool)
    moved_points = np.array(points, dtype=float, copy=True)
    moved_q = np.full((len(points), len(ev.robot.joint_names)), np.nan)
    moved_optimum = np.zeros(len(points))
    for i, p in enumerate(points):
        try:
            q = ev.configuration(p[:nc])
        except UnreachableError:
            reachable[i] = False
            continue
        material = ev.material_at(dict(zip(names[nc:], p[nc:], strict=True)))
        v, _m, _b, status = ev.solve(q, material)
        optimum[i] = v if status == Status.OK else 0.0
        if offsets is None:
            continue
        moved = np.clip(q + tolerance * offsets[i], ev.robot.limits.q_min, ev.robot.limits.q_max)
        moved_q[i] = moved
        moved_points[i, :nc] = configuration_coordinates(ev, moved)
        v, _m, _b, status = ev.solve(moved, material)
        moved_optimum[i] = v if status == Status.OK else 0.0
    if offsets is None:
        return optimum, reachable
    return optimum, reachable, moved_points, moved_q, moved_optimum


def configuration_coordinates(ev: Evaluator, q: np.ndarray) -> np.ndarray:
    """The configuration axes' coordinates of posture ``q``: the tool position, or the axis joints' angles."""
    if ev.spec.mode == "position":
        position = np.asarray(ev.robot.tool_position(q), dtype=float)
        return np.array([position["xyz".index(a.name)] for a in ev.spec.config_axes])
    joints = list(ev.robot.joint_names)
    return np.array([q[joints.index(a.name)] for a in ev.spec.config_axes])


def posture_box(table: Table) -> float:
    """The recorded posture tolerance (rad) a verification moves the joints within; 0 without posture data."""
    info = table.metadata.get("posture")
    if not table.posture_checked or not isinstance(info, dict):
        return 0.0
    tolerance = float(info.get("tolerance_rad", 0.0) or 0.0)
    return tolerance * (1.0 - 1e-6) if tolerance > 0 else 0.0  # strictly inside, as a robot the check accepts


def compare(table: Table, points: np.ndarray, workers: int = 1, offsets: np.ndarray | None = None) -> Comparison:
    """Exact optimum and lookups at ``points``; ``workers`` processes solve the optima (same results for any count).
    ``offsets`` ((N, nq) in [-1, 1]): also each point's posture moved inside the table's posture tolerance."""
    spec = _spec_of(table)
    check_robot_inputs(table, spec)
    spec_json = spec.to_json()
    tolerance = posture_box(table) if offsets is not None else 0.0
    if tolerance <= 0.0:
        offsets = None
    if workers <= 1 or len(points) < 32:
        answers = [exact_optima(spec_json, points, offsets, tolerance)]
    else:
        n_parts = min(len(points), 4 * workers)
        parts = np.array_split(points, n_parts)
        offset_parts = [None] * n_parts if offsets is None else np.array_split(offsets, n_parts)
        # ending: SIGTERM, Ctrl-C or an error ends the workers at once (none left computing)
        with ending(ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"),
                                        initializer=pool_worker_init)) as pool:
            answers = list(pool.map(exact_optima, [spec_json] * n_parts, parts, offset_parts, [tolerance] * n_parts))
    optimum = np.concatenate([a[0] for a in answers])
    reachable = np.concatenate([a[1] for a in answers])
    looked = table.lookup(points)
    raw = table.with_margin(0.0).lookup(points)
    posture = None
    if offsets is not None:
        moved_points = np.concatenate([a[2] for a in answers])
        moved_q = np.concatenate([a[3] for a in answers])
        moved_optimum = np.concatenate([a[4] for a in answers])
        solved = reachable & np.isfinite(moved_q).all(axis=1)
        q_for_lookup = np.where(solved[:, None], moved_q, 0.0)
        checked = table.lookup_checked(moved_points, q_for_lookup)
        checked_raw = table.with_margin(0.0).lookup_checked(moved_points, q_for_lookup)
        posture = PostureComparison(tolerance, moved_points, moved_q, moved_optimum, solved,
                                    checked.value.astype(float), checked_raw.value.astype(float), checked.status)
    return Comparison(points, optimum, reachable, looked.value.astype(float), raw.value.astype(float), looked.status,
                      posture)


def summarise(table: Table, c: Comparison, seed: int, tolerance: float) -> VerifyReport:
    r = c.reachable
    over = c.lookup[r] - c.optimum[r]
    raw_over = c.raw_lookup[r] - c.optimum[r]
    worst = float(over.max()) if over.size else -math.inf
    worst_point = c.points[r][int(np.argmax(over))].tolist() if over.size else None
    ratio_mask = r & (c.optimum > 0) & (c.status == Status.OK)
    ratios = c.lookup[ratio_mask] / c.optimum[ratio_mask]
    return VerifyReport(
        table=table.source, samples=len(c.points), seed=seed, tolerance=tolerance, margin=table.margin,
        solved=int(r.sum()), unreachable=int((~r).sum()),
        unreachable_with_value=int(np.sum(~r & (c.lookup > 0))),
        lookup_not_ok=int(np.sum(c.status != Status.OK)),
        violations=int(np.sum(over > tolerance)), worst_overshoot=worst, worst_point=worst_point,
        raw_worst_overshoot=float(raw_over.max()) if raw_over.size else -math.inf,
        conservatism_median=float(np.median(ratios)) if ratios.size else None,
        conservatism_p05=float(np.percentile(ratios, 5)) if ratios.size else None,
        **_posture_summary(c.posture, tolerance),
    )


def _posture_summary(p: PostureComparison | None, tolerance: float) -> dict[str, Any]:
    if p is None:
        return {}
    ok = p.solved & (p.status == Status.OK)
    over = p.lookup[ok] - p.optimum[ok]
    raw_over = p.raw_lookup[ok] - p.optimum[ok]
    return {"posture_samples": int(ok.sum()), "posture_tolerance": p.tolerance,
            "posture_violations": int(np.sum(over > tolerance)),
            "posture_raw_worst_overshoot": float(raw_over.max()) if raw_over.size else -math.inf}


def verify_table(path: Path | str, samples: int, seed: int = 0, tolerance: float = DEFAULT_TOLERANCE,
                 workers: int = 1) -> tuple[VerifyReport, Comparison]:
    """Check the table at ``samples`` random points (see the module docstring)."""
    if samples < 1:
        raise TableError(f"--samples {samples}: give at least 1")
    if not (math.isfinite(tolerance) and tolerance >= 0):
        raise TableError(f"--tolerance {tolerance}: give a finite value >= 0 (m/s)")
    table = Table.open(path)
    points = random_points(table, samples, seed)
    offsets = np.random.default_rng([seed, 1]).uniform(-1.0, 1.0, (samples, len(table.metadata.get("joint_names", ()))))
    comparison = compare(table, points, workers, offsets if posture_box(table) > 0 else None)
    return summarise(table, comparison, seed, tolerance), comparison


def certified_margin(report: VerifyReport, safety_factor: float = DEFAULT_SAFETY_FACTOR) -> float:
    """``safety_factor * max(0, worst overshoot of the raw interpolant)`` (m/s)."""
    if not (math.isfinite(safety_factor) and safety_factor >= 1.0):
        raise TableError(f"--safety-factor {safety_factor}: give a finite factor >= 1")
    worst = [w for w in (report.raw_worst_overshoot, report.posture_raw_worst_overshoot) if math.isfinite(w)]
    return safety_factor * max(0.0, *worst) if worst else 0.0


def certify(path: Path | str, report: VerifyReport, safety_factor: float = DEFAULT_SAFETY_FACTOR) -> float:
    """Rewrite the table atomically with the certified margin; return the margin (m/s).

    Certification only keeps or raises a margin: the new margin is the larger
    of the table's current margin and the one this report measures. A run with
    fewer samples (or luckier points) finds a smaller overshoot, which says
    nothing against the larger one found before; only a rebuild (a fresh
    table, margin 0) starts over. Earlier certifications are kept in
    ``certification_history``.
    """
    table = Table.open(path)
    measured = certified_margin(report, safety_factor)
    previous = float(table.margin)
    margin = max(previous, measured)
    meta = dict(table.metadata)
    history = list(meta.get("certification_history", []) or [])
    if isinstance(meta.get("certification"), dict):
        history.append(meta["certification"])
    meta["certification"] = {
        "samples": report.samples, "seed": report.seed,
        "raw_worst_overshoot": report.raw_worst_overshoot if math.isfinite(report.raw_worst_overshoot) else None,
        "safety_factor": safety_factor, "measured_margin": measured, "previous_margin": previous, "margin": margin,
        "posture_samples": report.posture_samples, "posture_tolerance": report.posture_tolerance,
        "posture_raw_worst_overshoot": (report.posture_raw_worst_overshoot
                                        if math.isfinite(report.posture_raw_worst_overshoot) else None),
        "rule": "margin = max(previous margin, safety_factor * max(0, worst overshoot of the margin-free interpolant "
                "over the exact MPC at the samples, at the table's postures and at postures moved at random inside "
                "the recorded posture tolerance)); certification never lowers a margin, only a rebuild resets it",
    }
    if history:
        meta["certification_history"] = history
    meta["margin_source"] = "impact tables verify --certify"
    channels = {c.name: np.array(table.channel(c.name)) for c in table.channels}
    units = {c.name: c.unit for c in table.channels}
    write_table(path, table.axes, channels, meta, force=True, margin=margin, units=units)
    return margin
