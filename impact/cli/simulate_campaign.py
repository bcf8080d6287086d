"""`impact simulate campaign`: N closed-loop impacts at the table's speed; the largest ratio to every limit.

The options and help only: :mod:`impact.cli.simulate_campaign_run` does the work and is imported when the command runs,
so that --help imports none of the heavy lower layers (see :mod:`impact.cli.lazy`).
"""
from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from impact.cli.bounds import MAX_CAMPAIGN_RUNS, MAX_WORKERS
from impact.cli.options import LabelOption, StrictAccelerationOption
from impact.cli.robot_options import RobotOptions, with_robot_options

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
ModeOption = Annotated[str, typer.Option(
    "--mode", help="Speed limit of every run: 'table' (the table where it accepts the measured posture, the planner "
    "at the measured posture where it refuses it) or 'mpc' (the nominal planner at the measured posture every 1 ms "
    "cycle, as `simulate impact` without a table; the same drawn cases and seeds, the table only decides the "
    "draws). The report says which (JSON: `mode`, \"table\" or \"mpc\").")]
ForcesOption = Annotated[str, typer.Option(
    "--f-des", help="Desired contact forces f_des to cycle through, N (comma-separated).")]
HeightMinOption = Annotated[float, typer.Option("--height-min", help="Lowest start height above the contact, m.",
                                                min=0.01, max=2.0)]
HeightMaxOption = Annotated[float, typer.Option("--height-max", help="Highest start height above the contact, m.",
                                                min=0.01, max=2.0)]
SeedOption = Annotated[int, typer.Option("--seed", help="Seed of the draws (and of each run's sensor noise), >= 0.",
                                         min=0)]
WorkersOption = Annotated[int | None, typer.Option("--workers", help=f"Processes (default: all cores; at most "
                                                   f"{MAX_WORKERS}).", show_default=False, min=1)]
OutputOption = Annotated[Path | None, typer.Option("-o", "--output", help="Also write the full JSON report here.",
                                                   show_default=False)]
ForceOption = Annotated[bool, typer.Option("--force", help="Overwrite an existing --output.")]
JsonOption = Annotated[bool, typer.Option("--json", help="Print the report as JSON on stdout: `mode`, `runs`, "
                                          "`violations` and the largest ratio to each limit at its top level.")]


@with_robot_options
def campaign_command(
    table_path: TableOption, runs: RunsOption = 200, material_path: MaterialOption = None, label: LabelOption = None,
    materials: MaterialsOption = "interval", shift: ShiftOption = 0.2, mode: ModeOption = "table",
    forces: ForcesOption = "20,40,60", height_min: HeightMinOption = 0.15, height_max: HeightMaxOption = 0.46,
    seed: SeedOption = 0, workers: WorkersOption = None, strict_acceleration: StrictAccelerationOption = False,
    output: OutputOption = None, force: ForceOption = False, json_out: JsonOption = False, *, robot: RobotOptions,
) -> None:
    """Safety campaign: N closed-loop impacts at the table's speed; the largest ratio to every limit.

    Random contact points inside the table's box, start heights in [--height-min, --height-max] m (starts whose approach the table does not cover are redrawn), true materials inside the 95 % intervals (or nominal), desired forces cycling through --f-des.

    Reports, over all runs, the largest ratio of joint velocity, acceleration, torque and torque rate to their limits and of the penetration to z_max, and the number of runs with any violation; then the same with the true stiffness --shift stiffer or softer than planned. With --mode mpc the same cases run with the planner solved at the measured posture every cycle instead of the table. See docs/closed-loop.md.
    """
    from impact.cli.simulate_campaign_run import run_campaigns  # heavy (NumPy, Pinocchio, the planner): not for --help

    run_campaigns(table_path=table_path, runs=runs, material_path=material_path, label=label, materials=materials,
        shift=shift, mode=mode, forces=forces, height_min=height_min, height_max=height_max, seed=seed,
        workers=workers, strict_acceleration=strict_acceleration, output=output, force=force, json_out=json_out, robot=robot)


def register(parent: typer.Typer) -> None:
    """Add `campaign` to ``parent`` (the `simulate` group)."""
    parent.command("campaign")(campaign_command)
