"""`impact robot learn`, `impact robot impact` and `impact robot move` on a Franka Research 3 (pylibfranka).

pylibfranka is an optional dependency (extra ``robot``): :class:`impact.franka.connection.RobotLink` imports it
when it connects, so these commands' --help and --dry-run checks before the connection work without it.

The options and help only: :mod:`impact.cli.robot_procedures_run` does the work and is imported when a command
runs, so that --help imports none of the heavy lower layers (see :mod:`impact.cli.lazy`).
"""
from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from impact.cli.robot_options import FTEEOption

HostOption = Annotated[str, typer.Option("--host", help="Robot address (FCI), e.g. 172.16.0.2 or 127.0.0.1.")]
YesOption = Annotated[bool, typer.Option("--yes-move", help="Confirm that the robot may move (required unless --dry-run).")]
DryOption = Annotated[bool, typer.Option("--dry-run", help="Only read the state and check start pose, limits and coverage; nothing moves.")]
ScaleOption = Annotated[float, typer.Option("--speed-scale", help="Factor on every speed, in (0, 1].", min=0.01, max=1.0)]
OutOption = Annotated[Path | None, typer.Option("-o", "--output", help="rosbag2/MCAP log folder to write.")]
MaxForceOption = Annotated[float, typer.Option("--max-force", help="Software limit on the contact force, N (1-200).", min=1.0,
                                                        max=200.0)]
MaxDurationOption = Annotated[float, typer.Option("--max-duration", help="Software limit on the run time, s (1-3600).", min=1.0,
                                                           max=3600.0)]
LogForceOption = Annotated[bool, typer.Option("--force", help="Overwrite the log.")]
JsonSummaryOption = Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")]
SurfaceOption = Annotated[str, typer.Option("--surface", help="X,Y,Z m: a point of the material's undeformed surface (base frame).")]
NormalOption = Annotated[str, typer.Option("--normal", help="Contact normal into the material.")]
SpeedsOption = Annotated[str, typer.Option("--speeds", help="Impact speeds, m/s (paper: 0.15-0.35).")]
AboveOption = Annotated[float, typer.Option("--above", help="Start height above the surface, m (0.01-0.5).", min=0.01,
                                                    max=0.5)]
LearnPenetrationOption = Annotated[float, typer.Option("--max-penetration", help="Software limit on the penetration, m (0.001-0.2).",
                                                               min=0.001, max=0.2)]
LearnBoxOption = Annotated[str | None, typer.Option("--box", help="Workspace box xmin,ymin,zmin,xmax,ymax,zmax, m (default: 0.3 m around the surface point, 0.6 m above).")]
TableOption = Annotated[Path, typer.Option("--table", help="Table file (built for --robot fr3 and this tool).")]
ContactOption = Annotated[str, typer.Option("--contact", help="X,Y,Z m: the point of the surface the tool is to touch.")]
LabelOption = Annotated[str | None, typer.Option("--label", help="Material label (a table of material files; needed when it holds several).")]
StiffnessOption = Annotated[float | None, typer.Option("--stiffness", help="k, N/m (continuous table).")]
DampingOption = Annotated[float | None, typer.Option("--damping", help="d, N s/m (continuous table).")]
ImpactPenetrationOption = Annotated[float | None, typer.Option("--max-penetration", help="z_max, m (a table with a max_penetration axis; elsewhere only the table's own value is accepted).")]
FDesOption = Annotated[float, typer.Option("--f-des", help="Force to regulate after the contact, N.", min=0.5)]
BoxOption = Annotated[str | None, typer.Option("--box", help="Workspace box xmin,ymin,zmin,xmax,ymax,zmax, m.")]
MoveTableOption = Annotated[Path | None, typer.Option("--table", help="Move to this table's posture at --position.")]
PositionOption = Annotated[str | None, typer.Option("--position", help="X,Y,Z m: tool position (with --table).")]
QOption = Annotated[str | None, typer.Option("--q", help="Q1,...,Q7 rad: joint angles to move to (instead of --table).")]
SpeedOption = Annotated[float, typer.Option("--speed", help="Peak joint speed of the move, rad/s.", min=0.01, max=1.0)]


def learn(
    host: HostOption, surface: SurfaceOption, output: OutOption = None, normal: NormalOption = "0,0,-1",
    speeds: SpeedsOption = "0.15,0.25,0.35", above: AboveOption = 0.05,
    max_penetration: LearnPenetrationOption = 0.03, max_force: MaxForceOption = 60.0,
    max_duration: MaxDurationOption = 60.0, box: LearnBoxOption = None, speed_scale: ScaleOption = 1.0,
    yes_move: YesOption = False, dry_run: DryOption = False, force: LogForceOption = False,
    f_t_ee: FTEEOption = None, json_out: JsonSummaryOption = False,
) -> None:
    """The learning procedure (paper Sec. VI): above the object, a slow sinusoidal penetration, impacts."""
    from impact.cli.robot_procedures_run import run_learn  # heavy (NumPy, Pinocchio, the loop): not for --help

    run_learn(host=host, surface=surface, output=output, normal=normal, speeds=speeds, above=above,
        max_penetration=max_penetration, max_force=max_force, max_duration=max_duration, box=box,
        speed_scale=speed_scale, yes_move=yes_move, dry_run=dry_run, force=force, f_t_ee=f_t_ee, json_out=json_out)


def impact(
    host: HostOption, table: TableOption, contact: ContactOption, output: OutOption = None, label: LabelOption = None,
    stiffness: StiffnessOption = None, damping: DampingOption = None,
    max_penetration: ImpactPenetrationOption = None, f_des: FDesOption = 10.0, max_force: MaxForceOption = 80.0,
    max_duration: MaxDurationOption = 20.0, box: BoxOption = None, speed_scale: ScaleOption = 1.0,
    yes_move: YesOption = False, dry_run: DryOption = False, force: LogForceOption = False,
    f_t_ee: FTEEOption = None, json_out: JsonSummaryOption = False,
) -> None:
    """The Fig. 4 experiment: approach along n at the table's speed, touch, regulate the force, retreat."""
    from impact.cli.robot_procedures_run import run_impact  # heavy (NumPy, Pinocchio, the loop): not for --help

    run_impact(host=host, table=table, contact=contact, output=output, label=label, stiffness=stiffness,
        damping=damping, max_penetration=max_penetration, f_des=f_des, max_force=max_force, max_duration=max_duration,
        box=box, speed_scale=speed_scale, yes_move=yes_move, dry_run=dry_run, force=force, f_t_ee=f_t_ee,
        json_out=json_out)


def move(
    host: HostOption, table: MoveTableOption = None, position: PositionOption = None, q: QOption = None,
    speed: SpeedOption = 0.4, speed_scale: ScaleOption = 1.0, yes_move: YesOption = False,
    dry_run: DryOption = False, f_t_ee: FTEEOption = None, json_out: JsonSummaryOption = False,
) -> None:
    """A joint-space move (minimum jerk, torque control), e.g. to a table's posture above the contact."""
    from impact.cli.robot_procedures_run import run_move  # heavy (NumPy, Pinocchio, the loop): not for --help

    run_move(host=host, table=table, position=position, q=q, speed=speed, speed_scale=speed_scale, yes_move=yes_move,
        dry_run=dry_run, f_t_ee=f_t_ee, json_out=json_out)


def register(parent: typer.Typer) -> None:
    """Add `learn`, `impact` and `move` to ``parent`` (the `robot` group)."""
    parent.command("learn")(learn)
    parent.command("impact")(impact)
    parent.command("move")(move)
