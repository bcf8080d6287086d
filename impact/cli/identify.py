"""`impact identify`: learn stiffness and damping from recorded penetration logs."""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TaskID, TextColumn, TimeRemainingColumn

from impact.atomic import Outputs, check_outputs
from impact.cli.common import (
    err_console,
    file_outputs,
    is_std,
    parse_vector,
    print_json,
    reports_to_stderr,
    write_stdout,
)
from impact.cli.robot_options import RobotOptions, with_robot_options
from impact.cli.streams import result_line, say
from impact.errors import InputError
from impact.figure_files import figure_format
from impact.identify.pipeline import IdentifyOptions, IdentifyResult, identify_log
from impact.identify.plot import draw
from impact.identify.readers import TopicRequest, read_log
from impact.identify.streams import LogData
from impact.identify.report import as_json, build_document, summary_lines
from impact.material import MaterialDocument, write_material
from impact.robot.model import unit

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
    "--clock-offset", help="Seconds the force stream's stamps run ahead of the kinematics' (overrides auto).")]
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

CHOICES = {"--method": ("auto", "joints", "pose", "torques"), "--force-sign": ("auto", "on-material", "on-robot"),
           "--time": ("auto", "header", "log"), "--pose-frames": ("auto", "as-labelled", "swapped")}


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
    given = {"--method": method, "--force-sign": force_sign, "--time": time, "--pose-frames": pose_frames}
    for flag, value in given.items():
        if value not in CHOICES[flag]:
            raise InputError(f"{flag} {value!r}: choose one of {', '.join(CHOICES[flag])}")
    normal_vec, normal_from = _normal(normal)
    opt = IdentifyOptions(
        threshold=threshold, normal=normal_vec, normal_from=normal_from, force_sign=force_sign, time=time,
        method=method, regularization=regularization, max_penetration=max_penetration,
        joint_map=_joint_map(joint_map), max_bad_fraction=max_bad_fraction, min_samples=min_samples,
        force_bias=tuple(parse_vector(force_bias, 3, "--force-bias")) if force_bias else None,
        clock_offset=clock_offset, max_latency=max_latency, wrench_frame=wrench_frame, pose_frames=pose_frames,
        depth_range=_depth_range(depth_range), upper_bound=upper_bound,
    )
    # every output checked before any work (nothing is written on a failure), none may be an input
    outputs = check_outputs(file_outputs({"-o": output, "--plot": plot}, json_out), force,
                            inputs=[*logs, *robot.inputs()])
    if plot is not None:
        figure_format(plot)
    missing = [str(p) for p in logs if not p.exists()]
    if missing:
        raise InputError(f"log not found: {', '.join(missing)}")
    log = _read_with_progress(logs, TopicRequest(joint_topic, wrench_topic, pose_topic, state_topic))
    if not json_out:
        say(f"identify {', '.join(map(str, logs))} ({log.format}, {log.messages_read} samples read)")
    result = identify_log(log, robot.build, opt)
    doc = build_document(log, result, opt, name or Path(logs[0]).name.split(".")[0])
    if not json_out:
        with reports_to_stderr(is_std(output) or is_std(plot)):  # one output on stdout: the report on stderr
            for line in summary_lines(result):  # the result on stdout, its warnings on stderr
                (say if line.startswith("warning:") else result_line)(line)
    _write(outputs, output, plot, doc, result, json_out)
    if json_out:
        print_json(as_json(doc))
    elif output is None:
        say("(no -o given: nothing written; use -o FILE.toml or --json)")


def register(parent: typer.Typer) -> None:
    """Add `identify` to ``parent`` (the application)."""
    parent.command("identify", help=HELP, no_args_is_help=True)(identify)


def _normal(text: str) -> tuple[tuple[float, float, float] | None, str]:
    """--normal as (the given normal or None, what estimates it: force or motion)."""
    if text in ("auto", "force"):
        return None, "force"
    if text == "motion":
        return None, "motion"
    x, y, z = parse_vector(text, 3, "--normal")
    unit(np.array([x, y, z]), "--normal")  # a zero vector is refused now, not after reading the log
    return (x, y, z), "force"


def _joint_map(text: str | None) -> dict[str, str]:
    if not text:
        return {}
    out = {}
    for item in text.split(","):
        if not item.strip():
            continue
        if "=" not in item:
            raise InputError(f"--joint-map: {item!r} is not old=new; write e.g. iiwa_joint_1=panda_joint1,...")
        old, new = (s.strip() for s in item.split("=", 1))
        if not old or not new:
            raise InputError(f"--joint-map: {item!r} has an empty name")
        out[old] = new
    return out


def _depth_range(text: str | None) -> tuple[float, float] | None:
    if not text:
        return None
    lo, hi = parse_vector(text, 2, "--depth-range")
    if not 0.0 <= lo < hi <= 1.0:
        raise InputError(f"--depth-range {text!r}: give LO,HI in metres with 0 <= LO < HI <= 1 (e.g. 0,0.005)")
    return float(lo), float(hi)


def _write(outputs: Outputs, output: Path | None, plot: Path | None, doc: MaterialDocument,
           result: IdentifyResult, json_out: bool) -> None:
    """The material file and the figure: all or none; one of them may go to stdout."""
    with outputs.staged() as stage:
        if output is not None and not is_std(output):
            write_material(stage[output], doc)
        if plot is not None and not is_std(plot):
            draw(result, stage[plot])
    if is_std(output):
        write_stdout(lambda p: write_material(p, doc), ".toml")
    elif is_std(plot):
        write_stdout(lambda p: draw(result, p), ".png")
    if not json_out:
        for path in (output, plot):
            if path is not None and not is_std(path):
                say(f"wrote {path}")


def _read_with_progress(logs: Sequence[Path], request: TopicRequest) -> LogData:
    """Read with a progress bar on stderr when the log is large."""
    progress = Progress(TextColumn("reading"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
                        console=err_console, transient=True)
    state: dict[str, TaskID] = {}

    def report(done: int, total: int) -> None:
        if total < 100_000:
            return
        if "task" not in state:
            progress.start()
            state["task"] = progress.add_task("read", total=total)
        progress.update(state["task"], completed=done)

    try:
        return read_log(logs, request, report)
    finally:
        if "task" in state:
            progress.stop()


