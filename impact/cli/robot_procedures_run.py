"""`impact robot learn`, `impact robot impact` and `impact robot move` runs on a Franka Research 3.

The options and help are declared in :mod:`impact.cli.robot_procedures`, whose command imports this module when it runs
(and not for --help: see :mod:`impact.cli.lazy`).
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from impact.atomic import check_outputs
from impact.cli.common import files_only, parse_vector, print_json
from impact.cli.streams import result_line
from impact.errors import InputError, UnreachableError
from impact.franka.connection import EndEffector, RobotLink, StateSample
from impact.franka.control import CartesianImpedance, ToolState, braking_direction
from impact.franka.loop import run
from impact.franka.procedures import ImpactConfig, ImpactTask, LearnConfig, LearnTask, MoveTask
from impact.franka.recorder import Recorder
from impact.franka.safety import SafetyLimits, SafetyMonitor, check_impact_speeds
from impact.franka.tables import RobotTable
from impact.robot.model import RobotModel
from impact.robot.presets import parse_f_t_ee, resolve_robot
from impact.sim.limits_monitor import LimitsMonitor
from impact.franka.tool_frame import check_configured_tool, model_f_t_ee

Point = tuple[float, float, float]


def run_learn(
    *, host: str, surface: str, output: Path | None, normal: str, speeds: str, above: float, max_penetration: float,
    max_force: float, max_duration: float, box: str | None, speed_scale: float, yes_move: bool, dry_run: bool,
    force: bool, f_t_ee: str | None, json_out: bool,
) -> None:
    """`impact robot learn` with the values of its options (declared in :mod:`impact.cli.robot_procedures`)."""
    _check_log_output(dry_run, yes_move, output, force, [])
    p_s = parse_vector(surface, 3, "--surface")
    n = parse_vector(normal, 3, "--normal")
    n = n / np.linalg.norm(n)
    v_imp = tuple(parse_vector(speeds, None, "--speeds"))
    if not v_imp or min(v_imp) <= 0 or max(v_imp) > 1.0:
        raise InputError(f"--speeds {speeds}: give impact speeds in (0, 1] m/s")
    lo, hi = _box(p_s, box)
    limits = SafetyLimits(lo, hi, max_speed=max(max(v_imp) * speed_scale * 1.3, 0.15) + 0.1, max_force=max_force,
                          max_penetration=max_penetration, max_duration=max_duration)
    robot = resolve_robot("fr3", f_t_ee=parse_f_t_ee(f_t_ee))
    c = _connect(host, robot)
    link, s, controller, start = c.link, c.state, c.controller, c.tool
    # the penetration limit is checked at the model's tool point: it must be the robot's tool
    check_configured_tool(c.end_effector.F_T_EE, model_f_t_ee(robot), "--f-t-ee gives")
    if np.any(start.position < lo) or np.any(start.position > hi):
        raise InputError(f"the tool at {np.round(start.position, 4).tolist()} m is outside the workspace box {lo} .. {hi}")
    try:  # the nearest posture with the tool along n at the surface; else the arm's own (it holds its orientation)
        at_surface = robot.inverse_kinematics(p_s, n, q_ref=s.q)
    except UnreachableError:
        at_surface = s.q
    check_impact_speeds([v * speed_scale for v in v_imp], braking_direction(robot, at_surface, n, fraction=0.95)[0],
                        max_penetration)
    cfg = LearnConfig(surface=tuple(p_s), normal=tuple(n), above=above, impact_speeds=v_imp, speed_scale=speed_scale)
    if dry_run:
        result_line(f"dry run: robot at q = {np.round(s.q, 4).tolist()} rad, tool at {np.round(start.position, 4).tolist()} m; "
            f"start pose and limits ok; nothing moved")
        return
    assert output is not None  # a run that moves has its log (checked first)
    task = LearnTask(cfg, start)
    rec = Recorder(robot.joint_names)
    outcome = run(link, controller, task, SafetyMonitor(limits, p_s, n), rec)
    meta = {"procedure": "learn", "host": host, "completed": outcome.completed, "reason": outcome.reason,
            "surface": list(p_s), "normal": list(n), "impact_speeds": list(v_imp), "contacts": task.contacts}
    path = rec.write(output, meta, force)
    summary = {"completed": outcome.completed, "reason": outcome.reason, "duration_s": outcome.duration,
               "cycles": outcome.cycles, "samples": len(rec), "log": str(path), "largest": outcome.largest,
               "impacts": task.contacts}
    _finish(summary, json_out, path, len(rec))


def run_impact(
    *, host: str, table: Path, contact: str, output: Path | None, label: str | None, stiffness: float | None,
    damping: float | None, max_penetration: float | None, f_des: float, max_force: float, max_duration: float,
    box: str | None, speed_scale: float, yes_move: bool, dry_run: bool, force: bool, f_t_ee: str | None, json_out: bool,
) -> None:
    """`impact robot impact` with the values of its options (declared in :mod:`impact.cli.robot_procedures`)."""
    _check_log_output(dry_run, yes_move, output, force, [table])  # never the table
    robot = resolve_robot("fr3", f_t_ee=parse_f_t_ee(f_t_ee))
    rt = RobotTable.open(table, robot, label, {"stiffness": stiffness, "damping": damping,
                                                "max_penetration": max_penetration})
    if rt.spec.payload_mass > 0:  # the controller's model carries what the table (and, checked below, the robot) does
        robot = resolve_robot("fr3", f_t_ee=parse_f_t_ee(f_t_ee), payload_mass=rt.spec.payload_mass)
    p_c = parse_vector(contact, 3, "--contact")
    n = rt.normal
    c = _connect(host, robot)
    link, s, controller, start, configured = c.link, c.state, c.controller, c.tool, c.end_effector
    carried = configured.total
    rt.check_tool(configured.F_T_EE)
    rt.check_load(carried)
    rt.check_start(start.position, s.q, p_c)
    lo, hi = _box(p_c, box)
    v_top = rt.path_speed_max(start.position, p_c)
    limits = SafetyLimits(lo, hi, max_speed=v_top * speed_scale * 1.2 + 0.1, max_force=max_force,
                          max_penetration=rt.z_max, max_duration=max_duration)
    if dry_run:
        result_line(f"dry run: tool at {np.round(start.position, 4).tolist()} m, {np.linalg.norm(start.position - p_c):.3f} m "
            f"above the contact; posture and the table's coverage of the path ok (largest safe speed on it "
            f"{v_top:.3f} m/s); tool mass {carried:.3f} kg, the table's {rt.spec.payload_mass:.3f} kg; nothing moved")
        return
    assert output is not None  # a run that moves has its log (checked first)
    cfg = ImpactConfig(normal=tuple(n), contact=tuple(p_c), force=f_des, speed_scale=speed_scale)
    braking = braking_direction(robot, rt.start_configuration(robot, p_c), n, fraction=0.95)
    task = ImpactTask(cfg, start, rt.lookup, rt.posture, braking)
    rec = Recorder(robot.joint_names)
    mon = LimitsMonitor(robot.limits, dt=1e-3, max_penetration=rt.z_max)

    def on_cycle(sample: StateSample, tool: ToolState, tau: np.ndarray, ctrl: Any) -> None:
        surface = p_c if task.contact_position is None else task.contact_position
        mon.update(sample.q, sample.dq, ctrl.commanded_acceleration, tau, z=float(n @ (tool.position - surface)))

    outcome = run(link, controller, task, SafetyMonitor(limits, p_c, n), rec, on_cycle=on_cycle)
    summary = {
        "completed": outcome.completed and task.stop_reason is None, "reason": task.stop_reason or outcome.reason,
        "contact_time_s": task.contact_time, "pre_impact_speed": task.pre_impact_speed,
        "table_speed_at_contact": task.table_speed_at_contact,
        "ratio_to_table": (task.pre_impact_speed / task.table_speed_at_contact
                           if task.pre_impact_speed and task.table_speed_at_contact else None),
        "limits": mon.report().to_dict(), "duration_s": outcome.duration, "samples": len(rec),
    }
    summary["tool_mass_kg"] = carried  # m_ee + m_load, checked against the table's payload_mass
    meta = {"procedure": "impact", "host": host, "table": str(table), "tool_mass_kg": carried, **{k: summary[k] for k in (
        "completed", "reason", "contact_time_s", "pre_impact_speed", "table_speed_at_contact")}}
    path = rec.write(output, meta, force)
    summary["log"] = str(path)
    _finish(summary, json_out, path, len(rec))


def run_move(
    *, host: str, table: Path | None, position: str | None, q: str | None, speed: float, speed_scale: float,
    yes_move: bool, dry_run: bool, f_t_ee: str | None, json_out: bool,
) -> None:
    """`impact robot move` with the values of its options (declared in :mod:`impact.cli.robot_procedures`)."""
    _confirm(dry_run, yes_move)
    robot = resolve_robot("fr3", f_t_ee=parse_f_t_ee(f_t_ee))
    goal = robot.check_configuration(_goal(robot, table, position, q))
    c = _connect(host, robot)
    link, s, controller, start = c.link, c.state, c.controller, c.tool
    end = robot.tool_position(goal)
    if dry_run:
        result_line(f"dry run: from q = {np.round(s.q, 4).tolist()} to {np.round(goal, 4).tolist()} rad (tool "
            f"{np.round(start.position, 4).tolist()} -> {np.round(end, 4).tolist()} m); nothing moved")
        return
    lo = np.minimum(start.position, end) - 0.4
    hi = np.maximum(start.position, end) + 0.4
    limits = SafetyLimits(tuple(lo), tuple(hi), max_speed=1.0, max_force=30.0, max_penetration=1.0, max_duration=30.0)
    task = MoveTask(start, s.q, goal, speed * speed_scale)
    rec = Recorder(robot.joint_names)
    far = start.position - np.array([0.0, 0.0, 10.0])  # no material: a surface far below
    outcome = run(link, controller, task, SafetyMonitor(limits, far, np.array([0.0, 0.0, -1.0])), rec)
    final = link.read()
    summary = {"completed": outcome.completed, "reason": outcome.reason, "duration_s": outcome.duration,
               "q": final.q.tolist(), "error_rad": float(np.abs(final.q - goal).max())}
    _report(summary, json_out)
    if not outcome.completed:
        raise InputError(f"the move stopped before its end: {outcome.reason}; the robot is stopped")


def _box(surface: np.ndarray, text: str | None) -> tuple[Point, Point]:
    """The workspace box (lowest and highest corner, m): --box, or the default around ``surface``."""
    if text is None:
        lo = surface + np.array([-0.3, -0.3, -0.05])
        hi = surface + np.array([0.3, 0.3, 0.6])
        return (lo[0], lo[1], lo[2]), (hi[0], hi[1], hi[2])
    v = parse_vector(text, 6, "--box")
    return (v[0], v[1], v[2]), (v[3], v[4], v[5])


def _confirm(dry_run: bool, yes_move: bool) -> None:
    if not dry_run and not yes_move:
        raise InputError("the robot would move: give --yes-move to confirm (or --dry-run to only check)")


def _check_log_output(dry_run: bool, yes_move: bool, output: Path | None, force: bool, inputs: list[Path]) -> None:
    """Confirmation, and the log folder (-o) checked before the robot moves: replaced only if impact wrote it."""
    _confirm(dry_run, yes_move)
    if output is None and not dry_run:
        raise InputError("give -o LOG (the rosbag2 folder the run writes)")
    check_outputs(files_only({"-o": output}), force, inputs=inputs, folders=["-o"])


@dataclass(frozen=True)
class _Connected:
    """A robot connected and read once before moving: checked inside its joint limits and at rest."""

    link: RobotLink
    state: StateSample
    controller: CartesianImpedance
    tool: ToolState
    end_effector: EndEffector  # what the robot is configured to carry, from the same state


def _connect(host: str, robot: RobotModel) -> _Connected:
    """The link, the measured state (checked: inside the joint limits, at rest), the controller, the tool's state
    and the configured end effector, from one read."""
    link = RobotLink(host)
    s, ee = link.read_with_end_effector()
    robot.check_configuration(s.q)
    if np.any(np.abs(s.dq) > 0.02):
        raise InputError(f"the robot is moving (|dq| up to {np.abs(s.dq).max():.3f} rad/s); start from rest")
    controller = CartesianImpedance(robot)
    return _Connected(link, s, controller, controller.tool_state(s.q, s.dq), ee)


def _goal(robot: RobotModel, table: Path | None, position: str | None, q: str | None) -> np.ndarray:
    """The move's joint angles: the table's posture at --position, or --q."""
    if (table is None) == (q is None):
        raise InputError("give either --table with --position, or --q")
    if table is not None:
        if position is None:
            raise InputError("--table needs --position X,Y,Z (the tool position to move to)")
        rt = RobotTable.for_posture(table, robot)
        goal: np.ndarray = rt.start_configuration(robot, parse_vector(position, 3, "--position"))
        return goal
    assert q is not None  # given: checked above
    return parse_vector(q, robot.nq, "--q")


def _finish(summary: dict[str, Any], json_out: bool, path: Path, cycles: int) -> None:
    """The run's summary; an error (exit 2) when it stopped before its end."""
    _report(summary, json_out)
    if not summary["completed"]:
        raise InputError(f"the run stopped before its end: {summary['reason']}; the robot is stopped, the log {path} "
                         f"holds {cycles} cycles")


def _report(summary: dict[str, Any], json_out: bool) -> None:
    if json_out:
        print_json(summary)
    else:
        for k, v in summary.items():
            result_line(f"{k}: {json.dumps(v, default=str) if isinstance(v, (dict, list)) else v}")  # the result: stdout
