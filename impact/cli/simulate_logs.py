"""`impact simulate logs`: the paper's learning procedure, simulated and written as a log."""
from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

from impact.atomic import check_outputs
from impact.cli.bounds import MAX_LOG_DURATION, MAX_REPETITIONS, at_most
from impact.cli.common import err_console, files_only, parse_vector, print_json
from impact.cli.options import BaseNormalOption, JsonSummaryOption
from impact.cli.robot_options import RobotOptions, with_robot_options
from impact.errors import InputError
from impact.logs.writers import FORMATS, WriteSummary, write_log
from impact.sim.learning import ProcedureConfig, SimulatedLog, simulate_learning
from impact.sim.pairs import contact_pair
from impact.sim.sensors import BASE_FRAME, SensorConfig

PAIR_HELP = ("Contact pair: 'foam' (rigid tool on a foam cube, k = 1000 N/m, d = 20 N s/m), 'suction' (suction cup "
             "on a rigid table, k = 4000 N/m, d = 30 N s/m), 'soft-soft' (both in series, k = 800 N/m, d = 12 N s/m) "
             "or 'custom' with --stiffness and --damping.")
FORMAT_HELP = ("Output format: rosbag2-mcap (folder), rosbag2-sqlite3 (folder), ros1 (.bag with "
               "franka_msgs/FrankaState), mcap (plain ROS 2 MCAP file), csv, parquet. See docs/log-formats.md.")

OutputOption = Annotated[Path, typer.Option("-o", "--output", help="Output file (or folder for rosbag2-*).")]
PairOption = Annotated[str, typer.Option("--pair", help=PAIR_HELP)]
FormatOption = Annotated[str, typer.Option("--format", help=FORMAT_HELP)]
StiffnessOption = Annotated[float | None, typer.Option("--stiffness", help="k of a custom pair, N/m (> 0).",
                                                       show_default=False)]
DampingOption = Annotated[float | None, typer.Option("--damping", help="d of a custom pair, N s/m (>= 0).",
                                                     show_default=False)]
MaxPenetrationOption = Annotated[float | None, typer.Option(
    "--max-penetration", help="Suggested allowed deformation z_max of a custom pair, m (recorded only).",
    show_default=False)]
SeedOption = Annotated[int, typer.Option("--seed", help="Seed of the sensor noise generator (same seed, same log).")]
ForceNoiseOption = Annotated[float, typer.Option("--force-noise", help="Force noise standard deviation per axis, N.",
                                                 min=0.0)]
ForceBiasOption = Annotated[str, typer.Option("--force-bias",
                                              help="Constant force bias fx,fy,fz in the wrench frame, N.")]
ClockOffsetOption = Annotated[float, typer.Option(
    "--clock-offset", help="Header stamps of the force stream (wrench, or FrankaState) minus log time, s.")]
EncoderNoiseOption = Annotated[float, typer.Option("--encoder-noise", help="Joint angle noise std, rad.", min=0.0)]
VelocityNoiseOption = Annotated[float, typer.Option("--velocity-noise",
                                                    help="Reported joint velocity noise std, rad/s.", min=0.0)]
TorqueNoiseOption = Annotated[float, typer.Option("--torque-noise", help="Measured joint torque noise std, N m.",
                                                  min=0.0)]
ExternalTorqueNoiseOption = Annotated[float, typer.Option(
    "--external-torque-noise", help="External joint torque (tau_ext) noise std, N m.", min=0.0)]
JointRateOption = Annotated[float, typer.Option("--joint-rate",
                                                help="Joint (and FrankaState) rate, Hz; divides 1000.")]
ForceRateOption = Annotated[float, typer.Option("--force-rate", help="Force sensor rate, Hz; divides 1000.")]
PoseRateOption = Annotated[float, typer.Option("--pose-rate", help="Tool pose rate, Hz; divides the joint rate.")]
WrenchFrameOption = Annotated[str, typer.Option(
    "--wrench-frame", help="Frame of the wrench: 'base' (panda_link0) or 'tool' (the tool frame).")]
DurationOption = Annotated[float | None, typer.Option(
    "--duration", help="Repeat the procedure (sinusoid + 5 impacts) until this long, s; e.g. 600 for a "
    f"10-minute benchmark log (at most {MAX_LOG_DURATION:g} s).", show_default=False)]
RepetitionsOption = Annotated[int, typer.Option("--repetitions", help="Number of procedure repetitions (without "
                                                f"--duration; at most {MAX_REPETITIONS}).", min=1)]
SurfaceOption = Annotated[str, typer.Option("--surface",
                                            help="A point of the material surface x,y,z, m, base frame.")]
TargetForceOption = Annotated[float, typer.Option("--target-force",
                                                  help="Quasi-static force at the deepest reference, N.", min=0.1)]
CsvDigitsOption = Annotated[int, typer.Option("--csv-digits", help="Significant digits of CSV floats (17: exact).",
                                              min=6, max=17)]
NoPoseOption = Annotated[bool, typer.Option("--no-pose", help="Leave the tool pose stream out.")]
NoExternalTorquesOption = Annotated[bool, typer.Option(
    "--no-external-torques", help="Leave the /external_joint_torques topic out (ROS 2 formats).")]
ForceOption = Annotated[bool, typer.Option("--force", help="Overwrite an existing output.")]


@with_robot_options
def logs_command(
    output: OutputOption, pair: PairOption = "foam", fmt: FormatOption = "rosbag2-mcap",
    stiffness: StiffnessOption = None, damping: DampingOption = None, max_penetration: MaxPenetrationOption = None,
    seed: SeedOption = 0, force_noise: ForceNoiseOption = 0.3, force_bias: ForceBiasOption = "0,0,0",
    clock_offset: ClockOffsetOption = 0.0, encoder_noise: EncoderNoiseOption = 2e-5,
    velocity_noise: VelocityNoiseOption = 2e-3, torque_noise: TorqueNoiseOption = 0.05,
    external_torque_noise: ExternalTorqueNoiseOption = 0.1, joint_rate: JointRateOption = 1000.0,
    force_rate: ForceRateOption = 500.0, pose_rate: PoseRateOption = 100.0, wrench_frame: WrenchFrameOption = "base",
    duration: DurationOption = None, repetitions: RepetitionsOption = 1, surface: SurfaceOption = "0.45,0,0.2",
    normal: BaseNormalOption = "0,0,-1", target_force: TargetForceOption = 20.0, csv_digits: CsvDigitsOption = 17,
    no_pose: NoPoseOption = False, no_external_torques: NoExternalTorquesOption = False, force: ForceOption = False,
    json_out: JsonSummaryOption = False, *, robot: RobotOptions,
) -> None:
    """Simulate the paper's learning procedure and write it as a log.

    The Panda (Pinocchio forward dynamics, 1 kHz) under a high-gain Cartesian impedance controller presses its tool along n into a Kelvin-Voigt block (f = k z + d zd, never pulling): a sinusoidal penetration, then five impacts at 0.15 .. 0.35 m/s.

    Sensors add encoder and velocity noise, force noise and bias, their own rates and an optional clock offset. The ground truth (k, d, n, noise levels, bias, seed) goes into --json and, for rosbag2, MCAP and Parquet, into the file's metadata.
    """
    if fmt not in FORMATS:
        raise InputError(f"unknown --format {fmt!r}; choose one of {', '.join(FORMATS)}")
    at_most("--duration", duration, MAX_LOG_DURATION, "s", "about 2 s of computing per 10 s of log; write "
            "several logs instead")
    at_most("--repetitions", repetitions, MAX_REPETITIONS)
    # fail before a long simulation; a rosbag2 output is a folder, replaced only when it is one of ours
    check_outputs(files_only({"-o": output}), force, inputs=robot.inputs(),
                  folders=["-o"] if fmt.startswith("rosbag2") else [])
    material = contact_pair(pair, stiffness, damping, max_penetration)
    model = robot.build()
    if wrench_frame not in ("base", "tool"):
        raise InputError(f"--wrench-frame must be 'base' or 'tool', not {wrench_frame!r}")
    sensors = SensorConfig(
        joint_rate_hz=joint_rate, force_rate_hz=force_rate, pose_rate_hz=pose_rate,
        encoder_noise_rad=encoder_noise, velocity_noise_rad_s=velocity_noise, joint_torque_noise_nm=torque_noise,
        external_torque_noise_nm=external_torque_noise, force_noise_n=force_noise,
        force_bias_n=tuple(parse_vector(force_bias, 3, "--force-bias")), clock_offset_s=clock_offset,
        wrench_frame=BASE_FRAME if wrench_frame == "base" else model.tool_frame, seed=seed,
    )
    procedure = ProcedureConfig(
        surface=tuple(parse_vector(surface, 3, "--surface")), normal=tuple(parse_vector(normal, 3, "--normal")),
        target_force=target_force, repetitions=repetitions, duration_s=duration,
    )
    columns = [TextColumn("{task.description}"), BarColumn(), TextColumn("{task.percentage:>3.0f}%"),
               TimeRemainingColumn()]
    with Progress(*columns, console=err_console, transient=True) as bar:
        sim_task = bar.add_task("simulating", total=1)
        log = simulate_learning(model, material, procedure, sensors,
                                progress=lambda done, total: bar.update(sim_task, completed=done, total=total))
        write_task = bar.add_task(f"writing {fmt}", total=1)
        summary = write_log(log, output, fmt, force=force, csv_digits=csv_digits, with_pose=not no_pose,
                            with_external_torques=not no_external_torques,
                            progress=lambda done, total: bar.update(write_task, completed=done, total=total))
    _report(log, summary, json_out)


def register(parent: typer.Typer) -> None:
    """Add `logs` to ``parent`` (the `simulate` group)."""
    parent.command("logs")(logs_command)


def _report(log: SimulatedLog, summary: WriteSummary, json_out: bool) -> None:
    """What was written and the ground truth: one JSON object on stdout, or lines on stderr."""
    truth = log.truth
    if json_out:
        print_json({"path": summary.path, "format": summary.format, "bytes": summary.bytes,
                    "topics": {k: {"type": t, "count": c} for k, (t, c) in summary.topics.items()},
                    "ground_truth": truth.as_dict()})
        return
    err_console.print(f"wrote {summary.path} ({summary.format}, {summary.bytes / 1e6:.2f} MB)")
    for topic, (msgtype, count) in summary.topics.items():
        err_console.print(f"  {topic}: {count} x {msgtype}")
    err_console.print(
        f"  ground truth: pair {truth.pair}, k = {truth.stiffness:g} N/m, d = {truth.damping:g} N s/m, "
        f"{truth.duration_s:.3f} s, peak force {truth.peak_force:.1f} N, peak penetration "
        f"{truth.peak_penetration * 1000:.1f} mm, pre-impact velocities "
        f"{', '.join(f'{v:.3f}' for v in truth.pre_impact_velocities)} m/s", highlight=False)
