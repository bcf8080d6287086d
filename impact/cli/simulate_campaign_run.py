"""`impact simulate campaign` run: the closed-loop impacts and their report.

The options and help are declared in :mod:`impact.cli.simulate_campaign`, whose command imports this module when it runs
(and not for --help: see :mod:`impact.cli.lazy`).
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

from rich.progress import BarColumn, MofNCompleteColumn, Progress, TaskID, TextColumn, TimeRemainingColumn

from impact.atomic import check_outputs, write_text_atomic
from impact.cli.bounds import MAX_CAMPAIGN_RUNS, MAX_WORKERS, at_most
from impact.cli.common import err_console, files_only, json_text, out_console, parse_vector, print_json
from impact.cli.robot_options import RobotOptions
from impact.sim.campaign import CampaignConfig, CampaignReport, SpeedMode, run_campaign
from impact.sim.planned import PlannedMaterial, planned_material


def run_campaigns(
    *, table_path: Path, runs: int, material_path: Path | None, label: str | None, materials: str, shift: float,
    mode: str, forces: str, height_min: float, height_max: float, seed: int, workers: int | None,
    strict_acceleration: bool, output: Path | None, force: bool, json_out: bool, robot: RobotOptions,
) -> None:
    """`impact simulate campaign` with the values of its options (declared in :mod:`impact.cli.simulate_campaign`)."""
    at_most("--n", runs, MAX_CAMPAIGN_RUNS, "runs", "each is a closed-loop simulation of a few seconds")
    at_most("--workers", workers, MAX_WORKERS, "processes")
    check_outputs(files_only({"-o": output}), force, inputs=[table_path, material_path, *robot.inputs()])
    robot.build()  # fail early on bad robot options
    robot_args = robot.model_kwargs()
    planned = planned_material(table_path, material_path, label)
    cfg = CampaignConfig(runs=runs, seed=seed, forces=tuple(parse_vector(forces, None, "--f-des")),
                         height_range=(height_min, height_max), materials=materials,
                         strict_acceleration=strict_acceleration, mode=SpeedMode.named(mode))
    plans = [("main", cfg)] + ([("shifted", replace(cfg, materials="shifted", shift=shift))] if shift > 0 else [])
    reports = _run(plans, robot_args, table_path, planned, workers)
    main = reports["main"].to_dict()
    if "shifted" in reports:
        main["shifted"] = reports["shifted"].to_dict()
    if output is not None:
        write_text_atomic(output, json_text(main), force)
    if json_out:
        print_json(main)
        return
    if cfg.mode is SpeedMode.MPC:
        out_console.print("MPC mode: the nominal planner at the measured posture every cycle (the table decides "
                          "the draws only)", highlight=False)
    for name, rep in reports.items():
        d = rep.to_dict()
        out_console.print(
            f"{name} ({d['materials']}{'' if name == 'main' else f' +-{shift:.0%} stiffness'}): "
            f"{d['runs']} runs, {d['violations']} with a violation; largest ratios: "
            + ", ".join(f"{k} {v:.3f}" for k, v in d["largest"].items())
            + f"; physical acceleration above its limit in {d['runs_physical_acceleration_above_limit']} runs",
            highlight=False)


def _run(plans: list[tuple[str, CampaignConfig]], robot_args: dict[str, Any], table_path: Path,
         planned: PlannedMaterial, workers: int | None) -> dict[str, CampaignReport]:
    """Each campaign of ``plans`` with a progress bar on stderr."""
    reports = {}
    columns = [TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn()]
    with Progress(*columns, console=err_console, transient=True) as bar:
        for name, c in plans:
            mode = "" if c.mode is SpeedMode.TABLE else f", {c.mode.value}"
            task = bar.add_task(f"{name} ({c.materials}{mode})", total=c.runs)

            def advance(done: int, total: int, task: TaskID = task) -> None:
                bar.update(task, completed=done)

            reports[name] = run_campaign(robot_args, table_path, planned.material, c, planned.label, workers,
                                         progress=advance)
    return reports
