"""`impact logs ...`: the group of log inspection commands (like `ros2 bag info` or `mcap info`)."""
from __future__ import annotations

import typer

from impact.cli.lazy import Lazy, lazy_group

COMMANDS = (
    Lazy("info", "impact.cli.logs_info", "Print the topics (or table streams), message types, counts, time range "
         "and rates (Hz) of a log."),
)


def register(parent: typer.Typer) -> None:
    """Add the `logs` group to ``parent``."""
    group = typer.Typer(cls=lazy_group(*COMMANDS), no_args_is_help=True,
                        help="Inspect robot logs: rosbag2 folders, ROS 1 bags, MCAP, CSV, Parquet.")
    parent.add_typer(group, name="logs")
