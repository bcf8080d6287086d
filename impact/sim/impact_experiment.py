"""The paper's Fig. 4 experiment as one call: set up, run the impact-aware approach (and the baseline), analyse.

:func:`prepare_impact` places the robot and the block and picks the speed limit
(the table, through the runtime reader, or the planner every ``replan_every``
cycles); :func:`run_prepared` simulates it, compares the touch with the
planner's optimum at the contact pose (and the table's node configuration
there), and runs the guarded baseline from the same start. The outcome is an
:class:`ImpactResult`; its :meth:`~ImpactResult.to_dict` is what
``impact simulate impact --json`` prints. See docs/closed-loop.md.
"""
from __future__ import annotations

from collections.abc import Callable
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass
from typing import Any

import numpy as np

from impact.errors import InputError
from impact.material import Material
from impact.plan import PlanOptions, Planner, PlanResult, plan_robust
from impact.robot.model import RobotModel
from impact.sim.baseline import GuardedSpeed, guarded_speed_from_planner, guarded_speed_from_table
from impact.sim.closed_loop import ControllerConfig, ImpactController, PosturePath
from impact.sim.contact import KelvinVoigtBlock
from impact.sim.experiment import (ImpactRun, NodePosture, corridor_problem, planned_approach, posture_gap, run_impact,
                                   self_motion, table_plan_options)
from impact.sim.pairs import PAIRS
from impact.sim.planned import PlannedMaterial
from impact.sim.sensors import SensorConfig
from impact.sim.speed_limits import PlannerSpeedLimit, SpeedLimit, TableSpeedLimit, table_speed_limit
from impact.tables.robot_match import check_table_robot

Status = Callable[[str], AbstractContextManager[Any]]  # shows "simulating ..." while a run lasts


def _quiet(_: str) -> AbstractContextManager[Any]:
    return nullcontext()


@dataclass(frozen=True)
class ImpactSetup:
    """The experiment's settings (the options of ``impact simulate impact``; SI units)."""

    contact: tuple[float, float, float] = (0.36, 0.0, 0.06)  # point of the undeformed surface, m, base frame
    normal: tuple[float, float, float] = (0.0, 0.0, -1.0)  # contact normal into the material
    height: float = 0.46  # start above the contact along -n, m
    f_des: float = 60.0  # desired final contact force, N
    true_stiffness: float | None = None  # N/m (default: the planned one)
    true_damping: float | None = None  # N s/m (default: the planned one)
    stiffness_scale: float = 1.0  # multiplies the true stiffness
    baseline: bool = True  # also run the guarded baseline
    baseline_speed: float | None = None  # m/s (default: the smallest safe speed over the candidates)
    accel_fraction: float = 0.8
    replan_every: int = 1  # without a table: planner every N cycles
    duration: float = 5.0  # s
    settle: float = 1.2  # s after contact detection
    seed: int = 0  # of the sensor noise
    noise: bool = True  # False: ideal sensors
    strict_acceleration: bool = False


@dataclass(frozen=True)
class PreparedImpact:
    """Everything :func:`run_prepared` needs, built once from the setup."""

    robot: RobotModel
    setup: ImpactSetup
    planned: PlannedMaterial
    planner: Planner
    posture: NodePosture
    block: KelvinVoigtBlock
    q_start: np.ndarray
    q_contact: np.ndarray
    path: PosturePath
    limit: SpeedLimit
    source: str  # where the safe speed comes from (human readable)

    @property
    def normal(self) -> np.ndarray:
        return np.asarray(self.setup.normal, dtype=float)

    @property
    def sensing(self) -> SensorConfig:
        return SensorConfig.for_run(self.setup.noise, self.setup.seed)

    def controller(self, limit: SpeedLimit) -> ImpactController:
        config = ControllerConfig(f_des=self.setup.f_des, accel_fraction=self.setup.accel_fraction)
        return ImpactController(self.robot, self.normal, limit, self.planned.material, config,
                                posture_path=self.path)


@dataclass(frozen=True)
class ContactAnalysis:
    """The touch against the planner at the touch configuration (and the table's node there)."""

    plan: PlanResult  # the planner at the touch configuration
    self_motion_rad_s: float  # |N qd| at the touch (the planner assumes 0)
    robust_optimum_m_s: float | None = None  # robust tables: the robust optimum there
    posture_gap: dict[str, Any] | None = None  # table mode: vs the table's node configuration

    @property
    def optimum_m_s(self) -> float:
        return float(self.plan.v_max)


@dataclass(frozen=True)
class BaselineOutcome:
    guard: GuardedSpeed
    run: ImpactRun


@dataclass(frozen=True)
class ImpactResult:
    """What the experiment found (:meth:`to_dict`: the ``--json`` report)."""

    run: ImpactRun
    speed_source: str
    posture_fallback_fraction: float | None = None  # table mode: cycles the planner answered instead
    at_contact: ContactAnalysis | None = None  # None: the tool never touched
    baseline: BaselineOutcome | None = None

    @property
    def plan_at_contact(self) -> PlanResult | None:
        return None if self.at_contact is None else self.at_contact.plan

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"run": self.run.summary(), "speed_source": self.speed_source}
        if self.posture_fallback_fraction is not None:
            out["posture_fallback_fraction"] = self.posture_fallback_fraction
        out.update(self._contact_dict())
        if self.baseline is not None:
            out.update(self._baseline_dict(self.baseline))
        return out

    def _contact_dict(self) -> dict[str, Any]:
        a, pre = self.at_contact, self.run.pre_impact_velocity
        if a is None:
            return {}
        out: dict[str, Any] = {"planner_optimum_at_contact_m_s": a.optimum_m_s,
                               "planner_binding_at_contact": a.plan.binding_detail}
        if pre is not None and a.optimum_m_s > 0:
            out["pre_impact_over_optimum"] = pre / a.optimum_m_s
        out["self_motion_at_contact_rad_s"] = a.self_motion_rad_s
        if a.robust_optimum_m_s is not None:
            out["robust_optimum_at_contact_m_s"] = a.robust_optimum_m_s
            if pre is not None and a.robust_optimum_m_s > 0:
                out["pre_impact_over_robust_optimum"] = pre / a.robust_optimum_m_s
        if a.posture_gap is not None:
            out["posture_at_contact"] = a.posture_gap
        return out

    def _baseline_dict(self, base: BaselineOutcome) -> dict[str, Any]:
        g = base.guard
        out: dict[str, Any] = {"baseline": {"speed_m_s": g.value, "rule": g.rule, "candidates_m_s": g.candidates,
                                            "run": base.run.summary()}}
        if self.run.contact_time and base.run.contact_time:
            out["contact_time_ratio"] = self.run.contact_time / base.run.contact_time
        ts, tb = self.run.steady_force_time(), base.run.steady_force_time()
        if ts and tb:
            out["steady_force_time_ratio"] = ts / tb
        return out


def _speed_limit(robot: RobotModel, planned: PlannedMaterial, planner: Planner, normal: np.ndarray,
                 path: PosturePath, replan_every: int) -> tuple[SpeedLimit, str]:
    """The table's speed (refused when it does not cover the approach) or the planner's, and its description."""
    table, material = planned.table, planned.material
    if table is None:
        return (PlannerSpeedLimit(planner, material, normal, every=replan_every),
                f"planner every {replan_every} cycle(s), material {material.name}")
    limit = table_speed_limit(table, robot, material, normal, planned.label)
    problem = corridor_problem(robot, limit, path.q, every=10)
    if problem:
        raise InputError(problem)
    limit.reset()  # the run's cycles only, and the table alone again until it refuses a posture
    return limit, f"table {table.source} (material {planned.label})"


def prepare_impact(robot: RobotModel, planned: PlannedMaterial, setup: ImpactSetup) -> PreparedImpact:
    """Place the robot and the block, choose the speed limit (table mode: the table's node placement and
    planner settings, as its nodes were computed)."""
    table, material = planned.table, planned.material
    if table is not None:
        check_table_robot(table, robot, "the table")
    n = np.asarray(setup.normal, dtype=float)
    p_contact = np.asarray(setup.contact, dtype=float)
    posture = NodePosture.of_table(table) if table is not None else NodePosture()
    planner = Planner(robot, table_plan_options(table) if table is not None else PlanOptions(f_des=setup.f_des))
    k_true = (material.stiffness if setup.true_stiffness is None else setup.true_stiffness) * setup.stiffness_scale
    d_true = material.damping if setup.true_damping is None else setup.true_damping
    block = KelvinVoigtBlock(k_true, d_true, surface=p_contact, normal=n)
    q_start, q_contact, path = planned_approach(robot, p_contact, n, setup.height, posture=posture)
    limit, source = _speed_limit(robot, planned, planner, n, path, setup.replan_every)
    return PreparedImpact(robot, setup, planned, planner, posture, block, q_start, q_contact, path, limit, source)


def _simulate(prep: PreparedImpact, limit: SpeedLimit, duration: float) -> ImpactRun:
    s = prep.setup
    return run_impact(prep.robot, prep.q_start, prep.block, prep.controller(limit),
                      prep.planned.material.max_penetration, duration=duration, settle_after_contact=s.settle,
                      sensing=prep.sensing, strict_acceleration=s.strict_acceleration)


def analyse_contact(prep: PreparedImpact, run: ImpactRun) -> ContactAnalysis | None:
    """The planner at the touch configuration; in table mode also the robust optimum and the node posture."""
    if run.touch_index is None:
        return None
    robot, n, table, material = prep.robot, prep.normal, prep.planned.table, prep.planned.material
    q_touch, qd_touch = run.q[run.touch_index], run.qd[run.touch_index]
    plan = prep.planner.solve(q_touch, material, n)
    # the self-motion N qd at the touch: the planner (and every table node) assumes qd0 = N qd = 0
    motion = self_motion(robot, q_touch, qd_touch, n)
    if table is None:
        return ContactAnalysis(plan, motion)
    robust = None
    if table.metadata.get("spec", {}).get("robust"):
        robust = float(plan_robust(prep.planner, q_touch, material, normal=n)[0].v_max)
    # the configuration at the touch against the table's node configuration at that tool position
    return ContactAnalysis(plan, motion, robust, posture_gap(robot, q_touch, n, prep.posture))


def guarded_speed(prep: PreparedImpact) -> GuardedSpeed:
    """The baseline's fixed speed: given, or the smallest safe speed over the candidate materials."""
    s, table, material = prep.setup, prep.planned.table, prep.planned.material
    if s.baseline_speed is not None:
        return GuardedSpeed(s.baseline_speed, "given with --baseline-speed")
    if table is not None:
        return guarded_speed_from_table(table, prep.robot.tool_position(prep.q_contact), material)
    presets = [Material(p.name, p.stiffness, p.damping, p.max_penetration) for p in PAIRS.values()]
    return guarded_speed_from_planner(prep.planner, prep.q_contact, [material, *presets], prep.normal)


def run_prepared(prep: PreparedImpact, status: Status = _quiet) -> ImpactResult:
    """Simulate the impact-aware run, analyse its touch, and run the baseline (when the setup asks)."""
    s = prep.setup
    with status("simulating the impact-aware run (1 kHz)"):
        run = _simulate(prep, prep.limit, s.duration)
    fallback = None
    if isinstance(prep.limit, TableSpeedLimit):  # cycles whose posture the table refused: the planner answered
        fallback = prep.limit.fallbacks / max(1, prep.limit.lookups)
    base = None
    at_contact = analyse_contact(prep, run)
    if s.baseline:
        guard = guarded_speed(prep)
        with status(f"simulating the baseline at {guard.value:.3f} m/s"):
            # long enough to arrive at the slower fixed speed
            base_run = _simulate(prep, guard.speed_limit(), max(s.duration, 3.0 * s.height / guard.value + 2.0))
        base = BaselineOutcome(guard, base_run)
    return ImpactResult(run, prep.source, fallback, at_contact, base)


def run_impact_experiment(robot: RobotModel, planned: PlannedMaterial, setup: ImpactSetup,
                          status: Status = _quiet) -> ImpactResult:
    """:func:`prepare_impact` then :func:`run_prepared`."""
    return run_prepared(prepare_impact(robot, planned, setup), status)
