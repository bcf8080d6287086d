"""`impact tables export`: the nodes as CSV, Parquet or NumPy .npz (the certified margin applied and stated)."""
from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from impact.atomic import check_outputs
from impact.cli.common import file_outputs, is_std, print_json, write_stdout
from impact.cli.options import ForceFileOption, JsonTextOption, TableArg
from impact.cli.streams import say
from impact.errors import InputError

CsvOption = Annotated[Path | None, typer.Option("--csv", help="Write one row per node as CSV (- : stdout).",
                                                show_default=False)]
ParquetOption = Annotated[Path | None, typer.Option(
    "--parquet", help="Write one row per node as Parquet, with the margin, spec and provenance in its "
    "metadata (- : stdout).", show_default=False)]
NpzOption = Annotated[Path | None, typer.Option(
    "--npz", help="Write one array per column as NumPy .npz, with the same metadata (- : stdout).",
    show_default=False)]


def export(table_file: TableArg, csv: CsvOption = None, parquet: ParquetOption = None, npz: NpzOption = None,
           force: ForceFileOption = False, json_out: JsonTextOption = False) -> None:
    """Export the nodes (axis coordinates, every channel, code names) for analysis in pandas or NumPy.

    The column v_safe_lookup_m_per_s is what the runtime lookup answers at each node: the certified margin
    applied (node value less the margin, never below 0; 0 where the status is not ok). Parquet and .npz also
    carry the margin, the grid spec and the provenance (input digests, package versions) as impact.* metadata.
    """
    from impact.tables.export import export_table  # heavy (NumPy, pandas, pyarrow): on a run, not for --help
    from impact.tables.reader import Table  # heavy (NumPy): on a run, not for --help

    given = {fmt: path for fmt, path in (("csv", csv), ("parquet", parquet), ("npz", npz)) if path is not None}
    if len(given) != 1:
        raise InputError("give exactly one of --csv OUT, --parquet OUT or --npz OUT")
    (fmt, out), = given.items()
    outputs = check_outputs(file_outputs({f"--{fmt}": out}, json_out), force, inputs=[table_file])
    if is_std(out):
        rows = write_stdout(lambda p: export_table(table_file, p, fmt), f".{fmt}")
    else:
        with outputs.staged() as stage:
            rows = export_table(table_file, stage[out], fmt)
    if json_out:
        print_json({"output": str(out), "format": fmt, "rows": rows, "margin_m_per_s": Table.open(table_file).margin})
    elif not is_std(out):
        say(f"wrote {out}: {rows} rows")


def register(parent: typer.Typer) -> None:
    """Add `export` to ``parent`` (the `tables` group)."""
    parent.command()(export)
