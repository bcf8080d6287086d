"""`impact tables plot`: velocity maps over the workspace (PNG, PDF or SVG by the extension)."""
from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from impact.atomic import check_outputs
from impact.cli.common import file_outputs, is_std, print_json, write_stdout
from impact.cli.options import ForceFileOption, JsonTextOption, TableArg
from impact.cli.streams import say
from impact.errors import TableError
from impact.figure_files import figure_format

OutputOption = Annotated[Path, typer.Option("-o", "--output", help="Figure to write: PNG, PDF or SVG by the "
                                            "extension; - writes a PNG to stdout.", show_default=False)]
ChannelOption = Annotated[str, typer.Option("--channel", help="Channel to draw (v_safe, v_max, effective_mass).")]
MaterialOption = Annotated[str | None, typer.Option("--material", help="Material label to draw (default: the first).",
                                                    show_default=False)]


def plot(table_file: TableArg, output: OutputOption, channel: ChannelOption = "v_safe",
         material: MaterialOption = None, force: ForceFileOption = False, json_out: JsonTextOption = False) -> None:
    """Draw velocity maps over the workspace: one heat map over the first two axes per slice of the third."""
    from impact.tables.plot import plot_table  # heavy (NumPy, matplotlib): on a run, not for --help

    if channel in ("binding", "status"):
        raise TableError(f"--channel {channel} holds codes; draw v_safe, v_max or effective_mass")
    outputs = check_outputs(file_outputs({"-o": output}, json_out), force, inputs=[table_file])
    fmt = figure_format(output, "-o")
    if is_std(output):
        write_stdout(lambda p: plot_table(table_file, p, channel=channel, material=material), ".png")
    else:
        with outputs.staged() as stage:
            plot_table(table_file, stage[output], channel=channel, material=material)
    if json_out:
        print_json({"output": str(output), "format": fmt, "channel": channel, "material": material})
    elif not is_std(output):
        say(f"wrote {output}")


def register(parent: typer.Typer) -> None:
    """Add `plot` to ``parent`` (the `tables` group)."""
    parent.command()(plot)
