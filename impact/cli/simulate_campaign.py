"""`impact simulate campaign`: N closed-loop impacts at the table's speed; the largest ratio to every limit."""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TaskID, TextColumn, TimeRemainingColumn

from impact.atomic import check_outputs, write_text_atomic
from impact.cli.bounds import MAX_CAMPAIGN_RUNS, MAX_WORKERS, at_most
from impact.cli.common import err_console, files_only, json_text, out_console, parse_vector, print_json
from impact.cli.options import LabelOption, StrictAccelerationOption
from impact.cli.robot_options import RobotOptions, with_robot_options
from impact.sim.campaign import CampaignConfig, CampaignReport, run_campaign
from impact.sim.planned import PlannedMaterial, planned_material

TableOption = Annotated[Path, typer.Option("--table", help="Safe-velocity table; contact points are drawn inside "
                                           "its position box and the speed is looked up in it every cycle.",
                                           show_default=False)]
RunsOption = Annotated[int, typer.Option("--n", help=f"Number of runs (per report; at most {MAX_CAMPAIGN_RUNS}).",
                                         min=1)]
MaterialOption = Annotated[Path | None, typer.Option(
    "--material", help="Planned material file (default: the table's material --label).", show_default=False)]
MaterialsOption = Annotated[str, typer.Option(
    "--materials", help="True materials: 'interval' (uniform inside the 95 % intervals of k and d) or "
    "'nominal' (the planned one).")]
ShiftOption = Annotated[float, typer.Option("--shift", help="Second report with the true stiffness this much "
                                            "stiffer/softer than planned (0.2 = 20 %); 0 skips it.", min=0.0,
                                            max=0.9)]
ForcesOption = Annotated[str, typer.Option(
    "--f-des", help="Desired contact forces f_des to cycle through, N (comma-separated).")]
HeightMinOption = Annotated[float, typer.Option("--height-min", help="Lowest start height above the contact, m.",
                                                min=0.01)]
HeightMaxOption = Annotated[float, typer.Option("--height-max", help="Highest start height above the contact, m.",
                                                min=0.01)]
SeedOption = Annotated[int, typer.Option("--seed", help="Seed of the draws (and of each run's sensor noise).")]
WorkersOption = Annotated[int | None, typer.Option("--workers", help=f"Processes (default: all cores; at most "
                                                   f"{MAX_WORKERS}).", show_default=False, min=1)]
OutputOption = Annotated[Path | None, typer.Option("-o", "--output", help="Also write the full JSON report here.",
                                                   show_default=False)]
ForceOption = Annotated[bool, typer.Option("--force", help="Overwrite an existing --output.")]
JsonOption = Annotated[bool, typer.Option("--json", help="Print the report as JSON on stdout: `runs`, "
                                          "`violations` and the largest ratio to each limit at its top level.")]


@with_robot_options
def campaign_command(
    table_path: TableOption, runs: RunsOption = 200, material_path: MaterialOption = None, label: LabelOption = None,
    materials: MaterialsOption = "interval", shift: ShiftOption = 0.2, forces: ForcesOption = "20,40,60",
    height_min: HeightMinOption = 0.15, height_max: HeightMaxOption = 0.46, seed: SeedOption = 0,
    workers: WorkersOption = None, strict_acceleration: StrictAccelerationOption = False,
    output: OutputOption = None, force: ForceOption = False, json_out: JsonOption = False, *, robot: RobotOptions,
) -> None:
    """Safety campaign: N closed-loop impacts at the table's speed; the largest ratio to every limit.

    Random contact points inside the table's box, start heights in [--height-min, --height-max] m (starts whose approach the table does not cover are redrawn), true materials inside the 95 % intervals (or nominal), desired forces cycling through --f-des.

    Reports, over all runs, the largest ratio of joint velocity, acceleration, torque and torque rate to their limits and of the penetration to z_max, and the number of runs with any violation; then the same with the true stiffness --shift stiffer or softer than planned. See docs/closed-loop.md.
    """
    at_most("--n", runs, MAX_CAMPAIGN_RUNS, "runs", "each is a closed-loop simulation of a few seconds")
    at_most("--workers", workers, MAX_WORKERS, "processes")
    check_outputs(files_only({"-o": output}), force, inputs=[table_path, material_path, *robot.inputs()])
    robot.build()  # fail early on bad robot options
    robot_args = robot.model_kwargs()
    planned = planned_material(table_path, material_path, label)
    cfg = CampaignConfig(runs=runs, seed=seed, forces=tuple(parse_vector(forces, None, "--f-des")),
                         height_range=(height_min, height_max), materials=materials,
                         strict_acceleration=strict_acceleration)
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
    for name, rep in reports.items():
        d = rep.to_dict()
        out_console.print(
            f"{name} ({d['materials']}{'' if name == 'main' else f' +-{shift:.0%} stiffness'}): "
            f"{d['runs']} runs, {d['violations']} with a violation; largest ratios: "
            + ", ".join(f"{k} {v:.3f}" for k, v in d["largest"].items())
            + f"; physical acceleration above its limit in {d['runs_physical_acceleration_above_limit']} runs",
            highlight=False)


def register(parent: typer.Typer) -> None:
    """Add `campaign` to ``parent`` (the `simulate` group)."""
    parent.command("campaign")(campaign_command)


def _run(plans: list[tuple[str, CampaignConfig]], robot_args: dict[str, Any], table_path: Path,
         planned: PlannedMaterial, workers: int | None) -> dict[str, CampaignReport]:
    """Each campaign of ``plans`` with a progress bar on stderr."""
    reports = {}
    columns = [TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn()]
    with Progress(*columns, console=err_console, transient=True) as bar:
        for name, c in plans:
            task = bar.add_task(f"{name} ({c.materials})", total=c.runs)

            def advance(done: int, total: int, task: TaskID = task) -> None:
                bar.update(task, completed=done)

            reports[name] = run_campaign(robot_args, table_path, planned.material, c, planned.label, workers,
                                         progress=advance)
    return reports
