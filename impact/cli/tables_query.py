"""`impact tables inspect` and `impact tables lookup`: a table's header, and one query through the runtime reader.

The options and help only: :mod:`impact.cli.tables_query_run` does the work and is imported when the command runs,
so that --help imports none of the heavy lower layers (see :mod:`impact.cli.lazy`).
"""
from __future__ import annotations

from typing import Annotated

import typer

from impact.cli.options import JsonTextOption, TableArg

PositionOption = Annotated[str | None, typer.Option(
    "--position", help="Tool position X,Y,Z in m (base frame), for tables over positions.", show_default=False)]
QOption = Annotated[str | None, typer.Option(
    "--q", help="Measured joint angles Q1,...,Q7 in rad: the query of a joint-space table, and for every table "
    "the posture to check against the table's certified posture tolerance (with --position for a position "
    "table). Without --q a position-table answer holds only at the table's own node postures.", show_default=False)]
MaterialOption = Annotated[str | None, typer.Option(
    "--material", help="Material name (a label of the table's material axis).", show_default=False)]
StiffnessOption = Annotated[float | None, typer.Option("--stiffness", help="k, N/m (continuous material axes).",
                                                       show_default=False)]
DampingOption = Annotated[float | None, typer.Option("--damping", help="d, N s/m (continuous material axes).",
                                                     show_default=False)]
MaxPenetrationOption = Annotated[float | None, typer.Option(
    "--max-penetration", help="z_max, m (continuous material axes).", show_default=False)]


def inspect(table_file: TableArg, json_out: JsonTextOption = False) -> None:
    """Print a table's header: axes, channels, margin, checksum, metadata, and a summary of its values."""
    from impact.cli.tables_query_run import run_inspect  # heavy (NumPy, the table reader): on a run, not for --help

    run_inspect(table_file=table_file, json_out=json_out)


def lookup(table_file: TableArg, position: PositionOption = None, q: QOption = None, material: MaterialOption = None,
           stiffness: StiffnessOption = None, damping: DampingOption = None,
           max_penetration: MaxPenetrationOption = None, json_out: JsonTextOption = False) -> None:
    """Answer one query through the runtime reader: the safe pre-impact velocity (m/s) and its status.

    A query outside the grid, a material outside the table's range or a
    non-finite value gives 0 with a status that is not ok; never an extrapolation.
    With --q the lookup is posture-checked: joint angles outside the table's
    certified posture tolerance give status posture_mismatch (a table built
    before posture certification: posture_unavailable).
    """
    from impact.cli.tables_query_run import run_lookup  # heavy (NumPy, the table reader): on a run, not for --help

    run_lookup(table_file=table_file, position=position, q=q, material=material, stiffness=stiffness, damping=damping,
        max_penetration=max_penetration, json_out=json_out)


def register(parent: typer.Typer) -> None:
    """Add `inspect` and `lookup` to ``parent`` (the `tables` group)."""
    parent.command()(inspect)
    parent.command()(lookup)
