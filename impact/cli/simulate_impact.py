"""`impact simulate impact`: the paper's Fig. 4 experiment in closed loop (table or planner mode)."""
from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from impact.atomic import Outputs, check_outputs
from impact.cli.bounds import MAX_SIM_DURATION, at_most
from impact.cli.common import err_console, files_only, out_console, parse_vector, print_json
from impact.cli.options import BaseNormalOption, JsonOption, LabelOption, StrictAccelerationOption
from impact.cli.robot_options import RobotOptions, with_robot_options
from impact.errors import InputError
from impact.figure_files import figure_format
from impact.logs.writers import FORMATS
from impact.robot.model import RobotModel
from impact.sim.figures import fig4
from impact.sim.impact_experiment import ImpactResult, ImpactSetup, prepare_impact, run_prepared
from impact.sim.planned import planned_material
from impact.sim.recording import signals_table, write_run_log

TABLE_HELP = ("Safe-velocity table (from `impact tables build`): the safe pre-impact speed is looked up in it every "
              "1 ms cycle at the tool position, through the runtime reader. Its position box must cover the whole "
              "approach corridor.")
MATERIAL_HELP = ("Planned material file (from `impact identify`): k (N/m), d (N s/m), z_max (m). Without --table the "
                 "planner solves eq. 15 at the current configuration every --replan-every cycles; with --table it "
                 "names the table's material (its name is the label; default: the table's first material).")

TableOption = Annotated[Path | None, typer.Option("--table", help=TABLE_HELP, show_default=False)]
MaterialOption = Annotated[Path | None, typer.Option("--material", help=MATERIAL_HELP, show_default=False)]
ContactOption = Annotated[str, typer.Option("--contact", help="Point of the undeformed surface the tool hits, x,y,z "
                                            "in m, base frame; the contact pose is IK there.")]
HeightOption = Annotated[float, typer.Option("--height", help="Start this far above the contact along -n, m "
                                             "(paper: 0.46).", min=0.0)]
FDesOption = Annotated[float, typer.Option("--f-des", help="Desired final contact force f_des, N (capped where the "
                                           "material would need more than 80 % of z_max).", min=0.0)]
TrueStiffnessOption = Annotated[float | None, typer.Option(
    "--true-stiffness", help="Stiffness of the simulated block, N/m (default: the planned one).", show_default=False)]
TrueDampingOption = Annotated[float | None, typer.Option(
    "--true-damping", help="Damping of the simulated block, N s/m (default: the planned one).", show_default=False)]
StiffnessScaleOption = Annotated[float, typer.Option(
    "--stiffness-scale", help="Multiply the true stiffness by this (e.g. 1.2: 20 % stiffer than planned).", min=0.01)]
BaselineOption = Annotated[bool, typer.Option("--baseline/--no-baseline", help="Also run the guarded baseline (one "
                                              "fixed speed safe for every candidate material) from the same pose.")]
BaselineSpeedOption = Annotated[float | None, typer.Option(
    "--baseline-speed", help="The baseline's fixed approach speed, m/s (default: the smallest safe speed over "
    "the table's materials, or over the planned material and the contact-pair presets, at the contact).",
    show_default=False)]
AccelFractionOption = Annotated[float, typer.Option(
    "--accel-fraction", help="Approach acceleration as a fraction of the largest one the joint acceleration and "
    "torque limits allow along n (jerk limited by the torque rate).", min=0.01, max=1.0)]
ReplanEveryOption = Annotated[int, typer.Option("--replan-every", help="Without --table: solve the planner every N "
                                                "cycles (1 = every 1 ms cycle, as the paper).", min=1)]
DurationOption = Annotated[float, typer.Option("--duration", help=f"Longest simulated time, s (at most "
                                               f"{MAX_SIM_DURATION:g}).", min=0.01)]
SettleOption = Annotated[float, typer.Option("--settle", help="Simulate this long after contact detection, s (at "
                                             f"most {MAX_SIM_DURATION:g}).", min=0.0)]
SeedOption = Annotated[int, typer.Option("--seed", help="Seed of the sensor noise.")]
NoNoiseOption = Annotated[bool, typer.Option("--no-noise", help="Ideal sensors.")]
LogOption = Annotated[Path | None, typer.Option("--log", help="Record the run as a log here (format: --log-format).",
                                                show_default=False)]
LogFormatOption = Annotated[str, typer.Option("--log-format", help="rosbag2-mcap, rosbag2-sqlite3, ros1, mcap, csv or "
                                              "parquet (as the sample logs; docs/log-formats.md).")]
SignalsOption = Annotated[Path | None, typer.Option("--signals", help="CSV of the controller's signals per cycle "
                                                    "(speed limit, references, force, penetration, effective mass).",
                                                    show_default=False)]
PlotOption = Annotated[Path | None, typer.Option("--plot", help="Draw the Fig. 4-like figure here (.png/.pdf/.svg).",
                                                 show_default=False)]
ForceOption = Annotated[bool, typer.Option("--force", help="Overwrite existing outputs.")]


@with_robot_options
def impact_command(
    table_path: TableOption = None, material_path: MaterialOption = None, label: LabelOption = None,
    contact: ContactOption = "0.36,0,0.06", height: HeightOption = 0.46, normal: BaseNormalOption = "0,0,-1",
    f_des: FDesOption = 60.0, true_stiffness: TrueStiffnessOption = None, true_damping: TrueDampingOption = None,
    stiffness_scale: StiffnessScaleOption = 1.0, baseline: BaselineOption = True,
    baseline_speed: BaselineSpeedOption = None, accel_fraction: AccelFractionOption = 0.8,
    replan_every: ReplanEveryOption = 1, duration: DurationOption = 5.0, settle: SettleOption = 1.2,
    seed: SeedOption = 0, no_noise: NoNoiseOption = False, strict_acceleration: StrictAccelerationOption = False,
    log: LogOption = None, log_format: LogFormatOption = "csv", signals: SignalsOption = None,
    plot: PlotOption = None, force: ForceOption = False, json_out: JsonOption = False, *, robot: RobotOptions,
) -> None:
    """The paper's Fig. 4 experiment: approach at the maximum safe speed, impact, regulate the force.

    The tool starts --height m above the contact point. Every 1 ms cycle the safe pre-impact speed is looked up (--table, through the runtime reader) or planned (--material); a task-space velocity task along n tracks it, accelerating within the joint limits, and a null-space task holds qd0 = qdd0 = 0 on the planned path (dq/dz = J+ up from the table node's configuration at --contact), so the arm touches in the state the table's value was computed for. At 2 N measured force an admittance controller drives the force to --f-des N.

    Pinocchio forward dynamics at 1 kHz with a Kelvin-Voigt block (the true material may differ: --true-stiffness, --stiffness-scale); torques are clipped at the limits and counted; every limit ratio is monitored. Prints the contact time (s), the pre-impact velocity (m/s) against the planner's optimum at the contact pose (with --table: the table's planner settings, and its robust optimum), the joint-space distance (rad) to the table node's configuration at the touch, and the guarded baseline's times. See docs/closed-loop.md.
    """
    if log_format not in FORMATS:
        raise InputError(f"unknown --log-format {log_format!r}; choose one of {', '.join(FORMATS)}")
    at_most("--duration", duration, MAX_SIM_DURATION, "s", "simulated time at 1 kHz")
    at_most("--settle", settle, MAX_SIM_DURATION, "s", "simulated time at 1 kHz")
    # every output checked before the simulation; written all together at the end, or none
    outputs = check_outputs(files_only({"--log": log, "--signals": signals, "--plot": plot}), force,
                            inputs=[table_path, material_path, *robot.inputs()],
                            folders=["--log"] if log_format.startswith("rosbag2") else [])
    if plot is not None:  # PNG, PDF or SVG by the extension: refused now, not after the simulation
        figure_format(plot)
    model = robot.build()
    planned = planned_material(table_path, material_path, label)
    setup = ImpactSetup(
        contact=tuple(parse_vector(contact, 3, "--contact")), normal=tuple(parse_vector(normal, 3, "--normal")),
        height=height, f_des=f_des, true_stiffness=true_stiffness, true_damping=true_damping,
        stiffness_scale=stiffness_scale, baseline=baseline, baseline_speed=baseline_speed,
        accel_fraction=accel_fraction, replan_every=replan_every, duration=duration, settle=settle, seed=seed,
        noise=not no_noise, strict_acceleration=strict_acceleration)
    prepared = prepare_impact(model, planned, setup)
    err_console.print(f"impact experiment: start {height:.3f} m above {np.round(setup.contact, 3).tolist()} m, "
                      f"safe speed from {prepared.source}; true material k = {prepared.block.stiffness:g} N/m, "
                      f"d = {prepared.block.damping:g} N s/m", highlight=False)
    outcome = run_prepared(prepared, status=err_console.status)
    result = outcome.to_dict()
    _write(outputs, outcome, model, result, log, log_format, signals, plot, seed)
    if json_out:
        print_json(result)
        return
    _render(outcome, result)


def register(parent: typer.Typer) -> None:
    """Add `impact` to ``parent`` (the `simulate` group)."""
    parent.command("impact")(impact_command)


def _write(outputs: Outputs, outcome: ImpactResult, model: RobotModel, result: dict[str, Any], log: Path | None,
           log_format: str, signals: Path | None, plot: Path | None, seed: int) -> None:
    """The log, the signals and the figure: all or none; each one written is named in ``result``."""
    with outputs.staged() as stage:
        if log is not None:
            summary = write_run_log(outcome.run, model, stage[log], log_format, False, seed)
            result["log"] = {"path": str(log), "format": summary.format, "bytes": summary.bytes}
        if signals is not None:
            signals_table(outcome.run).to_csv(stage[signals], index=False, float_format="%.9g")
            result["signals"] = str(signals)
        if plot is not None:
            fig4(outcome.run, stage[plot], model.limits, outcome.baseline.run if outcome.baseline else None,
                 outcome.plan_at_contact, force=False)
            result["figure"] = str(plot)


def _fmt(value: float | None, spec: str = ".3f", unit: str = "") -> str:
    return "n/a" if value is None else f"{value:{spec}}{unit}"


def _render(outcome: ImpactResult, result: dict[str, Any]) -> None:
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
