"""`impact simulate logs` run: the learning procedure simulated and written as a log.

The options and help are declared in :mod:`impact.cli.simulate_logs`, whose command imports this module when it runs
(and not for --help: see :mod:`impact.cli.lazy`).
"""
from __future__ import annotations

from pathlib import Path

from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

from impact.atomic import check_outputs
from impact.cli.bounds import MAX_LOG_DURATION, MAX_REPETITIONS, at_most
from impact.cli.common import err_console, files_only, parse_vector, print_json
from impact.cli.robot_options import RobotOptions
from impact.errors import InputError
from impact.logs.writers import FORMATS, WriteSummary, write_log
from impact.sim.learning import ProcedureConfig, SimulatedLog, simulate_learning
from impact.sim.pairs import contact_pair
from impact.sim.sensors import BASE_FRAME, SensorConfig


def run_logs(
    *, output: Path, pair: str, fmt: str, stiffness: float | None, damping: float | None, max_penetration: float | None,
    seed: int, force_noise: float, force_bias: str, clock_offset: float, encoder_noise: float, velocity_noise: float,
    torque_noise: float, external_torque_noise: float, joint_rate: float, force_rate: float, pose_rate: float,
    wrench_frame: str, duration: float | None, repetitions: int, surface: str, normal: str, target_force: float,
    csv_digits: int, no_pose: bool, no_external_torques: bool, force: bool, json_out: bool, robot: RobotOptions,
) -> None:
    """`impact simulate logs` with the values of its options (declared in :mod:`impact.cli.simulate_logs`)."""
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
    bias = parse_vector(force_bias, 3, "--force-bias")
    at_most("--force-bias", float(abs(bias).max()), 1000.0, "N", "per axis")
    sensors = SensorConfig(
        joint_rate_hz=joint_rate, force_rate_hz=force_rate, pose_rate_hz=pose_rate,
        encoder_noise_rad=encoder_noise, velocity_noise_rad_s=velocity_noise, joint_torque_noise_nm=torque_noise,
        external_torque_noise_nm=external_torque_noise, force_noise_n=force_noise,
        force_bias_n=tuple(bias), clock_offset_s=clock_offset,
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
