"""`impact robot ...`: the group of procedures on a Franka Research 3 (commands in impact.cli.robot_procedures)."""
from __future__ import annotations

import typer

from impact.cli.lazy import Lazy, lazy_group

HELP = (
    "Drive a Franka Research 3 through pylibfranka (extra: pip install 'impact\\[robot]'): the learning procedure "
    "that records a penetration log, and the paper's Fig. 4 impact at the table's speed. Nothing moves without "
    "--yes-move; --dry-run only reads the state and checks. Torque control with a Cartesian impedance law, hard "
    "software limits every cycle, the robot stopped and the log written on any abnormal end. See docs/robot.md.")

COMMANDS = (
    Lazy("learn", "impact.cli.robot_procedures", "The learning procedure (paper Sec. VI): above the object, a slow "
         "sinusoidal penetration, impacts."),
    Lazy("impact", "impact.cli.robot_procedures", "The Fig. 4 experiment: approach along n at the table's speed, "
         "touch, regulate the force, retreat."),
    Lazy("move", "impact.cli.robot_procedures", "A joint-space move (minimum jerk, torque control), e.g. to a "
         "table's posture above the contact."),
)


def register(parent: typer.Typer) -> None:
    """Add the `robot` group to ``parent``."""
    parent.add_typer(typer.Typer(cls=lazy_group(*COMMANDS), help=HELP, no_args_is_help=True), name="robot")
