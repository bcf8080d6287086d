"""Safety campaign: many closed-loop impacts at the table's speed, and the largest ratio to every limit.

Each run draws

- a contact point uniformly inside the table's position box (shrunk by
  ``edge`` on every side) and a start height in ``height_range``; the start
  pose is the controller's own path back up from the IK contact pose
  (:func:`~impact.sim.experiment.approach_path`); draws whose start leaves the
  joint limits, or whose approach corridor the table does not cover, are
  redrawn (and counted);
- the true material: inside the planned material's 95 % intervals
  (``materials="interval"``, uniform in the box of stiffness and damping), the
  planned one itself (``"nominal"``), or the planned stiffness scaled by
  ``1 +- shift`` (``"shifted"``, alternating stiffer and softer);
- a desired force from ``forces``.

The controller always plans with (looks up) the *planned* material, through the
posture-checked lookup with the measured joint angles; where the table refuses
the posture (most of the approach: the arm meets the node posture only near the
contact), the planner at the measured posture answers, and it keeps answering
once it has (:func:`~impact.sim.speed_limits.table_speed_limit`); each run reports
the share of refused postures (``posture_fallback_fraction``). In MPC mode
(``mode = SpeedMode.MPC``, :func:`campaign_speed_limit`) the same drawn cases
run with the nominal planner at the measured posture every cycle as the limit
(the Fig. 4 MPC run's, with the table's planner settings); the table then only
decides the draws. Every run
is simulated at 1 kHz with noisy sensors and watched by the limits monitor;
the report holds the largest ratio to each limit over all runs and the number
of runs with any violation. Runs are spread over a process pool.
"""
from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field, replace
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np

from impact.errors import ImpactError, InputError
from impact.material import Material
from impact.plan import Planner
from impact.pools import ending
from impact.robot.model import RobotModel
from impact.robot.vectors import unit
from impact.sim.closed_loop import ControllerConfig, ImpactController
from impact.sim.contact import KelvinVoigtBlock
from impact.sim.experiment import (ImpactRun, NodePosture, approach_path, corridor_problem, planned_approach,
                                   posture_gap, run_impact, self_motion)
from impact.sim.limits_monitor import LimitReport, combine
from impact.sim.sensors import SensorConfig
from impact.sim.planned import table_plan_options
from impact.sim.speed_limits import PlannerSpeedLimit, SpeedLimit, TableSpeedLimit, table_speed_limit
from impact.tables import Table
from impact.tables.robot_match import check_table_robot

MATERIAL_MODES = ("interval", "nominal", "shifted")


class SpeedMode(Enum):
    """Where each run's safe speed comes from."""

    TABLE = "table"  # table_speed_limit: the posture-checked table, the planner where it refuses the posture
    MPC = "mpc"  # the planner at the measured posture every cycle (the Fig. 4 MPC run's limit)

    @classmethod
    def named(cls, name: str) -> SpeedMode:
        try:
            return cls(name)
        except ValueError:
            raise InputError(f"mode {name!r}: choose one of {', '.join(m.value for m in cls)}") from None


@dataclass(frozen=True)
class CampaignConfig:
    """What to draw and how to simulate (SI units)."""

    runs: int = 200
    seed: int = 0
    forces: tuple[float, ...] = (20.0, 40.0, 60.0)  # desired final forces, N
    height_range: tuple[float, float] = (0.15, 0.46)  # start height above the contact, m
    materials: str = "interval"  # see MATERIAL_MODES
    shift: float = 0.2  # relative stiffness change for "shifted"
    edge: float = 0.02  # keep contact points this far inside the table's box, m
    normal: tuple[float, float, float] = (0.0, 0.0, -1.0)
    duration: float = 6.0  # longest simulated run, s
    settle_after_contact: float = 0.5  # simulate this long after contact detection, s
    sensor_noise: bool = True
    strict_acceleration: bool = False
    max_draws_per_run: int = 200  # draws in a row before giving up (about 1 in 4 is accepted in a narrow box)
    mode: SpeedMode = SpeedMode.TABLE  # the runs' speed limit (the draws are the same in both modes)

    def __post_init__(self) -> None:
        if self.runs < 1:
            raise InputError(f"a campaign needs at least one run, got {self.runs}")
        if self.materials not in MATERIAL_MODES:
            raise InputError(f"materials = {self.materials!r}: choose one of {', '.join(MATERIAL_MODES)}")
        lo, hi = self.height_range
        if not 0 < lo <= hi:
            raise InputError(f"height range {self.height_range} m must satisfy 0 < low <= high")
        if not self.forces or any(f < 0 for f in self.forces):
            raise InputError(f"forces {self.forces} N must be one or more non-negative numbers")
        if not 0 <= self.shift < 1:
            raise InputError(f"shift {self.shift} must be in [0, 1)")


@dataclass(frozen=True)
class Case:
    """One run's draw."""

    index: int
    contact_position: tuple[float, float, float]  # m
    height: float  # m
    stiffness: float  # true k, N/m
    damping: float  # true d, N s/m
    f_des: float  # N
    seed: int


@dataclass
class RunOutcome:
    case: Case
    report: LimitReport | None
    contact_time: float | None = None
    pre_impact_velocity: float | None = None
    v_limit_at_contact: float | None = None
    max_penetration: float | None = None
    error: str | None = None
    posture_gap_rad: float | None = None  # |q - q_node| at the touch (the table's node configuration there)
    self_motion_rad_s: float | None = None  # |N qd| at the touch (the table assumes 0)
    # share of the approach's lookups whose posture the table refused (answered by the planner fallback)
    posture_fallback_fraction: float | None = None

    @property
    def violated(self) -> bool:
        return self.error is not None or (self.report is not None and self.report.violated) or \
            self.contact_time is None

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"case": asdict(self.case), "contact_time_s": self.contact_time,
               "pre_impact_velocity_m_s": self.pre_impact_velocity, "v_limit_at_contact_m_s": self.v_limit_at_contact,
               "max_penetration_m": self.max_penetration, "violated": self.violated, "error": self.error,
               "posture_gap_rad": self.posture_gap_rad, "self_motion_rad_s": self.self_motion_rad_s,
               "posture_fallback_fraction": self.posture_fallback_fraction}
        if self.report is not None:
            out["largest"] = self.report.largest()
            out["violations"] = self.report.violations
        return out


@dataclass
class CampaignReport:
    config: CampaignConfig
    planned: Material
    outcomes: list[RunOutcome]
    redraws: int = 0
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def runs(self) -> int:
        return len(self.outcomes)

    @property
    def violations(self) -> int:
        """Runs with any violation (a run without contact or that failed counts too)."""
        return sum(o.violated for o in self.outcomes)

    def combined(self) -> LimitReport | None:
        reports = [o.report for o in self.outcomes if o.report is not None]
        return combine(reports) if reports else None

    def largest(self) -> dict[str, float]:
        c = self.combined()
        return c.largest() if c is not None else {}

    def to_dict(self) -> dict[str, Any]:
        largest = self.largest()
        c = self.combined()
        physical = [o for o in self.outcomes if o.report is not None and o.report.qdd_physical is not None
                    and float(np.max(o.report.qdd_physical)) > 1.0 + o.report.tolerance]
        contacts = [o for o in self.outcomes if o.contact_time is not None]
        return {
            "runs": self.runs,
            "violations": self.violations,
            "largest": largest,
            **{k: v for k, v in largest.items()},
            "per_joint": None if c is None else {"qd": c.qd.tolist(), "qdd": c.qdd.tolist(), "tau": c.tau.tolist(),
                                                  "tau_rate": c.tau_rate.tolist(),
                                                  "qdd_physical": None if c.qdd_physical is None
                                                  else c.qdd_physical.tolist()},
            "saturation_samples": 0 if c is None else int(np.sum(c.saturation_count)),
            "runs_without_contact": sum(o.contact_time is None for o in self.outcomes),
            "runs_failed": sum(o.error is not None for o in self.outcomes),
            "runs_physical_acceleration_above_limit": len(physical),
            "pre_impact_over_limit_max": max((o.pre_impact_velocity / o.v_limit_at_contact - 1.0 for o in contacts
                                              if o.v_limit_at_contact and o.pre_impact_velocity is not None),
                                             default=None),
            "posture_gap_max_rad": max((o.posture_gap_rad for o in contacts if o.posture_gap_rad is not None),
                                       default=None),
            "self_motion_max_rad_s": max((o.self_motion_rad_s for o in contacts if o.self_motion_rad_s is not None),
                                         default=None),
            "posture_fallback_fraction_mean": (float(np.mean(fractions)) if (fractions := [
                o.posture_fallback_fraction for o in self.outcomes if o.posture_fallback_fraction is not None])
                else None),
            "materials": self.config.materials,
            "shift": self.config.shift if self.config.materials == "shifted" else 0.0,
            "planned_material": {"name": self.planned.name, "stiffness": self.planned.stiffness,
                                 "damping": self.planned.damping, "max_penetration": self.planned.max_penetration,
                                 "stiffness_ci95": self.planned.stiffness_ci95,
                                 "damping_ci95": self.planned.damping_ci95},
            "forces_n": list(self.config.forces),
            "redraws": self.redraws,
            "strict_acceleration": self.config.strict_acceleration,
            "violating_runs": [o.to_dict() for o in self.outcomes if o.violated][:20],
            "mode": self.config.mode.value,  # the runs' speed limit: "table" or "mpc"
            **self.extra,
        }


# -- drawing the cases ---------------------------------------------------------
def _position_box(table: Table) -> list[tuple[float, float]]:
    box = []
    for name in ("x", "y", "z"):
        try:
            axis = table.axes[table.axis_index(name)]
        except ImpactError:
            raise InputError(f"the table has no {name} axis; the campaign draws tool positions in a position table"
                             ) from None
        box.append((axis.min, axis.max))
    return box


def _true_material(planned: Material, cfg: CampaignConfig, rng: np.random.Generator, index: int) -> tuple[float, float]:
    if cfg.materials == "nominal":
        return planned.stiffness, planned.damping
    if cfg.materials == "shifted":
        sign = 1.0 if index % 2 == 0 else -1.0
        return planned.stiffness * (1.0 + sign * cfg.shift), planned.damping
    if planned.stiffness_ci95 is None and planned.damping_ci95 is None:
        raise InputError(f"material {planned.name!r} has no 95 % intervals; use --materials nominal or a material "
                         "file written by `impact identify`")
    k_lo, k_hi = planned.stiffness_ci95 or (planned.stiffness, planned.stiffness)
    d_lo, d_hi = planned.damping_ci95 or (planned.damping, planned.damping)
    return float(rng.uniform(k_lo, k_hi)), float(rng.uniform(max(d_lo, 0.0), d_hi))


def draw_cases(robot: RobotModel, table: Table, planned: Material, cfg: CampaignConfig, label: str | None = None
               ) -> tuple[list[Case], int]:
    """``runs`` cases whose start pose is valid and whose approach the table covers; and the redraw count."""
    posture = NodePosture.of_table(table)
    rng = np.random.default_rng(cfg.seed)
    box = _position_box(table)
    normal = np.asarray(cfg.normal, dtype=float)
    limit = table_speed_limit(table, robot, planned, normal, label)
    cases: list[Case] = []
    redraws = 0
    while len(cases) < cfg.runs:
        for _ in range(cfg.max_draws_per_run):
            p = np.array([rng.uniform(lo + cfg.edge, hi - cfg.edge) for lo, hi in box])
            height = float(rng.uniform(*cfg.height_range))
            try:
                path = approach_path(robot, p, normal, height, posture=posture)
                robot.check_configuration(path[-1])
            except ImpactError:
                redraws += 1
                continue
            limit.reset()  # each draw's corridor on its own
            if corridor_problem(robot, limit, path, every=20) is not None:
                redraws += 1
                continue
            k, d = _true_material(planned, cfg, rng, len(cases))
            f_des = float(cfg.forces[len(cases) % len(cfg.forces)])
            cases.append(Case(len(cases), (float(p[0]), float(p[1]), float(p[2])), height, k, d, f_des,
                              int(rng.integers(0, 2**31 - 1))))
            break
        else:
            raise InputError(f"{cfg.max_draws_per_run} draws in a row gave no valid start pose whose approach the "
                             f"table covers; build the table over a taller box or lower --height")
    return cases, redraws


# -- running them --------------------------------------------------------------
_WORKER: dict[str, Any] = {}  # the pool worker's robot, table and settings (one per worker process)


def _init_worker(table_path: str, robot_args: dict[str, Any], planned: Material, label: str | None,
                 cfg: CampaignConfig) -> None:
    _WORKER.clear()
    _WORKER.update(robot=RobotModel(**robot_args), table=Table.open(table_path), planned=planned, label=label,
                   cfg=cfg)


def _run_case(case: Case) -> RunOutcome:
    w = _WORKER
    return simulate_case(w["robot"], w["table"], w["planned"], case, w["cfg"], w["label"])


def campaign_speed_limit(table: Table, robot: RobotModel, planned: Material, normal: np.ndarray, mode: SpeedMode,
                         label: str | None = None) -> SpeedLimit:
    """A run's speed limit: the closed loop's table rule, or in MPC mode the limit of the Fig. 4 MPC run
    (:mod:`impact.sim.impact_experiment`: the nominal planner, not the robust one, solved at the measured
    posture every cycle, eq. 15) with the planner settings the table was built with."""
    if mode is SpeedMode.MPC:
        return PlannerSpeedLimit(Planner(robot, table_plan_options(table)), planned, unit(normal))
    return table_speed_limit(table, robot, planned, normal, label)


def run_case(robot: RobotModel, table: Table, planned: Material, case: Case, cfg: CampaignConfig,
             label: str | None = None) -> tuple[ImpactRun, SpeedLimit]:
    """Simulate one drawn case with ``cfg.mode``'s speed limit: the run and the limit it used."""
    normal = np.asarray(cfg.normal, dtype=float)
    posture = NodePosture.of_table(table)
    q_start, _, path = planned_approach(robot, np.asarray(case.contact_position), normal, case.height, posture)
    limit = campaign_speed_limit(table, robot, planned, normal, cfg.mode, label)
    controller = ImpactController(robot, normal, limit, planned, ControllerConfig(f_des=case.f_des),
                                  posture_path=path)
    block = KelvinVoigtBlock(case.stiffness, case.damping, surface=np.asarray(case.contact_position), normal=normal)
    sensing = SensorConfig.for_run(cfg.sensor_noise, case.seed)
    run = run_impact(robot, q_start, block, controller, planned.max_penetration, duration=cfg.duration,
                     settle_after_contact=cfg.settle_after_contact, sensing=sensing,
                     strict_acceleration=cfg.strict_acceleration)
    return run, limit


def simulate_case(robot: RobotModel, table: Table, planned: Material, case: Case, cfg: CampaignConfig,
                  label: str | None = None) -> RunOutcome:
    """Simulate one drawn case with ``cfg.mode``'s speed limit (:func:`run_case`) and sum it up."""
    normal = np.asarray(cfg.normal, dtype=float)
    try:
        run, limit = run_case(robot, table, planned, case, cfg, label)
    except ImpactError as exc:
        return RunOutcome(case, None, error=str(exc))
    gap = motion = None
    i = run.touch_index
    if i is not None:
        gap = posture_gap(robot, run.q[i], normal, NodePosture.of_table(table)).get("joint_distance_rad")
        motion = self_motion(robot, run.q[i], run.qd[i], normal)
    fallback = limit.fallbacks / max(1, limit.lookups) if isinstance(limit, TableSpeedLimit) else None
    return RunOutcome(case, run.limits, run.contact_time, run.pre_impact_velocity, run.v_limit_at_contact,
                      float(np.max(run.z, initial=0.0)), posture_gap_rad=gap, self_motion_rad_s=motion,
                      posture_fallback_fraction=fallback)


def run_campaign(robot_args: dict[str, Any], table_path: Path | str, planned: Material, cfg: CampaignConfig,
                 label: str | None = None, workers: int | None = None,
                 progress: Callable[[int, int], None] | None = None) -> CampaignReport:
    """Draw and simulate ``cfg.runs`` cases; ``robot_args`` are RobotModel's keyword arguments."""
    robot = RobotModel(**robot_args)
    table = Table.open(table_path)
    check_table_robot(table, robot, str(table_path))
    cases, redraws = draw_cases(robot, table, planned, cfg, label)
    workers = max(1, min(workers or os.cpu_count() or 1, len(cases)))
    outcomes: list[RunOutcome] = []
    if workers == 1:
        for i, case in enumerate(cases):
            outcomes.append(simulate_case(robot, table, planned, case, cfg, label))
            if progress:
                progress(i + 1, len(cases))
    else:
        # ending: SIGTERM, Ctrl-C or an error ends the workers at once (none left computing)
        with ending(ProcessPoolExecutor(workers, initializer=_init_worker,
                                        initargs=(str(table_path), robot_args, planned, label, cfg))) as pool:
            for i, outcome in enumerate(pool.map(_run_case, cases, chunksize=1)):
                outcomes.append(outcome)
                if progress:
                    progress(i + 1, len(cases))
    return CampaignReport(cfg, planned, outcomes, redraws)


def shifted(cfg: CampaignConfig) -> CampaignConfig:
    """The same campaign with the true stiffness ``shift`` stiffer/softer than planned."""
    return replace(cfg, materials="shifted")
