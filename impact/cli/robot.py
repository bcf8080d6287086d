"""`impact robot learn` and `impact robot impact`: the two procedures on a Franka Research 3 (pylibfranka)."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from impact.cli.common import FTEEOption, files_only, parse_vector, print_json, result_line
from impact.errors import InputError

app = typer.Typer(help=(
    "Drive a Franka Research 3 through pylibfranka (extra: pip install 'impact\\[robot]'): the learning procedure "
    "that records a penetration log, and the paper's Fig. 4 impact at the table's speed. Nothing moves without "
    "--yes-move; --dry-run only reads the state and checks. Torque control with a Cartesian impedance law, hard "
    "software limits every cycle, the robot stopped and the log written on any abnormal end. See docs/robot.md."),
    no_args_is_help=True)

HostOption = Annotated[str, typer.Option("--host", help="Robot address (FCI), e.g. 172.16.0.2 or 127.0.0.1.")]
YesOption = Annotated[bool, typer.Option("--yes-move", help="Confirm that the robot may move (required unless --dry-run).")]
DryOption = Annotated[bool, typer.Option("--dry-run", help="Only read the state and check start pose, limits and coverage; nothing moves.")]
ScaleOption = Annotated[float, typer.Option("--speed-scale", help="Factor on every speed, in (0, 1].", min=0.01, max=1.0)]
OutOption = Annotated[Path | None, typer.Option("-o", "--output", help="rosbag2/MCAP log folder to write.")]
MaxForceOption = Annotated[float, typer.Option("--max-force", help="Software limit on the contact force, N.", min=1.0)]
MaxDurationOption = Annotated[float, typer.Option("--max-duration", help="Software limit on the run time, s.", min=1.0)]
LogForceOption = Annotated[bool, typer.Option("--force", help="Overwrite the log.")]
JsonSummaryOption = Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")]


def _box(surface: np.ndarray, text: str | None) -> tuple[tuple[float, ...], tuple[float, ...]]:
    if text is None:
        lo = surface + np.array([-0.3, -0.3, -0.05])
        hi = surface + np.array([0.3, 0.3, 0.6])
        return tuple(lo), tuple(hi)
    v = parse_vector(text, 6, "--box")
    return tuple(v[:3]), tuple(v[3:])


def _check_start(robot, sample) -> None:
    """The measured configuration inside the joint limits and the robot at rest (nothing moves otherwise)."""
    robot.check_configuration(sample.q)
    if np.any(np.abs(sample.dq) > 0.02):
        raise InputError(f"the robot is moving (|dq| up to {np.abs(sample.dq).max():.3f} rad/s); start from rest")


def _confirm(dry_run: bool, yes_move: bool) -> None:
    if not dry_run and not yes_move:
        raise InputError("the robot would move: give --yes-move to confirm (or --dry-run to only check)")


@app.command("learn")
def learn(
    host: HostOption,
    surface: Annotated[str, typer.Option("--surface", help="X,Y,Z m: a point of the material's undeformed surface (base frame).")],
    output: OutOption = None,
    normal: Annotated[str, typer.Option("--normal", help="Contact normal into the material.")] = "0,0,-1",
    speeds: Annotated[str, typer.Option("--speeds", help="Impact speeds, m/s (paper: 0.15-0.35).")] = "0.15,0.25,0.35",
    above: Annotated[float, typer.Option("--above", help="Start height above the surface, m.", min=0.01)] = 0.05,
    max_penetration: Annotated[float, typer.Option("--max-penetration", help="Software limit on the penetration, m.", min=0.001)] = 0.03,
    max_force: MaxForceOption = 60.0,
    max_duration: MaxDurationOption = 60.0,
    box: Annotated[str | None, typer.Option("--box", help="Workspace box xmin,ymin,zmin,xmax,ymax,zmax, m (default: 0.3 m around the surface point, 0.6 m above).")] = None,
    speed_scale: ScaleOption = 1.0,
    yes_move: YesOption = False,
    dry_run: DryOption = False,
    force: LogForceOption = False,
    f_t_ee: FTEEOption = None,
    json_out: JsonSummaryOption = False,
) -> None:
    """The learning procedure (paper Sec. VI): above the object, a slow sinusoidal penetration, impacts."""
    from impact.atomic import check_outputs
    from impact.franka.connection import RobotLink
    from impact.franka.control import CartesianImpedance
    from impact.franka.loop import run
    from impact.franka.procedures import LearnConfig, LearnTask
    from impact.franka.recorder import Recorder
    from impact.franka.safety import SafetyLimits, SafetyMonitor
    from impact.robot.presets import parse_f_t_ee, resolve_robot

    _confirm(dry_run, yes_move)
    if output is None and not dry_run:
        raise InputError("give -o LOG (the rosbag2 folder the run writes)")
    check_outputs(files_only({"-o": output}), force, folders=["-o"])  # a folder: replaced only if it is a log impact wrote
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
    link = RobotLink(host)
    s = link.read()
    _check_start(robot, s)
    controller = CartesianImpedance(robot)
    start = controller.tool_state(s.q, s.dq)
    if np.any(start.position < lo) or np.any(start.position > hi):
        raise InputError(f"the tool at {np.round(start.position, 4).tolist()} m is outside the workspace box {lo} .. {hi}")
    cfg = LearnConfig(surface=tuple(p_s), normal=tuple(n), above=above, impact_speeds=v_imp, speed_scale=speed_scale)
    if dry_run:
        result_line(f"dry run: robot at q = {np.round(s.q, 4).tolist()} rad, tool at {np.round(start.position, 4).tolist()} m; "
            f"start pose and limits ok; nothing moved")
        return
    task = LearnTask(cfg, start)
    rec = Recorder(robot.joint_names)
    outcome = run(link, controller, task, SafetyMonitor(limits, p_s, n), rec)
    meta = {"procedure": "learn", "host": host, "completed": outcome.completed, "reason": outcome.reason,
            "surface": list(p_s), "normal": list(n), "impact_speeds": list(v_imp), "contacts": task.contacts}
    path = rec.write(output, meta, force)
    summary = {"completed": outcome.completed, "reason": outcome.reason, "duration_s": outcome.duration,
               "cycles": outcome.cycles, "samples": len(rec), "log": str(path), "largest": outcome.largest,
               "impacts": task.contacts}
    _report(summary, json_out)
    if not outcome.completed:
        raise InputError(f"the run stopped before its end: {outcome.reason}; the robot is stopped, the log {path} holds "
                         f"{len(rec)} cycles")


@app.command("impact")
def impact(
    host: HostOption,
    table: Annotated[Path, typer.Option("--table", help="Table file (built for --robot fr3 and this tool).")],
    contact: Annotated[str, typer.Option("--contact", help="X,Y,Z m: the point of the surface the tool is to touch.")],
    output: OutOption = None,
    label: Annotated[str | None, typer.Option("--label", help="Material label (discrete table).")] = None,
    stiffness: Annotated[float | None, typer.Option("--stiffness", help="k, N/m (continuous table).")] = None,
    damping: Annotated[float | None, typer.Option("--damping", help="d, N s/m (continuous table).")] = None,
    max_penetration: Annotated[float | None, typer.Option("--max-penetration", help="z_max, m (continuous table; default the table's).")] = None,
    f_des: Annotated[float, typer.Option("--f-des", help="Force to regulate after the contact, N.", min=0.5)] = 10.0,
    max_force: MaxForceOption = 80.0,
    max_duration: MaxDurationOption = 20.0,
    box: Annotated[str | None, typer.Option("--box", help="Workspace box xmin,ymin,zmin,xmax,ymax,zmax, m.")] = None,
    speed_scale: ScaleOption = 1.0,
    yes_move: YesOption = False,
    dry_run: DryOption = False,
    force: LogForceOption = False,
    f_t_ee: FTEEOption = None,
    json_out: JsonSummaryOption = False,
) -> None:
    """The Fig. 4 experiment: approach along n at the table's speed, touch, regulate the force, retreat."""
    from impact.atomic import check_outputs
    from impact.franka.connection import RobotLink
    from impact.franka.control import CartesianImpedance, braking_direction
    from impact.franka.loop import run
    from impact.franka.procedures import ImpactConfig, ImpactTask
    from impact.franka.recorder import Recorder
    from impact.franka.safety import SafetyLimits, SafetyMonitor
    from impact.franka.tables import RobotTable
    from impact.robot.presets import parse_f_t_ee, resolve_robot
    from impact.sim.limits_monitor import LimitsMonitor

    _confirm(dry_run, yes_move)
    if output is None and not dry_run:
        raise InputError("give -o LOG (the rosbag2 folder the run writes)")
    check_outputs(files_only({"-o": output}), force, inputs=[table], folders=["-o"])  # never the table; a folder only if ours
    T = parse_f_t_ee(f_t_ee)
    robot = resolve_robot("fr3", f_t_ee=T)
    rt = RobotTable.open(table, robot, label, stiffness, damping, max_penetration)
    p_c = parse_vector(contact, 3, "--contact")
    n = rt.normal
    link = RobotLink(host)
    s = link.read()
    _check_start(robot, s)
    controller = CartesianImpedance(robot)
    start = controller.tool_state(s.q, s.dq)
    rt.check_start(start.position, s.q, p_c)
    lo, hi = _box(p_c, box)
    z_max = rt.z_max
    v_top = rt.path_speed_max(start.position, p_c)
    limits = SafetyLimits(lo, hi, max_speed=v_top * speed_scale * 1.2 + 0.1, max_force=max_force,
                          max_penetration=z_max, max_duration=max_duration)
    if dry_run:
        result_line(f"dry run: tool at {np.round(start.position, 4).tolist()} m, {np.linalg.norm(start.position - p_c):.3f} m "
            f"above the contact; posture and the table's coverage of the path ok (largest safe speed on it "
            f"{v_top:.3f} m/s); nothing moved")
        return
    cfg = ImpactConfig(normal=tuple(n), contact=tuple(p_c), force=f_des, speed_scale=speed_scale)
    braking = braking_direction(robot, rt.start_configuration(robot, p_c), n, fraction=0.95)
    task = ImpactTask(cfg, start, rt.lookup, rt.posture, braking)
    rec = Recorder(robot.joint_names)
    mon = LimitsMonitor(robot.limits, dt=1e-3, max_penetration=z_max)

    def on_cycle(sample, tool, tau, ctrl):
        z = float(n @ (tool.position - p_c)) if task.contact_position is None else float(
            n @ (tool.position - task.contact_position))
        mon.update(sample.q, sample.dq, ctrl.commanded_acceleration, tau, z=z)

    outcome = run(link, controller, task, SafetyMonitor(limits, p_c, n), rec, on_cycle=on_cycle)
    rep = mon.report()
    summary = {
        "completed": outcome.completed and task.stop_reason is None, "reason": task.stop_reason or outcome.reason,
        "contact_time_s": task.contact_time, "pre_impact_speed": task.pre_impact_speed,
        "table_speed_at_contact": task.table_speed_at_contact,
        "ratio_to_table": (task.pre_impact_speed / task.table_speed_at_contact
                           if task.pre_impact_speed and task.table_speed_at_contact else None),
        "limits": rep.to_dict(), "duration_s": outcome.duration, "samples": len(rec),
    }
    meta = {"procedure": "impact", "host": host, "table": str(table), **{k: summary[k] for k in (
        "completed", "reason", "contact_time_s", "pre_impact_speed", "table_speed_at_contact")}}
    path = rec.write(output, meta, force)
    summary["log"] = str(path)
    _report(summary, json_out)
    if not summary["completed"]:
        raise InputError(f"the run stopped before its end: {summary['reason']}; the robot is stopped, the log {path} "
                         f"holds {len(rec)} cycles")


@app.command("move")
def move(
    host: HostOption,
    table: Annotated[Path | None, typer.Option("--table", help="Move to this table's posture at --position.")] = None,
    position: Annotated[str | None, typer.Option("--position", help="X,Y,Z m: tool position (with --table).")] = None,
    q: Annotated[str | None, typer.Option("--q", help="Q1,...,Q7 rad: joint angles to move to (instead of --table).")] = None,
    speed: Annotated[float, typer.Option("--speed", help="Peak joint speed of the move, rad/s.", min=0.01, max=1.0)] = 0.4,
    speed_scale: ScaleOption = 1.0,
    yes_move: YesOption = False,
    dry_run: DryOption = False,
    f_t_ee: FTEEOption = None,
    json_out: JsonSummaryOption = False,
) -> None:
    """A joint-space move (minimum jerk, torque control), e.g. to a table's posture above the contact."""
    from impact.franka.connection import RobotLink
    from impact.franka.control import CartesianImpedance
    from impact.franka.loop import run
    from impact.franka.procedures import MoveTask
    from impact.franka.recorder import Recorder
    from impact.franka.safety import SafetyLimits, SafetyMonitor
    from impact.franka.tables import RobotTable
    from impact.robot.presets import parse_f_t_ee, resolve_robot

    _confirm(dry_run, yes_move)
    robot = resolve_robot("fr3", f_t_ee=parse_f_t_ee(f_t_ee))
    if (table is None) == (q is None):
        raise InputError("give either --table with --position, or --q")
    if table is not None:
        if position is None:
            raise InputError("--table needs --position X,Y,Z (the tool position to move to)")
        rt = RobotTable.open(table, robot, None, 1.0, 1.0, 1.0)
        goal = rt.start_configuration(robot, parse_vector(position, 3, "--position"))
    else:
        goal = parse_vector(q, robot.nq, "--q")  # type: ignore[arg-type]
    goal = robot.check_configuration(goal)
    link = RobotLink(host)
    s = link.read()
    _check_start(robot, s)
    controller = CartesianImpedance(robot)
    start = controller.tool_state(s.q, s.dq)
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


def _report(summary: dict, json_out: bool) -> None:
    if json_out:
        print_json(summary)
    else:
        for k, v in summary.items():
            result_line(f"{k}: {json.dumps(v, default=str) if isinstance(v, (dict, list)) else v}")  # the result: stdout
