"""`impact simulate impact` run: the Fig. 4 experiment in closed loop and its outputs.

The options and help are declared in :mod:`impact.cli.simulate_impact`, whose command imports this module when it runs
(and not for --help: see :mod:`impact.cli.lazy`).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from impact.atomic import Outputs, check_outputs
from impact.cli.bounds import MAX_SIM_DURATION, at_most
from impact.cli.common import err_console, files_only, out_console, parse_vector, print_json
from impact.cli.robot_options import RobotOptions
from impact.errors import InputError
from impact.figure_files import figure_format
from impact.logs.writers import FORMATS
from impact.robot.model import RobotModel
from impact.sim.figures import fig4
from impact.sim.impact_experiment import ImpactResult, ImpactSetup, prepare_impact, run_prepared
from impact.sim.planned import planned_material
from impact.sim.recording import signals_table, write_run_log


def run_impact(
    *, table_path: Path | None, material_path: Path | None, label: str | None, contact: str, height: float, normal: str,
    f_des: float, true_stiffness: float | None, true_damping: float | None, stiffness_scale: float, baseline: bool,
    baseline_speed: float | None, accel_fraction: float, replan_every: int, duration: float, settle: float, seed: int,
    no_noise: bool, strict_acceleration: bool, log: Path | None, log_format: str, signals: Path | None,
    plot: Path | None, force: bool, json_out: bool, robot: RobotOptions,
) -> None:
    """`impact simulate impact` with the values of its options (declared in :mod:`impact.cli.simulate_impact`)."""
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
