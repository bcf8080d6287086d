"""`impact identify`: learn stiffness and damping from recorded penetration logs.

The options and help only: :mod:`impact.cli.identify_run` does the work and is imported when the command runs,
so that --help imports none of the heavy lower layers (see :mod:`impact.cli.lazy`).
"""
from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from impact.cli.robot_options import RobotOptions, with_robot_options

HELP = (
    "Learn a material's stiffness k (N/m) and damping d (N s/m) from penetration logs (paper Sec. V).\n\n"
    "LOG is one data set: a ROS 1 bag (or several split bags), a rosbag2 folder or storage file (.db3, .mcap; "
    "zstd file or message compression), a plain MCAP file, or a CSV/Parquet table (columns: docs/log-formats.md). "
    "Topics are detected by message type (JointState, WrenchStamped, PoseStamped/TransformStamped, FrankaState / "
    "FrankaRobotState) unless given; the choice is printed.\n\n"
    "The normal force f (N) is the force along the contact normal n (into the material). Where f exceeds "
    "--threshold the tool is in contact; in each contact segment z = n.(p - p_c) (m) from the onset position p_c "
    "and zd = n.pdot (m/s). The fit f = k z + d zd is the regularised batch least squares of eq. 18, checked "
    "against the recursive eqs. 20-22, with 95 % intervals. -o writes a material file (TOML), --json prints it "
    "as one JSON object, --plot draws the data and the fitted plane. Details: docs/identify.md."
)
LogsArg = Annotated[list[Path], typer.Argument(help="Log file(s) or rosbag2 folder(s) of one experiment.",
                                               show_default=False)]
OutputOption = Annotated[Path | None, typer.Option("-o", "--output", help="Material file to write (TOML); - writes it "
                                                   "to stdout (the fit's report then goes to stderr).")]
ForceOption = Annotated[bool, typer.Option("--force", help="Overwrite existing output files.")]
JsonOption = Annotated[bool, typer.Option("--json", help="Print the result as one JSON object on stdout.")]
PlotOption = Annotated[Path | None, typer.Option("--plot", help="Draw data, fitted plane and residuals: PNG, "
                                                 "PDF or SVG by the extension; - writes a PNG to stdout.")]
NameOption = Annotated[str | None, typer.Option("--name", help="Material name (default: the first log's name).")]
MaxPenetrationOption = Annotated[float | None, typer.Option(
    "--max-penetration", help="Allowed deformation z_max, m (default: the largest observed, with a warning).",
    min=0.0)]
JointTopicOption = Annotated[str | None, typer.Option("--joint-topic", help="sensor_msgs/JointState topic.")]
WrenchTopicOption = Annotated[str | None, typer.Option("--wrench-topic", help="geometry_msgs/WrenchStamped topic.")]
PoseTopicOption = Annotated[str | None, typer.Option("--pose-topic", help="Tool PoseStamped/TransformStamped topic.")]
StateTopicOption = Annotated[str | None, typer.Option("--state-topic",
                                                      help="franka_msgs FrankaState/FrankaRobotState topic.")]
MethodOption = Annotated[str, typer.Option(
    "--method", help="auto | joints (model FK, J qd) | pose (tool pose, no model) | torques (f = pinv(J^T) tau_ext).")]
ThresholdOption = Annotated[float, typer.Option("--threshold", help="Contact threshold on the normal force, N.",
                                                min=0.0)]
NormalOption = Annotated[str, typer.Option(
    "--normal", help="Contact normal into the material: 'x,y,z', or 'auto' (contact force direction) or 'motion' "
    "(principal axis of the motion during contact).")]
ForceSignOption = Annotated[str, typer.Option(
    "--force-sign", help="auto (detect), on-material (the log holds the robot's force on the material) or "
    "on-robot (the material's force on the robot).")]
ForceBiasOption = Annotated[str | None, typer.Option(
    "--force-bias", help="Force sensor bias 'x,y,z', N, in the sensor frame (default: estimated from free motion).")]
TimeOption = Annotated[str, typer.Option(
    "--time", help="auto (header stamps; clocks of separate streams aligned with the log times), header, log.")]
ClockOffsetOption = Annotated[float | None, typer.Option(
    "--clock-offset", help="Seconds the force stream's stamps run ahead of the kinematics' (overrides auto; at most "
    "4e9 s either way, which covers an epoch clock against a boot clock).", min=-4e9, max=4e9)]
MaxLatencyOption = Annotated[float, typer.Option(
    "--max-latency", help="Search range +- this, s, for the force stream's delay behind the motion, estimated "
    "from the data when the stamps cannot reveal it (0: no search; --clock-offset overrides).", min=0.0, max=1.0)]
WrenchFrameOption = Annotated[str, typer.Option(
    "--wrench-frame", help="Frame of the wrench: auto (choose by the fit's consistency, print why), base, tool "
    "(turns with the tool), or a frame name.")]
PoseFramesOption = Annotated[str, typer.Option(
    "--pose-frames", help="How to read a pose's frame ids: auto, as-labelled (header.frame_id is the base), "
    "swapped (child_frame_id is the base; the values are still the tool's pose in the base).")]
DepthRangeOption = Annotated[str | None, typer.Option(
    "--depth-range", help="Fit only penetrations in LO,HI, m (plan with the depths the robot will reach).")]
UpperBoundOption = Annotated[bool, typer.Option(
    "--upper-bound", help="Write the material whose force k z + d zd bounds the observed force from above "
    "(99 % of the samples) instead of the least-squares fit.")]
JointMapOption = Annotated[str | None, typer.Option(
    "--joint-map", help="Rename logged joints to the model's: old=new,old2=new2.")]
RegularizationOption = Annotated[float, typer.Option("--regularization", help="lambda of eq. 18 (units of S S^T).",
                                                     min=0.0)]
MinSamplesOption = Annotated[int, typer.Option("--min-samples", help="Fewest contact samples to fit.", min=3)]
MaxBadFractionOption = Annotated[float, typer.Option(
    "--max-bad-fraction", help="Largest share of NaN/inf samples dropped before it is an error.", min=0.0, max=1.0)]


@with_robot_options
def identify(
    logs: LogsArg, output: OutputOption = None, force: ForceOption = False, json_out: JsonOption = False,
    plot: PlotOption = None, name: NameOption = None, max_penetration: MaxPenetrationOption = None,
    joint_topic: JointTopicOption = None, wrench_topic: WrenchTopicOption = None, pose_topic: PoseTopicOption = None,
    state_topic: StateTopicOption = None, method: MethodOption = "auto", threshold: ThresholdOption = 2.0,
    normal: NormalOption = "auto", force_sign: ForceSignOption = "auto", force_bias: ForceBiasOption = None,
    time: TimeOption = "auto", clock_offset: ClockOffsetOption = None, max_latency: MaxLatencyOption = 0.02,
    wrench_frame: WrenchFrameOption = "auto", pose_frames: PoseFramesOption = "auto",
    depth_range: DepthRangeOption = None, upper_bound: UpperBoundOption = False, joint_map: JointMapOption = None,
    regularization: RegularizationOption = 1e-9, min_samples: MinSamplesOption = 50,
    max_bad_fraction: MaxBadFractionOption = 0.1, *, robot: RobotOptions,
) -> None:
    from impact.cli.identify_run import run_identify  # heavy (NumPy, SciPy, the log readers): on a run, not for --help

    run_identify(logs=logs, output=output, force=force, json_out=json_out, plot=plot, name=name,
        max_penetration=max_penetration, joint_topic=joint_topic, wrench_topic=wrench_topic, pose_topic=pose_topic,
        state_topic=state_topic, method=method, threshold=threshold, normal=normal, force_sign=force_sign,
        force_bias=force_bias, time=time, clock_offset=clock_offset, max_latency=max_latency, wrench_frame=wrench_frame,
        pose_frames=pose_frames, depth_range=depth_range, upper_bound=upper_bound, joint_map=joint_map,
        regularization=regularization, min_samples=min_samples, max_bad_fraction=max_bad_fraction, robot=robot)


def register(parent: typer.Typer) -> None:
    """Add `identify` to ``parent`` (the application)."""
    parent.command("identify", help=HELP, no_args_is_help=True)(identify)
