"""Where the closed loop's safe pre-impact velocity comes from, every 1 ms cycle (a :class:`SpeedLimit`).

- :class:`TableSpeedLimit`: the runtime table reader's posture-checked lookup at the
  measured ``q`` and tool position, falling back (:func:`posture_fallback`) to the
  planner at that posture where the table refuses it (:func:`table_speed_limit`: the closed
  loop's settings);
- :class:`PlannerSpeedLimit`: the MPC (eq. 15) solved at the current configuration;
- :class:`FixedSpeedLimit`: one speed everywhere (the guarded baseline).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from impact.material import Material
from impact.plan import Planner, PlanStatus, plan_robust
from impact.robot.model import RobotModel
from impact.robot.vectors import unit
from impact.sim.planned import table_plan_options
from impact.tables.format import Status
from impact.tables.material_query import check_planned_material
from impact.tables.query import table_point
from impact.tables.reader import Table

__all__ = ["FixedSpeedLimit", "PlannerSpeedLimit", "SpeedLimit", "SpeedLimitAnswer", "TableSpeedLimit",
           "posture_fallback", "table_point", "table_speed_limit"]  # table_point: impact.tables.query's, importable from here as before


@dataclass(frozen=True)
class SpeedLimitAnswer:
    value: float  # m/s, >= 0 (0 when not ok)
    ok: bool
    status: str  # "ok", or why there is no speed (e.g. "OUT_OF_RANGE")


class SpeedLimit(Protocol):
    """The largest robot-safe pre-impact velocity at the current state (m/s)."""

    def __call__(self, q: np.ndarray, qd: np.ndarray, position: np.ndarray) -> SpeedLimitAnswer: ...


@dataclass
class FixedSpeedLimit:
    """One speed everywhere (the baseline's guarded approach)."""

    value: float  # m/s

    def __call__(self, q: np.ndarray, qd: np.ndarray, position: np.ndarray) -> SpeedLimitAnswer:
        return SpeedLimitAnswer(float(self.value), True, "ok")


@dataclass
class TableSpeedLimit:
    """``v_safe`` from a safe-velocity table through the runtime reader, one posture-checked lookup per call.

    The lookup takes the measured joint angles (:meth:`impact.tables.Table.lookup_checked_one`): a table
    answers only for postures within its certified tolerance of its node postures. When it refuses the
    posture (``POSTURE_MISMATCH``, or ``POSTURE_UNAVAILABLE`` for a table built before posture
    certification), the answer is the ``fallback``'s (e.g. :func:`posture_fallback`: the planner at the
    measured posture), or 0 m/s without one. A refused coordinate or cell (outside the grid, a node not ok)
    is never handed to the fallback: the table must cover the query.

    - ``cap_with_table``: the fallback's answer is capped by the table's (unchecked) value at the position:
      a cap, never a promise (the answer stays <= the fallback's). It costs the table's posture certificate
      (10 % of the speed near the demo's contact, docs/closed-loop.md), so the closed loop does not use it.
    - ``keep_fallback``: once the fallback has answered, it keeps answering at every later call's measured
      posture until :meth:`reset`, also where the table accepts the posture again; the answer there is the
      larger of the two (each is at most the planner at that posture: the table's by its certificate, the
      fallback's by being it). Without it the limit would drop from the planner's value to the table's
      certified one where the posture enters the tolerance, 1-2 mm above the contact, faster than the
      velocity loop can follow.
    """

    table: Table
    material: Material
    label: str | None = None  # label on a discrete material axis (default: material.name)
    fallback: SpeedLimit | None = None  # asked when the table refuses the measured posture
    cap_with_table: bool = True  # min(fallback, table value at the position) on a refused posture
    keep_fallback: bool = False  # once the fallback answered: max(table, fallback) on accepted postures
    lookups: int = field(default=0, init=False)
    fallbacks: int = field(default=0, init=False)  # calls whose posture the table refused (fallback answered)
    kept: int = field(default=0, init=False)  # calls with an accepted posture that the kept fallback answered too
    _fallen_back: bool = field(default=False, init=False)

    def __post_init__(self) -> None:
        table_point(self.table, np.zeros(3), self.material, self.label)  # fail early on a bad label
        check_planned_material(self.table, self.material, self.label)

    def reset(self) -> None:
        """A new approach: the counters at 0, the table answers alone again until it refuses a posture."""
        self.lookups = self.fallbacks = self.kept = 0
        self._fallen_back = False

    def __call__(self, q: np.ndarray, qd: np.ndarray, position: np.ndarray) -> SpeedLimitAnswer:
        point = table_point(self.table, position, self.material, self.label)
        answer = self.table.lookup_checked_one(point, q)
        self.lookups += 1
        refused = answer.status in (Status.POSTURE_MISMATCH, Status.POSTURE_UNAVAILABLE)
        if refused and self.fallback is not None:
            self.fallbacks += 1
            self._fallen_back = self.keep_fallback
            other = self.fallback(q, qd, position)
            value = other.value if other.ok else 0.0
            if self.cap_with_table:
                plain = self.table.lookup_one(point)  # ok here: the coordinates and the cell passed the check
                value = min(value, float(plain.value)) if plain.ok else value
            return SpeedLimitAnswer(value, other.ok, f"{answer.status.name} -> fallback {other.status}")
        ok = answer.status == 0
        if ok and self._fallen_back and self.fallback is not None:
            self.kept += 1
            other = self.fallback(q, qd, position)
            if other.ok and other.value > float(answer.value):
                return SpeedLimitAnswer(other.value, True, f"ok, fallback kept {other.status}")
        return SpeedLimitAnswer(float(answer.value) if ok else 0.0, ok, "ok" if ok else answer.status.name)


def posture_fallback(table: Table, robot: RobotModel, material: Material, normal: np.ndarray) -> PlannerSpeedLimit:
    """The planner at the measured posture with the table's settings (robust if the table is): the safe
    answer where the table's posture check refuses (every cycle: a held value would not be exact)."""
    robust = bool(table.metadata.get("spec", {}).get("robust", False))
    return PlannerSpeedLimit(Planner(robot, table_plan_options(table)), material, unit(normal), robust=robust)


def table_speed_limit(table: Table, robot: RobotModel, material: Material, normal: np.ndarray,
                      label: str | None = None) -> TableSpeedLimit:
    """The closed loop's table speed limit: the table where it accepts the measured posture, else the planner
    at the measured posture (:func:`posture_fallback`), not capped by the table and kept once it answered."""
    return TableSpeedLimit(table, material, label, fallback=posture_fallback(table, robot, material, normal),
                           cap_with_table=False, keep_fallback=True)


@dataclass
class PlannerSpeedLimit:
    """``v_max`` of the MPC solved at the current configuration, every ``every`` calls (held between)."""

    planner: Planner
    material: Material
    normal: np.ndarray
    every: int = 1
    use_velocity: bool = False  # pass the current qd to the planner (default: qd = 0, the table's case)
    robust: bool = False  # plan against the material's 95 % intervals (impact.plan.plan_robust)
    _calls: int = field(default=0, init=False)
    _last: SpeedLimitAnswer | None = field(default=None, init=False)
    solves: int = field(default=0, init=False)

    def __call__(self, q: np.ndarray, qd: np.ndarray, position: np.ndarray) -> SpeedLimitAnswer:
        if self._last is None or self._calls % self.every == 0:
            if self.robust:
                result = plan_robust(self.planner, q, self.material, normal=self.normal,
                                     qd=qd if self.use_velocity else None)[0]
            else:
                result = self.planner.solve(q, self.material, self.normal, qd if self.use_velocity else None)
            self.solves += 1
            v = float(result.v_max)
            ok = result.status is PlanStatus.OPTIMAL and v > 0.0
            self._last = SpeedLimitAnswer(max(v, 0.0), ok, "ok" if ok else str(getattr(result, "reason", "infeasible")))
        self._calls += 1
        return self._last
