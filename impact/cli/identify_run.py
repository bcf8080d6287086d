"""`impact identify` run: read the logs, fit k and d, write the material.

The options and help are declared in :mod:`impact.cli.identify`, whose command imports this module when it runs
(and not for --help: see :mod:`impact.cli.lazy`).
"""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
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
from impact.cli.robot_options import RobotOptions
from impact.cli.streams import result_line, say
from impact.errors import InputError
from impact.figure_files import figure_format
from impact.identify.kinds import ForceSign, Method, NormalFrom, PoseFrames, TimeChoice
from impact.identify.pipeline import IdentifyOptions, IdentifyResult, identify_log
from impact.identify.plot import draw
from impact.identify.readers import TopicRequest, read_log
from impact.identify.report import as_json, build_document, summary_lines
from impact.identify.streams import LogData
from impact.material import MaterialDocument, write_material
from impact.robot.model import unit

CHOICES = {"--method": ("auto", "joints", "pose", "torques"), "--force-sign": ("auto", "on-material", "on-robot"),
           "--time": ("auto", "header", "log"), "--pose-frames": ("auto", "as-labelled", "swapped")}


def run_identify(
    *, logs: list[Path], output: Path | None, force: bool, json_out: bool, plot: Path | None, name: str | None,
    max_penetration: float | None, joint_topic: str | None, wrench_topic: str | None, pose_topic: str | None,
    state_topic: str | None, method: str, threshold: float, normal: str, force_sign: str, force_bias: str | None,
    time: str, clock_offset: float | None, max_latency: float, wrench_frame: str, pose_frames: str,
    depth_range: str | None, upper_bound: bool, joint_map: str | None, regularization: float, min_samples: int,
    max_bad_fraction: float, robot: RobotOptions,
) -> None:
    """`impact identify` with the values of its options (declared in :mod:`impact.cli.identify`)."""
    given = {"--method": method, "--force-sign": force_sign, "--time": time, "--pose-frames": pose_frames}
    for flag, value in given.items():
        if value not in CHOICES[flag]:
            raise InputError(f"{flag} {value!r}: choose one of {', '.join(CHOICES[flag])}")
    normal_vec, normal_from = _normal(normal)
    opt = IdentifyOptions(
        threshold=threshold, normal=normal_vec, normal_from=normal_from, force_sign=ForceSign(force_sign),
        time=TimeChoice(time), method=None if method == "auto" else Method(method), regularization=regularization, max_penetration=max_penetration,
        joint_map=_joint_map(joint_map), max_bad_fraction=max_bad_fraction, min_samples=min_samples,
        force_bias=tuple(parse_vector(force_bias, 3, "--force-bias")) if force_bias else None,
        clock_offset=clock_offset, max_latency=max_latency, wrench_frame=wrench_frame, pose_frames=PoseFrames(pose_frames),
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
        for warning in log.warnings:
            say(f"warning: {warning}")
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


def _normal(text: str) -> tuple[tuple[float, float, float] | None, NormalFrom]:
    """--normal as (the given normal or None, what estimates it: force or motion)."""
    if text in ("auto", "force"):
        return None, NormalFrom.FORCE
    if text == "motion":
        return None, NormalFrom.MOTION
    x, y, z = parse_vector(text, 3, "--normal")
    unit(np.array([x, y, z]), "--normal")  # a zero vector is refused now, not after reading the log
    return (x, y, z), NormalFrom.FORCE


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
