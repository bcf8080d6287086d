"""The conventional baseline: a guarded approach at one fixed speed that does not know the material.

Practice without a material model: the integrator picks one contact speed
that is safe for *every* material the cell may meet, and approaches at that
speed everywhere. Here that speed is the smallest safe pre-impact velocity over
the candidate materials at the contact point, read from the same table (or
planned with the same planner) as the impact-aware controller, so the baseline
is exactly as safe and the comparison isolates what knowing the material buys.
The baseline uses the same controller, approach accelerations and contact
controller; only its speed limit differs (see ``docs/closed-loop.md``).
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from impact.errors import InputError
from impact.material import Material
from impact.plan import Planner
from impact.sim.speed_limits import FixedSpeedLimit
from impact.tables import Table
from impact.tables.format import AxisKind
from impact.tables.query import table_point


@dataclass(frozen=True)
class GuardedSpeed:
    """The baseline's fixed approach speed and where it comes from."""

    value: float  # m/s
    rule: str  # how it was chosen (human readable)
    candidates: dict[str, float] = field(default_factory=dict)  # material -> safe speed there, m/s

    def speed_limit(self) -> FixedSpeedLimit:
        return FixedSpeedLimit(self.value)


def table_materials(table: Table) -> list[tuple[str, dict[str, float] | int]]:
    """Every material the table holds: labels of a discrete axis, or the nodes of continuous material axes."""
    discrete = [i for i, a in enumerate(table.axes) if a.kind == AxisKind.DISCRETE]
    if discrete:
        axis = table.axes[discrete[0]]
        return [(label, idx) for idx, label in enumerate(axis.labels)]
    names = [a.name for a in table.axes if a.name in ("stiffness", "damping", "max_penetration")]
    if not names:
        raise InputError("the table has no material axis; give the baseline speed with --baseline-speed")
    grids = [a.values() for a in table.axes if a.name in names]
    out: list[tuple[str, dict[str, float] | int]] = []
    for combo in itertools.product(*grids):
        values = dict(zip(names, (float(v) for v in combo)))
        out.append((", ".join(f"{k}={v:.6g}" for k, v in values.items()), values))
    return out


def guarded_speed_from_table(table: Table, position: np.ndarray, planned: Material) -> GuardedSpeed:
    """Smallest ``v_safe`` over the table's materials at the tool ``position`` (m)."""
    candidates: dict[str, float] = {}
    for label, spec in table_materials(table):
        point = table_point(table, position, planned, None if isinstance(spec, dict) else label)
        if isinstance(spec, dict):
            for i, axis in enumerate(table.axes):
                if axis.name in spec:
                    point[i] = spec[axis.name]
        answer = table.lookup_one(point)
        candidates[label] = float(answer.value) if answer.status == 0 else 0.0
    value = min(candidates.values())
    if value <= 0.0:
        raise InputError(f"the table gives no safe speed for some material at {np.round(position, 3).tolist()} m "
                         f"({candidates}); the baseline would never move")
    return GuardedSpeed(value, "smallest table v_safe over the table's materials at the contact point", candidates)


def guarded_speed_from_planner(planner: Planner, q_contact: np.ndarray, materials: list[Material],
                               normal: np.ndarray) -> GuardedSpeed:
    """Smallest planned ``v_max`` over candidate ``materials`` at the contact configuration."""
    if not materials:
        raise InputError("the baseline needs at least one candidate material")
    candidates = {m.name: float(planner.solve(q_contact, m, normal).v_max) for m in materials}
    value = min(candidates.values())
    if value <= 0.0:
        raise InputError(f"a candidate material has no safe speed at the contact pose ({candidates})")
    return GuardedSpeed(value, "smallest planned v_max over the candidate materials at the contact pose", candidates)
