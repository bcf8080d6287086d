"""`impact plan`: the maximum robot-safe pre-impact velocity at one configuration.

The options and help only: :mod:`impact.cli.plan_run` does the work and is imported when the command runs,
so that --help imports none of the heavy lower layers (see :mod:`impact.cli.lazy`).
"""
from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from impact.cli.bounds import MAX_CONSTRAINED_POINTS, MAX_HORIZON, MAX_SUBSTEPS
from impact.cli.options import JsonOption
from impact.cli.robot_options import RobotOptions, with_robot_options

HELP = (
    "Plan the largest pre-impact velocity (m/s) at which the tool can hit a soft material along the normal n and "
    "still stop within the allowed penetration without exceeding any joint limit (paper Secs. III-IV).\n\n"
    "The robot's joint velocity, acceleration and torque limits are mapped to the contact direction at the "
    "configuration (--q, rad, or --position, m, solved by inverse kinematics): velocity bounds (eq. 10) and an "
    "acceleration/force polygon (eqs. 12-13). Then the penetration plan of eq. 15 over --horizon steps of --dt s "
    "maximises the velocity at contact (an LP) and, keeping that optimum, brings the force to --f-des N (a QP).\n\n"
    "The material is a file written by `impact identify` (--material) or given as --stiffness k (N/m), --damping "
    "d (N s/m) and --max-penetration z_max (m). --robust plans against the nominal point and the corners and "
    "centre of the file's 95 % intervals and reports the smallest velocity (never above the nominal one). An infeasible problem prints v_max = 0 and the reason (exit 0). "
    "Details: docs/plan.md."
)
QOption = Annotated[str | None, typer.Option("--q", help="Joint angles Q1,...,Q7, rad.", show_default=False)]
PositionOption = Annotated[str | None, typer.Option(
    "--position", help="Tool position X,Y,Z in the base frame, m (inverse kinematics, tool axis along n).",
    show_default=False)]
MaterialOption = Annotated[Path | None, typer.Option(
    "--material", help="Material file (TOML) from `impact identify`; - reads it from stdin.", show_default=False)]
StiffnessOption = Annotated[float | None, typer.Option("--stiffness", help="Stiffness k, N/m (> 0).",
                                                       show_default=False)]
DampingOption = Annotated[float | None, typer.Option("--damping", help="Damping d, N s/m (>= 0).",
                                                     show_default=False)]
MaxPenetrationOption = Annotated[float | None, typer.Option(
    "--max-penetration", help="Allowed penetration z_max, m (>= 0).", show_default=False)]
NormalOption = Annotated[str, typer.Option("--normal", help="Contact normal into the material, x,y,z (unit or not).")]
FDesOption = Annotated[float, typer.Option("--f-des", help="Desired contact force f_des of the secondary QP, N.",
                                           min=0.0)]
ForceMaxOption = Annotated[float | None, typer.Option("--force-max", help="Upper bound on the contact force, N.",
                                                      min=0.0, show_default=False)]
HorizonOption = Annotated[int, typer.Option("--horizon", help=f"Preview steps h (at most {MAX_HORIZON}).", min=1)]
DtOption = Annotated[float, typer.Option("--dt", help="Sample time of the plan, s (at most 1).", min=1e-5)]
RobustOption = Annotated[bool, typer.Option("--robust", help="Plan over the 95 % interval box of the material file; "
                                            "report the smallest velocity.")]
SolverOption = Annotated[str, typer.Option("--solver", help="LP/QP back end: daqp, piqp or highs.")]
SecondaryOption = Annotated[str, typer.Option(
    "--secondary", help="Secondary objective: force (sum (f_des - f_i)^2), effort (sum u_i^2) or none.")]
BetweenOption = Annotated[str, typer.Option(
    "--between-samples", help="off, report (check the plan between samples), fine (also constrain "
    "--substeps points per step: safe between samples) or tighten (shrink bounds by the excess).")]
SubstepsOption = Annotated[int, typer.Option(
    "--substeps", help=f"Points per step for --between-samples fine/tighten (at most {MAX_SUBSTEPS}, and "
    f"--horizon x --substeps at most {MAX_CONSTRAINED_POINTS}).", min=1)]
PolygonOption = Annotated[str, typer.Option("--polygon", help="direct (exact, from the joint rows) or bretl-lall "
                                            "(iterative projection by LPs).")]
QdOption = Annotated[str | None, typer.Option("--qd", help="Current joint velocities, rad/s (default 0).",
                                              show_default=False)]
PlotOption = Annotated[Path | None, typer.Option("--plot", help="Draw velocity, force and penetration to a "
                                                 "figure: PNG, PDF or SVG by the extension; - writes a PNG to stdout.",
                                                 show_default=False)]
ForceOption = Annotated[bool, typer.Option("--force", help="Overwrite an existing --plot file.")]


@with_robot_options
def plan(
    q: QOption = None, position: PositionOption = None, material: MaterialOption = None,
    stiffness: StiffnessOption = None, damping: DampingOption = None, max_penetration: MaxPenetrationOption = None,
    normal: NormalOption = "0,0,-1", f_des: FDesOption = 60.0, force_max: ForceMaxOption = None,
    horizon: HorizonOption = 20, dt: DtOption = 0.025, robust: RobustOption = False, solver: SolverOption = "daqp",
    secondary: SecondaryOption = "force", between: BetweenOption = "report", substeps: SubstepsOption = 10,
    polygon: PolygonOption = "direct", qd: QdOption = None, json_out: JsonOption = False, plot: PlotOption = None,
    force: ForceOption = False, *, robot: RobotOptions,
) -> None:
    from impact.cli.plan_run import run_plan  # heavy (NumPy, Pinocchio, the planner): on a run, not for --help

    run_plan(q=q, position=position, material=material, stiffness=stiffness, damping=damping,
        max_penetration=max_penetration, normal=normal, f_des=f_des, force_max=force_max, horizon=horizon, dt=dt,
        robust=robust, solver=solver, secondary=secondary, between=between, substeps=substeps, polygon=polygon, qd=qd,
        json_out=json_out, plot=plot, force=force, robot=robot)


def register(parent: typer.Typer) -> None:
    """Add `plan` to ``parent`` (the application)."""
    parent.command("plan", help=HELP, no_args_is_help=True)(plan)
