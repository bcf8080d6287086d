"""`impact identify`: learn stiffness and damping from recorded penetration logs."""
from __future__ import annotations

from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from impact.cli.common import (
    FTEEOption,
    LimitsOption,
    PayloadOption,
    RobotOption,
    ToolFrameOption,
    UrdfOption,
    build_robot,
    err_console,
    file_outputs,
    is_std,
    parse_vector,
    print_json,
    reports_to_stderr,
    result_line,
    robot_inputs,
    say,
    write_stdout,
)
from impact.errors import InputError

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


def register(app: typer.Typer) -> None:
    """Add the `identify` command to the application."""

    @app.command("identify", help=HELP, no_args_is_help=True)
    def identify(
        logs: Annotated[list[Path], typer.Argument(help="Log file(s) or rosbag2 folder(s) of one experiment.",
                                                   show_default=False)],
        output: Annotated[Path | None, typer.Option("-o", "--output", help="Material file to write (TOML); - writes it "
                                                    "to stdout (the fit's report then goes to stderr).")] = None,
        force: Annotated[bool, typer.Option("--force", help="Overwrite existing output files.")] = False,
        json_out: Annotated[bool, typer.Option("--json", help="Print the result as one JSON object on stdout.")] = False,
        plot: Annotated[Path | None, typer.Option("--plot", help="Draw data, fitted plane and residuals: PNG, "
                                                  "PDF or SVG by the extension; - writes a PNG to stdout.")] = None,
        name: Annotated[str | None, typer.Option("--name", help="Material name (default: the first log's name).")] = None,
        max_penetration: Annotated[float | None, typer.Option(
            "--max-penetration", help="Allowed deformation z_max, m (default: the largest observed, with a warning).",
            min=0.0)] = None,
        joint_topic: Annotated[str | None, typer.Option("--joint-topic", help="sensor_msgs/JointState topic.")] = None,
        wrench_topic: Annotated[str | None, typer.Option("--wrench-topic", help="geometry_msgs/WrenchStamped topic.")] = None,
        pose_topic: Annotated[str | None, typer.Option("--pose-topic", help="Tool PoseStamped/TransformStamped topic.")] = None,
        state_topic: Annotated[str | None, typer.Option("--state-topic", help="franka_msgs FrankaState/FrankaRobotState topic.")] = None,
        method: Annotated[str, typer.Option(
            "--method", help="auto | joints (model FK, J qd) | pose (tool pose, no model) | torques (f = pinv(J^T) tau_ext).")] = "auto",
        threshold: Annotated[float, typer.Option("--threshold", help="Contact threshold on the normal force, N.", min=0.0)] = 2.0,
        normal: Annotated[str, typer.Option(
            "--normal", help="Contact normal into the material: 'x,y,z', or 'auto' (contact force direction) or 'motion' "
            "(principal axis of the motion during contact).")] = "auto",
        force_sign: Annotated[str, typer.Option(
            "--force-sign", help="auto (detect), on-material (the log holds the robot's force on the material) or "
            "on-robot (the material's force on the robot).")] = "auto",
        force_bias: Annotated[str | None, typer.Option(
            "--force-bias", help="Force sensor bias 'x,y,z', N, in the sensor frame (default: estimated from free motion).")] = None,
        time: Annotated[str, typer.Option(
            "--time", help="auto (header stamps; clocks of separate streams aligned with the log times), header, log.")] = "auto",
        clock_offset: Annotated[float | None, typer.Option(
            "--clock-offset", help="Seconds the force stream's stamps run ahead of the kinematics' (overrides auto).")] = None,
        max_latency: Annotated[float, typer.Option(
            "--max-latency", help="Search range +- this, s, for the force stream's delay behind the motion, estimated "
            "from the data when the stamps cannot reveal it (0: no search; --clock-offset overrides).",
            min=0.0, max=1.0)] = 0.02,
        wrench_frame: Annotated[str, typer.Option(
            "--wrench-frame", help="Frame of the wrench: auto (choose by the fit's consistency, print why), base, tool "
            "(turns with the tool), or a frame name.")] = "auto",
        pose_frames: Annotated[str, typer.Option(
            "--pose-frames", help="How to read a pose's frame ids: auto, as-labelled (header.frame_id is the base), "
            "swapped (child_frame_id is the base; the values are still the tool's pose in the base).")] = "auto",
        depth_range: Annotated[str | None, typer.Option(
            "--depth-range", help="Fit only penetrations in LO,HI, m (plan with the depths the robot will reach).")] = None,
        upper_bound: Annotated[bool, typer.Option(
            "--upper-bound", help="Write the material whose force k z + d zd bounds the observed force from above "
            "(99 % of the samples) instead of the least-squares fit.")] = False,
        joint_map: Annotated[str | None, typer.Option(
            "--joint-map", help="Rename logged joints to the model's: old=new,old2=new2.")] = None,
        regularization: Annotated[float, typer.Option(
            "--regularization", help="lambda of eq. 18 (units of S S^T).", min=0.0)] = 1e-9,
        min_samples: Annotated[int, typer.Option("--min-samples", help="Fewest contact samples to fit.", min=3)] = 50,
        max_bad_fraction: Annotated[float, typer.Option(
            "--max-bad-fraction", help="Largest share of NaN/inf samples dropped before it is an error.", min=0.0, max=1.0)] = 0.1,
        urdf: UrdfOption = None,
        tool_frame: ToolFrameOption = None,
        limits: LimitsOption = None,
        payload_mass: PayloadOption = 0.0,
        robot_name: RobotOption = "panda",
        f_t_ee: FTEEOption = None,
    ) -> None:
        from impact.atomic import check_outputs
        from impact.identify.pipeline import IdentifyOptions, identify_log
        from impact.identify.readers import TopicRequest, read_log
        from impact.identify.report import as_json, build_document, summary_lines
        from impact.material import write_material
        from impact.robot.model import unit

        choices = {"--method": (method, ("auto", "joints", "pose", "torques")),
                   "--force-sign": (force_sign, ("auto", "on-material", "on-robot")),
                   "--time": (time, ("auto", "header", "log")),
                   "--pose-frames": (pose_frames, ("auto", "as-labelled", "swapped"))}
        for flag, (value, allowed) in choices.items():
            if value not in allowed:
                raise InputError(f"{flag} {value!r}: choose one of {', '.join(allowed)}")
        normal_vec = None
        normal_from = "force"
        if normal in ("auto", "force"):
            pass
        elif normal == "motion":
            normal_from = "motion"
        else:
            normal_vec = tuple(parse_vector(normal, 3, "--normal"))
            unit(np.array(normal_vec), "--normal")  # a zero vector is refused now, not after reading the log
        opt = IdentifyOptions(
            threshold=threshold, normal=normal_vec, normal_from=normal_from, force_sign=force_sign, time=time,
            method=method, regularization=regularization, max_penetration=max_penetration,
            joint_map=_joint_map(joint_map), max_bad_fraction=max_bad_fraction, min_samples=min_samples,
            force_bias=tuple(parse_vector(force_bias, 3, "--force-bias")) if force_bias else None,
            clock_offset=clock_offset, max_latency=max_latency, wrench_frame=wrench_frame, pose_frames=pose_frames,
            depth_range=_depth_range(depth_range), upper_bound=upper_bound,
        )
        # every output checked before any work (nothing is written on a failure), none may be an input
        from impact.figure_files import figure_format

        std_out = is_std(output) or is_std(plot)  # one output on stdout: the report goes to stderr
        outputs = check_outputs(file_outputs({"-o": output, "--plot": plot}, json_out), force,
                                inputs=[*logs, *robot_inputs(urdf, limits)])
        if plot is not None:
            figure_format(plot)
        missing = [str(p) for p in logs if not p.exists()]
        if missing:
            raise InputError(f"log not found: {', '.join(missing)}")
        request = TopicRequest(joint_topic, wrench_topic, pose_topic, state_topic)
        log = _read_with_progress(read_log, logs, request)
        if not json_out:
            say(f"identify {', '.join(map(str, logs))} ({log.format}, {log.messages_read} samples read)")

        def robot():
            return build_robot(urdf, tool_frame, limits, payload_mass, robot_name, f_t_ee)

        result = identify_log(log, robot, opt)
        doc = build_document(log, result, opt, name or Path(logs[0]).name.split(".")[0])
        if not json_out:
            with reports_to_stderr(std_out):
                for line in summary_lines(result):  # the result on stdout, its warnings on stderr
                    (say if line.startswith("warning:") else result_line)(line)
        from impact.identify.plot import draw

        with outputs.staged() as stage:  # all outputs or none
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
        if json_out:
            print_json(as_json(doc))
        elif output is None:
            say("(no -o given: nothing written; use -o FILE.toml or --json)")


def _read_with_progress(read_log, logs, request):
    """Read with a progress bar on stderr when the log is large."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    progress = Progress(TextColumn("reading"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
                        console=err_console, transient=True)
    state: dict[str, int] = {}

    def report(done: int, total: int) -> None:
        if total < 100_000:
            return
        if "task" not in state:
            progress.start()
            state["task"] = progress.add_task("read", total=total)
        progress.update(state["task"], completed=done)  # type: ignore[arg-type]

    try:
        return read_log(logs, request, report)
    finally:
        if "task" in state:
            progress.stop()
