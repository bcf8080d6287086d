"""`impact plan` run: the planner at one configuration, its report and figure.

The options and help are declared in :mod:`impact.cli.plan`, whose command imports this module when it runs
(and not for --help: see :mod:`impact.cli.lazy`).
"""
from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from rich.table import Table

from impact.atomic import Outputs, atomic_path, check_outputs
from impact.cli.bounds import MAX_CONSTRAINED_POINTS, MAX_HORIZON, MAX_SUBSTEPS, at_most
from impact.cli.common import (
    file_outputs,
    is_std,
    out_console,
    parse_vector,
    print_json,
    read_stdin_to,
    reports_to_stderr,
    write_stdout,
)
from impact.cli.robot_options import RobotOptions
from impact.cli.streams import say
from impact.errors import InputError
from impact.figure_files import figure_format, save_figure
from impact.material import Material, read_material
from impact.plan import Planner, PlanOptions, PlanResult, plan_robust
from impact.robot.model import RobotModel, unit


def run_plan(
    *, q: str | None, position: str | None, material: Path | None, stiffness: float | None, damping: float | None,
    max_penetration: float | None, normal: str, f_des: float, force_max: float | None, horizon: int, dt: float,
    robust: bool, solver: str, secondary: str, between: str, substeps: int, polygon: str, qd: str | None,
    json_out: bool, plot: Path | None, force: bool, robot: RobotOptions,
) -> None:
    """`impact plan` with the values of its options (declared in :mod:`impact.cli.plan`)."""
    if (q is None) == (position is None):
        raise InputError("give exactly one of --q Q1,...,Q7 (rad) or --position X,Y,Z (m)")
    _check_size(horizon, substeps, dt, between)
    mat = _material(material, stiffness, damping, max_penetration)
    if robust and material is None:
        raise InputError("--robust needs --material FILE with stiffness_ci95/damping_ci95 intervals")
    outputs = check_outputs(file_outputs({"--plot": plot}, json_out), force,
                            inputs=[None if is_std(material) else material, *robot.inputs()])
    if plot is not None:
        figure_format(plot)
    n = unit(parse_vector(normal, 3, "--normal"), "--normal")
    options = PlanOptions(horizon=horizon, dt=dt, f_des=f_des, secondary=secondary, force_max=force_max,
                          solver=solver, between_samples=between, substeps=substeps, polygon=polygon)
    model = robot.build()
    qv = _configuration(model, q, position, n)
    qdv = None if qd is None else parse_vector(qd, model.nq, "--qd")
    planner = Planner(model, options)
    nominal = planner.solve(qv, mat, normal=n, qd=qdv)
    res, label = nominal, None
    if robust:
        res, label = plan_robust(planner, qv, mat, normal=n, qd=qdv)
    pos = model.tool_position(qv)
    drawn = plot is not None and res.trajectory is not None  # an infeasible plan has nothing to draw
    if plot is not None and drawn:
        _draw(outputs, plot, res, res.material or mat, f_des)
    if json_out:
        out = {**res.to_dict(), "configuration": qv, "tool_position": pos, "normal": n}
        if robust:
            out["robust"] = {"case": label, "v_max": res.v_max, "nominal_v_max": nominal.v_max}
            out["nominal"] = nominal.to_dict()
        print_json(out)
        return
    with reports_to_stderr(is_std(plot)):
        _print_human(res, label, nominal, qv, pos)
    if drawn and not is_std(plot):
        say(f"wrote {plot}")


def _material(material: Path | None, stiffness: float | None, damping: float | None,
              max_penetration: float | None) -> Material:
    given = [v is not None for v in (stiffness, damping, max_penetration)]
    if material is not None:
        if any(given):
            raise InputError("give either --material FILE or --stiffness/--damping/--max-penetration, not both")
        if is_std(material):  # `impact identify LOG -o - | impact plan --material - ...`
            with tempfile.TemporaryDirectory(prefix="impact-stdin-") as folder:
                return read_material(read_stdin_to(".toml", Path(folder), "--material"))
        return read_material(material)
    if stiffness is None or damping is None or max_penetration is None:
        raise InputError("give a material: --material FILE, or all of --stiffness K (N/m), --damping D (N s/m) "
                         "and --max-penetration Z (m)")
    return Material("command line", float(stiffness), float(damping), float(max_penetration))


def _print_human(res: PlanResult, robust_label: str | None, nominal: PlanResult, q: np.ndarray,
                 position: np.ndarray) -> None:
    c = out_console  # the result: on stdout (`impact plan ... > plan.txt` keeps it)
    c.print(f"configuration q = [{', '.join(f'{v:.4f}' for v in q)}] rad; tool at "
            f"[{', '.join(f'{v:.4f}' for v in position)}] m")
    if not res.optimal:
        c.print(f"v_max = 0 m/s: infeasible: {res.reason}")
        return
    tr = res.trajectory
    assert tr is not None  # an optimal plan has its trajectory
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


def plot_plan(path: Path, res: PlanResult, material: Material, f_des: float, overwrite: bool) -> None:
    """Velocity, force and penetration over the horizon with their limits (like the paper's Fig. 4)."""
    # matplotlib (about 0.4 s to import) only when a figure is drawn, as impact.tables.plot and
    # impact.identify.plot do: `impact plan` without --plot never needs it
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tr = res.trajectory
    assert tr is not None  # drawn only for a plan with a trajectory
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


def _draw(outputs: Outputs, plot: Path, res: PlanResult, material: Material, f_des: float) -> None:
    """The --plot figure, to its file (staged) or to stdout."""
    if is_std(plot):
        write_stdout(lambda p: plot_plan(p, res, material, f_des, False), ".png")
    else:
        with outputs.staged() as stage:
            plot_plan(stage[plot], res, material, f_des, False)


def _check_size(horizon: int, substeps: int, dt: float, between: str) -> None:
    """The bounds on the plan's size (see impact.cli.bounds)."""
    at_most("--horizon", horizon, MAX_HORIZON, "steps", "the plan's size grows with it; a longer preview "
            "rarely changes v_max: raise --dt instead")
    at_most("--substeps", substeps, MAX_SUBSTEPS)
    at_most("--dt", dt, 1.0, "s", "the step of the plan, in seconds")
    if between in ("fine", "tighten"):
        at_most("--horizon x --substeps", horizon * substeps, MAX_CONSTRAINED_POINTS, "constrained points",
                "each one is a row of the LP")


def _configuration(model: RobotModel, q: str | None, position: str | None, n: np.ndarray) -> np.ndarray:
    """The joint angles: --q as given (checked against the limits), or inverse kinematics at --position."""
    if q is not None:
        qv: np.ndarray = model.check_configuration(parse_vector(q, model.nq, "--q"))
        return qv
    assert position is not None  # one of the two is given (checked first)
    qv = model.inverse_kinematics(parse_vector(position, 3, "--position"), n)
    return qv
