"""Planning against an uncertain material: its nominal point, the corners and centre of its 95 % box.

A learned material carries 95 % intervals of stiffness and damping. The robust
speed is the smallest optimum over the nominal point ``(k, d)``, the four
corners of the box ``[k_lo, k_hi] x [d_lo, d_hi]`` and its centre; the label
says which one binds. The nominal point is always one of the cases, so the
robust speed is never above the nominal one (a material file whose box excludes
its nominal values is refused when it is read, see :mod:`impact.material`).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from impact.errors import PlanError
from impact.material import Material
from impact.plan.planner import DEFAULT_NORMAL, PlanOptions, Planner
from impact.plan.result import PlanResult
from impact.robot import RobotModel


def interval_cases(material: Material) -> list[tuple[str, Material]]:
    """``(label, material)`` for the nominal point, the box corners and its centre (an axis without interval stays
    nominal; repeated points are solved once)."""
    if material.stiffness_ci95 is None and material.damping_ci95 is None:
        raise PlanError(
            f"material {material.name!r} has no stiffness_ci95/damping_ci95 intervals; robust planning needs a "
            "material file written by `impact identify` (or plan without --robust)"
        )
    k_lo, k_hi = material.stiffness_ci95 or (material.stiffness, material.stiffness)
    d_lo, d_hi = material.damping_ci95 or (material.damping, material.damping)
    if k_lo <= 0:
        raise PlanError(f"material {material.name!r}: the stiffness interval [{k_lo}, {k_hi}] N/m reaches zero; "
                        "the identification is too uncertain for robust planning")
    d_lo = max(0.0, d_lo)
    cases = []
    for k_name, k in (("low", k_lo), ("high", k_hi)):
        for d_name, d in (("low", d_lo), ("high", d_hi)):
            cases.append((f"{k_name} stiffness {k:.6g} N/m, {d_name} damping {d:.6g} N s/m", (k, d)))
    cases.append((f"centre {0.5 * (k_lo + k_hi):.6g} N/m, {0.5 * (d_lo + d_hi):.6g} N s/m",
                  (0.5 * (k_lo + k_hi), 0.5 * (d_lo + d_hi))))
    # the nominal point too: robust <= nominal by construction, whatever the box (last, so that a tie keeps
    # the label of a box case)
    cases.append((f"nominal stiffness {material.stiffness:.6g} N/m, damping {material.damping:.6g} N s/m",
                  (material.stiffness, material.damping)))
    out, seen = [], set()
    for label, (k, d) in cases:
        if (k, d) in seen:
            continue
        seen.add((k, d))
        out.append((label, Material(material.name, k, d, material.max_penetration)))
    return out


def plan_robust(planner: Planner, q: np.ndarray, material: Material, normal: np.ndarray | None = None,
                **kw: Any) -> tuple[PlanResult, str]:
    """Smallest optimum over the nominal point and the 95 % box's corners and centre, and the label of that case."""
    normal = DEFAULT_NORMAL if normal is None else normal
    best: PlanResult | None = None
    label = ""
    for name, case in interval_cases(material):
        res = planner.solve(q, case, normal=normal, **kw)
        if best is None or res.v_max < best.v_max:
            best, label = res, name
    assert best is not None  # the nominal point is always one of the cases
    return best, label


def plan_impact(robot: RobotModel, q: np.ndarray, material: Material, normal: np.ndarray | None = None,
                options: PlanOptions | None = None, **kw: Any) -> PlanResult:
    """One solve with a fresh :class:`Planner` (convenience; reuse a Planner for many solves)."""
    return Planner(robot, options).solve(q, material, normal=DEFAULT_NORMAL if normal is None else normal, **kw)
