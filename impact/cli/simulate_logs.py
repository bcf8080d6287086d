"""`impact simulate logs`: the paper's learning procedure, simulated and written as a log.

The options and help only: :mod:`impact.cli.simulate_logs_run` does the work and is imported when the command runs,
so that --help imports none of the heavy lower layers (see :mod:`impact.cli.lazy`).
"""
from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from impact.cli.bounds import MAX_LOG_DURATION, MAX_REPETITIONS
from impact.cli.options import BaseNormalOption, JsonSummaryOption
from impact.cli.robot_options import RobotOptions, with_robot_options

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
SeedOption = Annotated[int, typer.Option("--seed", help="Seed of the sensor noise generator, >= 0 (same seed, same log).",
                                         min=0)]
ForceNoiseOption = Annotated[float, typer.Option("--force-noise", help="Force noise standard deviation per axis, N "
                                                 "(at most 100).", min=0.0, max=100.0)]
ForceBiasOption = Annotated[str, typer.Option("--force-bias",
                                              help="Constant force bias fx,fy,fz in the wrench frame, N.")]
ClockOffsetOption = Annotated[float, typer.Option(
    "--clock-offset", help="Header stamps of the force stream (wrench, or FrankaState) minus log time, s (at most "
    "an hour either way).", min=-3600.0, max=3600.0)]
EncoderNoiseOption = Annotated[float, typer.Option("--encoder-noise", help="Joint angle noise std, rad (at most 0.1).",
                                                   min=0.0, max=0.1)]
VelocityNoiseOption = Annotated[float, typer.Option("--velocity-noise",
                                                    help="Reported joint velocity noise std, rad/s (at most 10).",
                                                    min=0.0, max=10.0)]
TorqueNoiseOption = Annotated[float, typer.Option("--torque-noise", help="Measured joint torque noise std, N m "
                                                  "(at most 100).", min=0.0, max=100.0)]
ExternalTorqueNoiseOption = Annotated[float, typer.Option(
    "--external-torque-noise", help="External joint torque (tau_ext) noise std, N m (at most 100).", min=0.0,
    max=100.0)]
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
                                                  help="Quasi-static force at the deepest reference, N.", min=0.1,
                                                  max=1000.0)]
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
    from impact.cli.simulate_logs_run import run_logs  # heavy (NumPy, Pinocchio, the log writers): not for --help

    run_logs(output=output, pair=pair, fmt=fmt, stiffness=stiffness, damping=damping, max_penetration=max_penetration,
        seed=seed, force_noise=force_noise, force_bias=force_bias, clock_offset=clock_offset,
        encoder_noise=encoder_noise, velocity_noise=velocity_noise, torque_noise=torque_noise,
        external_torque_noise=external_torque_noise, joint_rate=joint_rate, force_rate=force_rate, pose_rate=pose_rate,
        wrench_frame=wrench_frame, duration=duration, repetitions=repetitions, surface=surface, normal=normal,
        target_force=target_force, csv_digits=csv_digits, no_pose=no_pose, no_external_torques=no_external_torques,
        force=force, json_out=json_out, robot=robot)


def register(parent: typer.Typer) -> None:
    """Add `logs` to ``parent`` (the `simulate` group)."""
    parent.command("logs")(logs_command)
