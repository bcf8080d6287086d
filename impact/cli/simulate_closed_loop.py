"""`impact simulate impact` (the paper's Fig. 4 experiment) and `impact simulate campaign` (safety campaign)."""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import numpy as np
import typer

from impact.cli.bounds import MAX_CAMPAIGN_RUNS, MAX_SIM_DURATION, MAX_WORKERS, at_most
from impact.cli.common import (
    FTEEOption,
    LimitsOption,
    PayloadOption,
    RobotOption,
    ToolFrameOption,
    UrdfOption,
    build_robot,
    err_console,
    files_only,
    out_console,
    parse_vector,
    print_json,
    robot_inputs,
)

if TYPE_CHECKING:
    from impact.sim.impact_experiment import ImpactResult

TABLE_HELP = ("Safe-velocity table (from `impact tables build`): the safe pre-impact speed is looked up in it every "
              "1 ms cycle at the tool position, through the runtime reader. Its position box must cover the whole "
              "approach corridor.")
MATERIAL_HELP = ("Planned material file (from `impact identify`): k (N/m), d (N s/m), z_max (m). Without --table the "
                 "planner solves eq. 15 at the current configuration every --replan-every cycles; with --table it "
                 "names the table's material (its name is the label; default: the table's first material).")
STRICT_HELP = ("Count the arm's physical joint acceleration above its limit as a violation too (default: the "
               "commanded acceleration is checked, as Franka defines its limits; the physical one is reported).")


def _fmt(value: float | None, spec: str = ".3f", unit: str = "") -> str:
    return "n/a" if value is None else f"{value:{spec}}{unit}"


def impact_command(
    table_path: Annotated[Path | None, typer.Option("--table", help=TABLE_HELP, show_default=False)] = None,
    material_path: Annotated[Path | None, typer.Option("--material", help=MATERIAL_HELP, show_default=False)] = None,
    label: Annotated[str | None, typer.Option("--label", help="Material label on the table's material axis.",
                                              show_default=False)] = None,
    contact: Annotated[str, typer.Option("--contact", help="Point of the undeformed surface the tool hits, x,y,z "
                                         "in m, base frame; the contact pose is IK there.")] = "0.36,0,0.06",
    height: Annotated[float, typer.Option("--height", help="Start this far above the contact along -n, m "
                                          "(paper: 0.46).", min=0.0)] = 0.46,
    normal: Annotated[str, typer.Option("--normal", help="Contact normal into the material, base frame.")] = "0,0,-1",
    f_des: Annotated[float, typer.Option("--f-des", help="Desired final contact force f_des, N (capped where the "
                                         "material would need more than 80 % of z_max).", min=0.0)] = 60.0,
    true_stiffness: Annotated[float | None, typer.Option(
        "--true-stiffness", help="Stiffness of the simulated block, N/m (default: the planned one).",
        show_default=False)] = None,
    true_damping: Annotated[float | None, typer.Option(
        "--true-damping", help="Damping of the simulated block, N s/m (default: the planned one).",
        show_default=False)] = None,
    stiffness_scale: Annotated[float, typer.Option(
        "--stiffness-scale", help="Multiply the true stiffness by this (e.g. 1.2: 20 % stiffer than planned).",
        min=0.01)] = 1.0,
    baseline: Annotated[bool, typer.Option("--baseline/--no-baseline", help="Also run the guarded baseline (one "
                                           "fixed speed safe for every candidate material) from the same pose.")
                        ] = True,
    baseline_speed: Annotated[float | None, typer.Option(
        "--baseline-speed", help="The baseline's fixed approach speed, m/s (default: the smallest safe speed over "
        "the table's materials, or over the planned material and the contact-pair presets, at the contact).",
        show_default=False)] = None,
    accel_fraction: Annotated[float, typer.Option(
        "--accel-fraction", help="Approach acceleration as a fraction of the largest one the joint acceleration and "
        "torque limits allow along n (jerk limited by the torque rate).", min=0.01, max=1.0)] = 0.8,
    replan_every: Annotated[int, typer.Option("--replan-every", help="Without --table: solve the planner every N "
                                              "cycles (1 = every 1 ms cycle, as the paper).", min=1)] = 1,
    duration: Annotated[float, typer.Option("--duration", help=f"Longest simulated time, s (at most "
                                            f"{MAX_SIM_DURATION:g}).", min=0.01)] = 5.0,
    settle: Annotated[float, typer.Option("--settle", help="Simulate this long after contact detection, s (at most "
                                          f"{MAX_SIM_DURATION:g}).", min=0.0)] = 1.2,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the sensor noise.")] = 0,
    no_noise: Annotated[bool, typer.Option("--no-noise", help="Ideal sensors.")] = False,
    strict_acceleration: Annotated[bool, typer.Option("--strict-acceleration", help=STRICT_HELP)] = False,
    log: Annotated[Path | None, typer.Option("--log", help="Record the run as a log here (format: --log-format).",
                                             show_default=False)] = None,
    log_format: Annotated[str, typer.Option("--log-format", help="rosbag2-mcap, rosbag2-sqlite3, ros1, mcap, csv or "
                                            "parquet (as the sample logs; docs/log-formats.md).")] = "csv",
    signals: Annotated[Path | None, typer.Option("--signals", help="CSV of the controller's signals per cycle "
                                                 "(speed limit, references, force, penetration, effective mass).",
                                                 show_default=False)] = None,
    plot: Annotated[Path | None, typer.Option("--plot", help="Draw the Fig. 4-like figure here (.png/.pdf/.svg).",
                                              show_default=False)] = None,
    force: Annotated[bool, typer.Option("--force", help="Overwrite existing outputs.")] = False,
    json_out: Annotated[bool, typer.Option("--json", help="Print one JSON object on stdout.")] = False,
    urdf: UrdfOption = None,
    tool_frame: ToolFrameOption = None,
    limits: LimitsOption = None,
    payload_mass: PayloadOption = 0.0,
    robot_name: RobotOption = "panda",
    f_t_ee: FTEEOption = None,
) -> None:
    """The paper's Fig. 4 experiment: approach at the maximum safe speed, impact, regulate the force.

    The tool starts --height m above the contact point. Every 1 ms cycle the safe pre-impact speed is looked up (--table, through the runtime reader) or planned (--material); a task-space velocity task along n tracks it, accelerating within the joint limits, and a null-space task holds qd0 = qdd0 = 0 on the planned path (dq/dz = J+ up from the table node's configuration at --contact), so the arm touches in the state the table's value was computed for. At 2 N measured force an admittance controller drives the force to --f-des N.

    Pinocchio forward dynamics at 1 kHz with a Kelvin-Voigt block (the true material may differ: --true-stiffness, --stiffness-scale); torques are clipped at the limits and counted; every limit ratio is monitored. Prints the contact time (s), the pre-impact velocity (m/s) against the planner's optimum at the contact pose (with --table: the table's planner settings, and its robust optimum), the joint-space distance (rad) to the table node's configuration at the touch, and the guarded baseline's times. See docs/closed-loop.md.
    """
    from impact.atomic import check_outputs
    from impact.errors import InputError
    from impact.logs.writers import FORMATS
    from impact.sim.impact_experiment import ImpactSetup, prepare_impact, run_prepared
    from impact.sim.planned import planned_material

    if log_format not in FORMATS:
        raise InputError(f"unknown --log-format {log_format!r}; choose one of {', '.join(FORMATS)}")
    at_most("--duration", duration, MAX_SIM_DURATION, "s", "simulated time at 1 kHz")
    at_most("--settle", settle, MAX_SIM_DURATION, "s", "simulated time at 1 kHz")
    # every output checked before the simulation; written all together at the end, or none
    outputs = check_outputs(files_only({"--log": log, "--signals": signals, "--plot": plot}), force,
                            inputs=[table_path, material_path, *robot_inputs(urdf, limits)],
                            folders=["--log"] if log_format.startswith("rosbag2") else [])
    if plot is not None:  # PNG, PDF or SVG by the extension: refused now, not after the simulation
        from impact.figure_files import figure_format

        figure_format(plot)
    robot = build_robot(urdf, tool_frame, limits, payload_mass, robot_name, f_t_ee)
    planned = planned_material(table_path, material_path, label)
    setup = ImpactSetup(
        contact=tuple(parse_vector(contact, 3, "--contact")), normal=tuple(parse_vector(normal, 3, "--normal")),
        height=height, f_des=f_des, true_stiffness=true_stiffness, true_damping=true_damping,
        stiffness_scale=stiffness_scale, baseline=baseline, baseline_speed=baseline_speed,
        accel_fraction=accel_fraction, replan_every=replan_every, duration=duration, settle=settle, seed=seed,
        noise=not no_noise, strict_acceleration=strict_acceleration)
    prepared = prepare_impact(robot, planned, setup)
    err_console.print(f"impact experiment: start {height:.3f} m above {np.round(setup.contact, 3).tolist()} m, "
                      f"safe speed from {prepared.source}; true material k = {prepared.block.stiffness:g} N/m, "
                      f"d = {prepared.block.damping:g} N s/m", highlight=False)
    outcome = run_prepared(prepared, status=err_console.status)
    result = outcome.to_dict()
    with outputs.staged() as stage:
        if log is not None:
            from impact.sim.recording import write_run_log

            summary = write_run_log(outcome.run, robot, stage[log], log_format, False, seed)
            result["log"] = {"path": str(log), "format": summary.format, "bytes": summary.bytes}
        if signals is not None:
            from impact.sim.recording import signals_table

            signals_table(outcome.run).to_csv(stage[signals], index=False, float_format="%.9g")
            result["signals"] = str(signals)
        if plot is not None:
            from impact.sim.figures import fig4

            fig4(outcome.run, stage[plot], robot.limits, outcome.baseline.run if outcome.baseline else None,
                 outcome.plan_at_contact, force=False)
            result["figure"] = str(plot)
    if json_out:
        print_json(result)
        return
    _render(outcome, result)


def _render(outcome: "ImpactResult", result: dict[str, Any]) -> None:
    """The experiment's numbers as a few lines of text on stdout (what was written: on stderr)."""
    run, s = outcome.run, result["run"]
    optimum = None if outcome.at_contact is None else outcome.at_contact.optimum_m_s
    out_console.print(
        f"contact detected at {_fmt(run.contact_time, unit=' s')} (tool touched at {_fmt(run.touch_time, unit=' s')}); "
        f"pre-impact velocity {_fmt(run.pre_impact_velocity, '.4f', ' m/s')}, looked-up limit "
        f"{_fmt(run.v_limit_at_contact, '.4f', ' m/s')}, planner optimum at the contact pose "
        f"{_fmt(optimum, '.4f', ' m/s')}"
        + (f" (ratio {result['pre_impact_over_optimum']:.3f})" if "pre_impact_over_optimum" in result else ""),
        highlight=False)
    if "posture_at_contact" in result and "joint_distance_rad" in result["posture_at_contact"]:
        g = result["posture_at_contact"]
        out_console.print(
            f"configuration at the touch vs the table's node configuration there: {g['joint_distance_rad']:.2e} rad "
            f"(largest joint {g['joint_max_rad']:.2e} rad); self-motion |N qd| "
            f"{result['self_motion_at_contact_rad_s']:.2e} rad/s"
            + (f"; robust optimum {result['robust_optimum_at_contact_m_s']:.4f} m/s (ratio "
               f"{result['pre_impact_over_robust_optimum']:.3f})" if "pre_impact_over_robust_optimum" in result
               else ""), highlight=False)
    out_console.print(
        f"penetration peak {s['max_penetration_m'] * 1e3:.1f} mm of {s['allowed_penetration_m'] * 1e3:.1f} mm; "
        f"force {s['final_force_n']:.1f} N (reference {_fmt(s['force_reference_n'], '.1f', ' N')}), steady from "
        f"{_fmt(s['steady_force_time_s'], unit=' s')}; effective mass {s['effective_mass_range_kg'][0]:.2f} .. "
        f"{s['effective_mass_range_kg'][1]:.2f} kg", highlight=False)
    largest = s["limits"]["largest"]
    out_console.print("largest ratio to each limit: " + ", ".join(f"{k} {v:.3f}" for k, v in largest.items())
                      + f"; violations: {', '.join(s['limits']['violations']) or 'none'}", highlight=False)
    if outcome.baseline is not None:
        b, base_run = result["baseline"], outcome.baseline.run
        out_console.print(
            f"baseline at {b['speed_m_s']:.3f} m/s ({b['rule']}): contact at {_fmt(base_run.contact_time, unit=' s')}, "
            f"steady force from {_fmt(base_run.steady_force_time(), unit=' s')}; time ratios (impact-aware / baseline): "
            f"contact {_fmt(result.get('contact_time_ratio'))}, steady force {_fmt(result.get('steady_force_time_ratio'))}",
            highlight=False)
    for key in ("log", "signals", "figure"):
        if key in result:
            err_console.print(f"wrote {result[key]['path'] if key == 'log' else result[key]}", highlight=False)

def campaign_command(
    table_path: Annotated[Path, typer.Option("--table", help="Safe-velocity table; contact points are drawn inside "
                                             "its position box and the speed is looked up in it every cycle.",
                                             show_default=False)],
    runs: Annotated[int, typer.Option("--n", help=f"Number of runs (per report; at most {MAX_CAMPAIGN_RUNS}).",
                                      min=1)] = 200,
    material_path: Annotated[Path | None, typer.Option(
        "--material", help="Planned material file (default: the table's material --label).", show_default=False)] = None,
    label: Annotated[str | None, typer.Option("--label", help="Material label on the table's material axis.",
                                              show_default=False)] = None,
    materials: Annotated[str, typer.Option(
        "--materials", help="True materials: 'interval' (uniform inside the 95 % intervals of k and d) or "
        "'nominal' (the planned one).")] = "interval",
    shift: Annotated[float, typer.Option("--shift", help="Second report with the true stiffness this much "
                                         "stiffer/softer than planned (0.2 = 20 %); 0 skips it.", min=0.0,
                                         max=0.9)] = 0.2,
    forces: Annotated[str, typer.Option("--f-des", help="Desired contact forces f_des to cycle through, N (comma-separated).")] = "20,40,60",
    height_min: Annotated[float, typer.Option("--height-min", help="Lowest start height above the contact, m.",
                                              min=0.01)] = 0.15,
    height_max: Annotated[float, typer.Option("--height-max", help="Highest start height above the contact, m.",
                                              min=0.01)] = 0.46,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the draws (and of each run's sensor noise).")] = 0,
    workers: Annotated[int | None, typer.Option("--workers", help=f"Processes (default: all cores; at most "
                                                f"{MAX_WORKERS}).", show_default=False, min=1)] = None,
    strict_acceleration: Annotated[bool, typer.Option("--strict-acceleration", help=STRICT_HELP)] = False,
    output: Annotated[Path | None, typer.Option("-o", "--output", help="Also write the full JSON report here.",
                                                show_default=False)] = None,
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing --output.")] = False,
    json_out: Annotated[bool, typer.Option("--json", help="Print the report as JSON on stdout: `runs`, "
                                           "`violations` and the largest ratio to each limit at its top level.")
                        ] = False,
    urdf: UrdfOption = None,
    tool_frame: ToolFrameOption = None,
    limits: LimitsOption = None,
    payload_mass: PayloadOption = 0.0,
    robot_name: RobotOption = "panda",
    f_t_ee: FTEEOption = None,
) -> None:
    """Safety campaign: N closed-loop impacts at the table's speed; the largest ratio to every limit.

    Random contact points inside the table's box, start heights in [--height-min, --height-max] m (starts whose approach the table does not cover are redrawn), true materials inside the 95 % intervals (or nominal), desired forces cycling through --f-des.

    Reports, over all runs, the largest ratio of joint velocity, acceleration, torque and torque rate to their limits and of the penetration to z_max, and the number of runs with any violation; then the same with the true stiffness --shift stiffer or softer than planned. See docs/closed-loop.md.
    """
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    from impact.atomic import check_outputs, write_text_atomic
    from dataclasses import replace

    from impact.sim.campaign import CampaignConfig, run_campaign

    at_most("--n", runs, MAX_CAMPAIGN_RUNS, "runs", "each is a closed-loop simulation of a few seconds")
    at_most("--workers", workers, MAX_WORKERS, "processes")
    check_outputs(files_only({"-o": output}), force, inputs=[table_path, material_path, *robot_inputs(urdf, limits)])
    build_robot(urdf, tool_frame, limits, payload_mass, robot_name, f_t_ee)  # fail early on bad robot options
    robot_args = _robot_args(urdf, tool_frame, limits, payload_mass, robot_name, f_t_ee)
    from impact.sim.planned import planned_material

    planned = planned_material(table_path, material_path, label)
    cfg = CampaignConfig(runs=runs, seed=seed, forces=tuple(parse_vector(forces, None, "--f-des")),
                         height_range=(height_min, height_max), materials=materials,
                         strict_acceleration=strict_acceleration)
    reports = {}
    columns = [TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn()]
    plans = [("main", cfg)] + ([("shifted", replace(cfg, materials="shifted", shift=shift))] if shift > 0 else [])
    with Progress(*columns, console=err_console, transient=True) as bar:
        for name, c in plans:
            task = bar.add_task(f"{name} ({c.materials})", total=c.runs)
            reports[name] = run_campaign(robot_args, table_path, planned.material, c, planned.label, workers,
                                         progress=lambda done, total, task=task: bar.update(task, completed=done))
    main = reports["main"].to_dict()
    if "shifted" in reports:
        main["shifted"] = reports["shifted"].to_dict()
    if output is not None:
        import json

        from impact.cli.common import _jsonable

        write_text_atomic(output, json.dumps(_jsonable(main), indent=2) + "\n", force)
    if json_out:
        print_json(main)
        return
    for name, rep in reports.items():
        d = rep.to_dict()
        out_console.print(
            f"{name} ({d['materials']}{'' if name == 'main' else f' +-{shift:.0%} stiffness'}): "
            f"{d['runs']} runs, {d['violations']} with a violation; largest ratios: "
            + ", ".join(f"{k} {v:.3f}" for k, v in d["largest"].items())
            + f"; physical acceleration above its limit in {d['runs_physical_acceleration_above_limit']} runs",
            highlight=False)


def _robot_args(urdf: Path | None, tool_frame: str | None, limits: str | None, payload_mass: float,
                robot_name: str = "panda", f_t_ee: str | None = None) -> dict:
    """RobotModel keyword arguments (picklable) from the shared CLI options."""
    from impact.robot.presets import choose_robot, parse_f_t_ee

    return choose_robot(robot_name, limits, urdf=urdf, tool_frame=tool_frame, f_t_ee=parse_f_t_ee(f_t_ee),
                        payload_mass=payload_mass).kwargs()


def register(app: typer.Typer) -> None:
    """Add `impact simulate impact` and `impact simulate campaign` to the simulate group."""
    app.command("impact")(impact_command)
    app.command("campaign")(campaign_command)
