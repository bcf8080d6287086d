"""What a plan solve returns: :class:`PlanStatus`, :class:`Trajectory` and :class:`PlanResult`.

These cross module boundaries (CLI, tables, closed loop), so they are frozen and
built by keyword. ``PlanStatus`` is a string enum: its value (``"optimal"``,
``"infeasible"``) is what ``--json`` and the tables show.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import numpy as np

from impact.material import Material
from impact.plan.between_samples import BetweenSamples
from impact.plan.binding import Binding
from impact.plan.polygon import Polygon


class PlanStatus(str, Enum):
    """Outcome of a solve. An infeasible problem is an answer (``v_max = 0``), not an error."""

    OPTIMAL = "optimal"  # v_max is the LP optimum of eq. 15
    INFEASIBLE = "infeasible"  # no plan keeps the limits: v_max = 0, ``reason`` says why

    def __str__(self) -> str:  # the plain spelling in messages and f-strings
        return self.value


@dataclass(frozen=True)
class Trajectory:
    """The planned penetration: states at ``t_i`` (``i = 1..h+1``), inputs/forces for ``i = 1..h``.

    The MPC's plan along the contact normal from the contact instant (eq. 15), not a record of motion:
    :class:`impact.sim.sensors.TrueTrajectory` is the simulator's ground truth of a whole run (joints,
    torques, 3-D force), a different thing that only shares the names ``z``, ``zd`` and ``f``.
    """

    t: np.ndarray  # (h+1,) s, 0 at contact
    z: np.ndarray  # (h+1,) m
    zd: np.ndarray  # (h+1,) m/s
    zdd: np.ndarray  # (h,) m/s^2, discrete (C s_i + D u_i)
    f: np.ndarray  # (h,) N
    u: np.ndarray  # (h,) m/s^2


@dataclass(frozen=True, kw_only=True)
class PlanResult:
    """Outcome of one solve; ``v_max`` is the maximum robot-safe pre-impact velocity (m/s)."""

    v_max: float
    status: PlanStatus
    reason: str
    binding: Binding
    binding_detail: str
    effective_mass: float  # kg
    polygon: Polygon
    trajectory: Trajectory | None
    velocity_bounds: tuple[float, float]  # (zd_min, zd_max), m/s
    n_inequalities: int = 0
    solver: str = ""  # the back end that gave v_max ("daqp (confirmed by highs)" after a refused answer)
    material: Material | None = None
    between: BetweenSamples | None = None
    timings: dict[str, float] = field(default_factory=dict)  # s, per stage
    sensitivities: dict[str, float] = field(default_factory=dict)  # up to 4 limits -> summed LP multiplier

    @property
    def optimal(self) -> bool:
        return self.status is PlanStatus.OPTIMAL

    def to_dict(self) -> dict[str, Any]:
        """Plain-data view (for --json and tables)."""
        tr = self.trajectory
        out: dict[str, Any] = {
            "v_max": self.v_max,
            "status": self.status.value,
            "reason": self.reason,
            "binding": self.binding.name.lower(),
            "binding_code": int(self.binding),
            "binding_detail": self.binding_detail,
            "effective_mass": self.effective_mass,
            "velocity_bounds": list(self.velocity_bounds),
            "polygon": {"vertices": self.polygon.vertices, "P": self.polygon.P, "p": self.polygon.p,
                        "limits": [s.kind.name.lower() + (f" joint {s.joint + 1}" if s.joint >= 0 else "")
                                   for s in self.polygon.sources],
                        "method": self.polygon.method},
            "n_inequalities": self.n_inequalities,
            "solver": self.solver,
            "trajectory": None if tr is None else {"t": tr.t, "z": tr.z, "zd": tr.zd, "zdd": tr.zdd, "f": tr.f,
                                                  "u": tr.u},
        }
        if self.material is not None:
            m = self.material
            out["material"] = {"name": m.name, "stiffness": m.stiffness, "damping": m.damping,
                               "max_penetration": m.max_penetration}
        if self.between is not None:
            out["between_samples"] = {"excess": self.between.excess, "worst": self.between.worst,
                                      "worst_relative": self.between.worst_relative}
        return out
