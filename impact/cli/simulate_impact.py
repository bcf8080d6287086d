"""`impact simulate impact`: the paper's Fig. 4 experiment in closed loop (table or planner mode).

The options and help only: :mod:`impact.cli.simulate_impact_run` does the work and is imported when the command runs,
so that --help imports none of the heavy lower layers (see :mod:`impact.cli.lazy`).
"""
from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from impact.cli.bounds import MAX_SIM_DURATION
from impact.cli.options import BaseNormalOption, JsonOption, LabelOption, StrictAccelerationOption
from impact.cli.robot_options import RobotOptions, with_robot_options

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
                                             "(paper: 0.46; at most 2).", min=0.0, max=2.0)]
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
    min=0.001, max=5.0, show_default=False)]
AccelFractionOption = Annotated[float, typer.Option(
    "--accel-fraction", help="Approach acceleration as a fraction of the largest one the joint acceleration and "
    "torque limits allow along n (jerk limited by the torque rate).", min=0.01, max=1.0)]
ReplanEveryOption = Annotated[int, typer.Option("--replan-every", help="Without --table: solve the planner every N "
                                                "cycles (1 = every 1 ms cycle, as the paper).", min=1)]
DurationOption = Annotated[float, typer.Option("--duration", help=f"Longest simulated time, s (at most "
                                               f"{MAX_SIM_DURATION:g}).", min=0.01)]
SettleOption = Annotated[float, typer.Option("--settle", help="Simulate this long after contact detection, s (at "
                                             f"most {MAX_SIM_DURATION:g}).", min=0.0)]
SeedOption = Annotated[int, typer.Option("--seed", help="Seed of the sensor noise, >= 0.", min=0)]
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
    from impact.cli.simulate_impact_run import run_impact  # heavy (NumPy, Pinocchio, the planner): not for --help

    run_impact(table_path=table_path, material_path=material_path, label=label, contact=contact, height=height,
        normal=normal, f_des=f_des, true_stiffness=true_stiffness, true_damping=true_damping,
        stiffness_scale=stiffness_scale, baseline=baseline, baseline_speed=baseline_speed,
        accel_fraction=accel_fraction, replan_every=replan_every, duration=duration, settle=settle, seed=seed,
        no_noise=no_noise, strict_acceleration=strict_acceleration, log=log, log_format=log_format, signals=signals,
        plot=plot, force=force, json_out=json_out, robot=robot)


def register(parent: typer.Typer) -> None:
    """Add `impact` to ``parent`` (the `simulate` group)."""
    parent.command("impact")(impact_command)
