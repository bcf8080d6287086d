"""`impact simulate ...`: the group; each command is in its own module (logs, info, impact, campaign)."""
from __future__ import annotations

import typer

from impact.cli.lazy import Lazy, lazy_group

COMMANDS = (
    Lazy("logs", "impact.cli.simulate_logs", "Simulate the paper's learning procedure and write it as a log."),
    Lazy("info", "impact.cli.simulate_info", "Deprecated: use `impact logs info LOG` (same output). Prints a log's "
         "topics, types, counts, time range and rates."),
    Lazy("impact", "impact.cli.simulate_impact", "The paper's Fig. 4 experiment: approach at the maximum safe speed, "
         "impact, regulate the force."),
    Lazy("campaign", "impact.cli.simulate_campaign", "Safety campaign: N closed-loop impacts at the table's speed; "
         "the largest ratio to every limit."),
)


def register(parent: typer.Typer) -> None:
    """Add the `simulate` group to ``parent``."""
    group = typer.Typer(cls=lazy_group(*COMMANDS), no_args_is_help=True, help="Physics simulation of the Panda "
                        "against a Kelvin-Voigt material: logs, impacts, campaigns.")
    parent.add_typer(group, name="simulate")
