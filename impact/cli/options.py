"""Options and arguments that several commands declare alike, each declared once (typer ``Annotated`` aliases).

The robot options are in :mod:`impact.cli.robot_options`; options of one command are declared in its module.
"""
from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

JsonOption = Annotated[bool, typer.Option("--json", help="Print one JSON object on stdout.")]
JsonTextOption = Annotated[bool, typer.Option("--json", help="Print one JSON object on stdout instead of text.")]
JsonSummaryOption = Annotated[bool, typer.Option("--json", help="Print a JSON summary on stdout.")]
ForceFileOption = Annotated[bool, typer.Option("--force", help="Overwrite an existing output file.")]

TableArg = Annotated[Path, typer.Argument(help="Table file written by `impact tables build`.", show_default=False)]
LogArg = Annotated[Path, typer.Argument(help="A log: rosbag2 folder (or its metadata.yaml), .bag, .mcap, .csv, "
                                        ".parquet.", show_default=False)]

BaseNormalOption = Annotated[str, typer.Option("--normal", help="Contact normal into the material, base frame.")]
LabelOption = Annotated[str | None, typer.Option("--label", help="Material label on the table's material axis.",
                                                 show_default=False)]
StrictAccelerationOption = Annotated[bool, typer.Option(
    "--strict-acceleration", help="Count the arm's physical joint acceleration above its limit as a violation too "
    "(default: the commanded acceleration is checked, as Franka defines its limits; the physical one is reported).")]
