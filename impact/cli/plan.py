"""`impact plan`: the maximum robot-safe pre-impact velocity at one configuration."""
from __future__ import annotations

from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from impact.cli.bounds import MAX_CONSTRAINED_POINTS, MAX_HORIZON, MAX_SUBSTEPS, at_most
from impact.cli.common import (
    FTEEOption,
    LimitsOption,
    PayloadOption,
    RobotOption,
    ToolFrameOption,
    UrdfOption,
    build_robot,
    file_outputs,
    is_std,
    out_console,
    parse_vector,
    print_json,
    read_stdin_to,
    reports_to_stderr,
    robot_inputs,
    say,
    write_stdout,
)
from impact.errors import InputError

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


def _material(material: Path | None, stiffness: float | None, damping: float | None, max_penetration: float | None):
    from impact.material import Material, read_material

    given = [v is not None for v in (stiffness, damping, max_penetration)]
    if material is not None:
        if any(given):
            raise InputError("give either --material FILE or --stiffness/--damping/--max-penetration, not both")
        if is_std(material):  # `impact identify LOG -o - | impact plan --material - ...`
            import tempfile

            with tempfile.TemporaryDirectory(prefix="impact-stdin-") as folder:
                return read_material(read_stdin_to(".toml", Path(folder)))
        return read_material(material)
    if not all(given):
        raise InputError("give a material: --material FILE, or all of --stiffness K (N/m), --damping D (N s/m) "
                         "and --max-penetration Z (m)")
    return Material("command line", float(stiffness), float(damping), float(max_penetration))


def _print_human(res, robust_label: str | None, nominal, q: np.ndarray, position: np.ndarray) -> None:
    from rich.table import Table

    c = out_console  # the result: on stdout (`impact plan ... > plan.txt` keeps it)
    c.print(f"configuration q = [{', '.join(f'{v:.4f}' for v in q)}] rad; tool at "
            f"[{', '.join(f'{v:.4f}' for v in position)}] m")
    if not res.optimal:
        c.print(f"v_max = 0 m/s: infeasible: {res.reason}")
        return
    c.print(f"maximum safe pre-impact velocity v_max = {res.v_max:.4f} m/s")
    if robust_label is not None:
        c.print(f"  robust over the 95 % box, binding case: {robust_label}; nominal v_max = {nominal.v_max:.4f} m/s")
    c.print(f"  binding limit: {res.binding_detail} ({res.binding.name.lower()})")
    c.print(f"  effective mass m = {res.effective_mass:.4f} kg; velocity bounds zd in "
            f"[{res.velocity_bounds[0]:.4f}, {res.velocity_bounds[1]:.4f}] m/s")
    poly = res.polygon
    c.print(f"  acceleration/force polygon ({poly.method}, {poly.n_edges} edges; {res.n_inequalities} inequalities "
            f"in eq. 15), vertices (zdd m/s^2, f N):")
    for v in poly.vertices:
        c.print(f"    ({v[0]:10.4f}, {v[1]:10.4f})")
    tr = res.trajectory
    table = Table(title="planned penetration", show_edge=False)
    for col in ("t (s)", "z (mm)", "zd (m/s)", "zdd (m/s^2)", "f (N)"):
        table.add_column(col, justify="right")
    for i in range(tr.t.size):
        zdd = f"{tr.zdd[i]:.3f}" if i < tr.zdd.size else ""
        f = f"{tr.f[i]:.2f}" if i < tr.f.size else ""
        table.add_row(f"{tr.t[i]:.3f}", f"{tr.z[i] * 1e3:.3f}", f"{tr.zd[i]:.4f}", zdd, f)
    c.print(table)
    if res.between is not None:
        b = res.between
        state = "kept" if b.safe else f"largest excess: {b.worst} by {b.worst_relative * 100:.2f} %"
        c.print(f"  between samples (continuous time): {state}")


def plot_plan(path: Path, res, material, f_des: float, overwrite: bool) -> None:
    """Velocity, force and penetration over the horizon with their limits (like the paper's Fig. 4)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from impact.atomic import atomic_path
    from impact.figure_files import save_figure

    tr = res.trajectory
    fig, axes = plt.subplots(3, 1, figsize=(7, 7.5), sharex=True)
    b = res.between
    lo, hi = res.velocity_bounds
    ax = axes[0]
    if b is not None:
        ax.plot(b.t, b.zd, color="tab:blue", lw=1, alpha=0.6, label="continuous (hold)")
    ax.plot(tr.t, tr.zd, "o-", color="tab:blue", ms=3, label="planned zd_i")
    ax.axhline(hi, color="k", ls="--", lw=1, label=f"zd_max = {hi:.2f} m/s")
    ax.axhline(res.v_max, color="tab:red", ls=":", lw=1, label=f"v_max = {res.v_max:.3f} m/s")
    ax.set_ylabel("velocity zd (m/s)")
    ax.legend(fontsize=8, loc="upper right")
    ax = axes[1]
    tf = tr.t[:-1]
    if b is not None:
        ax.plot(b.t, b.f, color="tab:green", lw=1, alpha=0.6, label="continuous (hold)")
    ax.plot(tf, tr.f, "o-", color="tab:green", ms=3, label="planned f_i")
    ax.axhline(f_des, color="tab:green", ls=":", lw=1, label=f"f_des = {f_des:g} N")
    fmax = float(np.max(res.polygon.vertices[:, 1])) if res.polygon.vertices.size else None
    if fmax is not None:
        ax.axhline(fmax, color="k", ls="--", lw=1, label=f"polygon f max = {fmax:.0f} N")
    ax.set_ylabel("force f (N)")
    ax.legend(fontsize=8, loc="lower right")
    ax = axes[2]
    if b is not None:
        ax.plot(b.t, b.z * 1e3, color="tab:purple", lw=1, alpha=0.6, label="continuous (hold)")
    ax.plot(tr.t, tr.z * 1e3, "o-", color="tab:purple", ms=3, label="planned z_i")
    ax.axhline(material.max_penetration * 1e3, color="k", ls="--", lw=1,
               label=f"z_max = {material.max_penetration * 1e3:.1f} mm")
    ax.set_ylabel("penetration z (mm)")
    ax.set_xlabel("time after contact (s)")
    ax.legend(fontsize=8, loc="lower right")
    fig.suptitle(f"{material.name}: k = {material.stiffness:g} N/m, d = {material.damping:g} N s/m; "
                 f"binding: {res.binding_detail}", fontsize=9)
    fig.tight_layout()
    with atomic_path(path, overwrite) as tmp:
        save_figure(fig, tmp, dpi=120)
    plt.close(fig)


def register(app: typer.Typer) -> None:
    """Add the `plan` command to the application."""

    @app.command("plan", help=HELP, no_args_is_help=True)
    def plan(
        q: Annotated[str | None, typer.Option("--q", help="Joint angles Q1,...,Q7, rad.", show_default=False)] = None,
        position: Annotated[str | None, typer.Option(
            "--position", help="Tool position X,Y,Z in the base frame, m (inverse kinematics, tool axis along n).",
            show_default=False)] = None,
        material: Annotated[Path | None, typer.Option("--material", help="Material file (TOML) from `impact identify`; - reads it from stdin.",
                                                      show_default=False)] = None,
        stiffness: Annotated[float | None, typer.Option("--stiffness", help="Stiffness k, N/m (> 0).",
                                                        show_default=False)] = None,
        damping: Annotated[float | None, typer.Option("--damping", help="Damping d, N s/m (>= 0).",
                                                      show_default=False)] = None,
        max_penetration: Annotated[float | None, typer.Option(
            "--max-penetration", help="Allowed penetration z_max, m (>= 0).", show_default=False)] = None,
        normal: Annotated[str, typer.Option("--normal", help="Contact normal into the material, x,y,z (unit or not).")
                          ] = "0,0,-1",
        f_des: Annotated[float, typer.Option("--f-des", help="Desired contact force f_des of the secondary QP, N.",
                                             min=0.0)] = 60.0,
        force_max: Annotated[float | None, typer.Option("--force-max", help="Upper bound on the contact force, N.",
                                                        min=0.0, show_default=False)] = None,
        horizon: Annotated[int, typer.Option("--horizon", help=f"Preview steps h (at most {MAX_HORIZON}).", min=1)] = 20,
        dt: Annotated[float, typer.Option("--dt", help="Sample time of the plan, s (at most 1).", min=1e-5)] = 0.025,
        robust: Annotated[bool, typer.Option("--robust", help="Plan over the 95 % interval box of the material file; "
                                             "report the smallest velocity.")] = False,
        solver: Annotated[str, typer.Option("--solver", help="LP/QP back end: daqp, piqp or highs.")] = "daqp",
        secondary: Annotated[str, typer.Option(
            "--secondary", help="Secondary objective: force (sum (f_des - f_i)^2), effort (sum u_i^2) or none.")
        ] = "force",
        between: Annotated[str, typer.Option(
            "--between-samples", help="off, report (check the plan between samples), fine (also constrain "
            "--substeps points per step: safe between samples) or tighten (shrink bounds by the excess).")] = "report",
        substeps: Annotated[int, typer.Option(
            "--substeps", help=f"Points per step for --between-samples fine/tighten (at most {MAX_SUBSTEPS}, and "
            f"--horizon x --substeps at most {MAX_CONSTRAINED_POINTS}).", min=1)] = 10,
        polygon: Annotated[str, typer.Option("--polygon", help="direct (exact, from the joint rows) or bretl-lall "
                                             "(iterative projection by LPs).")] = "direct",
        qd: Annotated[str | None, typer.Option("--qd", help="Current joint velocities, rad/s (default 0).",
                                               show_default=False)] = None,
        json_out: Annotated[bool, typer.Option("--json", help="Print one JSON object on stdout.")] = False,
        plot: Annotated[Path | None, typer.Option("--plot", help="Draw velocity, force and penetration to a "
                                                  "figure: PNG, PDF or SVG by the extension; - writes a PNG to stdout.",
                                                  show_default=False)] = None,
        force: Annotated[bool, typer.Option("--force", help="Overwrite an existing --plot file.")] = False,
        urdf: UrdfOption = None,
        tool_frame: ToolFrameOption = None,
        limits: LimitsOption = None,
        payload_mass: PayloadOption = 0.0,
        robot_name: RobotOption = "panda",
        f_t_ee: FTEEOption = None,
    ) -> None:
        from impact.atomic import check_outputs
        from impact.plan import Planner, PlanOptions, plan_robust
        from impact.robot.model import unit

        if (q is None) == (position is None):
            raise InputError("give exactly one of --q Q1,...,Q7 (rad) or --position X,Y,Z (m)")
        at_most("--horizon", horizon, MAX_HORIZON, "steps", "the plan's size grows with it; a longer preview "
                "rarely changes v_max: raise --dt instead")
        at_most("--substeps", substeps, MAX_SUBSTEPS)
        at_most("--dt", dt, 1.0, "s", "the step of the plan, in seconds")
        if between in ("fine", "tighten"):
            at_most("--horizon x --substeps", horizon * substeps, MAX_CONSTRAINED_POINTS, "constrained points",
                    "each one is a row of the LP")
        mat = _material(material, stiffness, damping, max_penetration)
        if robust and material is None:
            raise InputError("--robust needs --material FILE with stiffness_ci95/damping_ci95 intervals")
        from impact.figure_files import figure_format

        outputs = check_outputs(file_outputs({"--plot": plot}, json_out), force,
                                inputs=[None if is_std(material) else material, *robot_inputs(urdf, limits)])
        if plot is not None:
            figure_format(plot)
        n = unit(parse_vector(normal, 3, "--normal"), "--normal")
        options = PlanOptions(horizon=horizon, dt=dt, f_des=f_des, secondary=secondary, force_max=force_max,
                              solver=solver, between_samples=between, substeps=substeps, polygon=polygon)
        robot = build_robot(urdf, tool_frame, limits, payload_mass, robot_name, f_t_ee)
        if q is not None:
            qv = robot.check_configuration(parse_vector(q, robot.nq, "--q"))
        else:
            qv = robot.inverse_kinematics(parse_vector(position, 3, "--position"), n)
        qdv = None if qd is None else parse_vector(qd, robot.nq, "--qd")
        planner = Planner(robot, options)
        nominal = planner.solve(qv, mat, normal=n, qd=qdv)
        res, label = nominal, None
        if robust:
            res, label = plan_robust(planner, qv, mat, normal=n, qd=qdv)
        pos = robot.tool_position(qv)
        if plot is not None and res.trajectory is not None:
            if is_std(plot):
                write_stdout(lambda p: plot_plan(p, res, res.material or mat, f_des, False), ".png")
            else:
                with outputs.staged() as stage:
                    plot_plan(stage[plot], res, res.material or mat, f_des, False)
        if json_out:
            out = res.to_dict()
            out["configuration"] = qv
            out["tool_position"] = pos
            out["normal"] = n
            if robust:
                out["robust"] = {"case": label, "v_max": res.v_max, "nominal_v_max": nominal.v_max}
                out["nominal"] = nominal.to_dict()
            print_json(out)
        else:
            with reports_to_stderr(is_std(plot)):
                _print_human(res, label, nominal, qv, pos)
            if plot is not None and res.trajectory is not None and not is_std(plot):
                say(f"wrote {plot}")
