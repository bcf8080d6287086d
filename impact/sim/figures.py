"""A figure like the paper's Fig. 4 for one closed-loop impact (and its baseline)."""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from impact.atomic import atomic_path
from impact.figure_files import figure_format, save_figure
from impact.plan.result import PlanResult
from impact.robot.limits import JointLimits
from impact.sim.experiment import ImpactRun

if TYPE_CHECKING:  # matplotlib is loaded only when a figure is drawn
    from matplotlib.axes import Axes


def _ratios(values: np.ndarray, limit: np.ndarray) -> np.ndarray:
    ratios: np.ndarray = np.abs(values) / np.asarray(limit, dtype=float)[None, :]
    return ratios


def fig4(run: ImpactRun, path: Path | str, limits: JointLimits, baseline: ImpactRun | None = None,
         plan: PlanResult | None = None, title: str = "", force: bool = False) -> Path:
    """Draw ``run`` (and ``baseline``, dashed) to ``path`` (PNG/PDF/SVG by suffix), atomically.

    Panels: tool speed along n with the safe speed looked up every cycle; contact
    force with its reference; penetration with z_max; each joint's velocity,
    commanded and physical acceleration, torque and torque rate as a fraction of
    its limit; effective mass along n. ``plan`` (a PlanResult at the contact)
    overlays the planned penetration from the detection instant.
    """
    import matplotlib  # heavy, needed only to draw: loaded on the first figure

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # after the backend is chosen (and heavy: loaded only to draw)

    path = Path(path)
    figure_format(path)
    fig, axes = plt.subplots(4, 2, figsize=(12, 12), sharex=True)
    ax = axes.ravel()
    _velocity_panel(ax[0], run, baseline)
    _force_panel(ax[1], run, baseline)
    _penetration_panel(ax[2], run, baseline, plan)
    _limit_panels(ax[3:7], run, limits, plt.cm.tab10(np.arange(run.q.shape[1])))
    _mass_panel(ax[7], run)
    for a in ax:
        _mark_contacts(a, run, baseline)
        a.grid(alpha=0.3)
    for a in axes[-1]:
        a.set_xlabel("time (s)")
    fig.suptitle(title or "Closed-loop impact at the maximum safe velocity (Pinocchio dynamics, 1 kHz)")
    fig.tight_layout()
    with atomic_path(path, force) as tmp:
        save_figure(fig, tmp, dpi=110)
    plt.close(fig)
    return path


def _mark_contacts(a: Axes, run: ImpactRun, baseline: ImpactRun | None) -> None:
    """Dotted vertical lines at the detected contacts (grey: this run, cyan: the baseline)."""
    if run.contact_time is not None:
        a.axvline(run.contact_time, color="0.5", lw=0.8, ls=":")
    if baseline is not None and baseline.contact_time is not None:
        a.axvline(baseline.contact_time, color="c", lw=0.8, ls=":")


def _velocity_panel(a: Axes, run: ImpactRun, baseline: ImpactRun | None) -> None:
    a.plot(run.t, run.zd, "k", lw=1.5, label="tool speed along n")
    a.plot(run.t, run.v_limit, color="tab:blue", lw=1.2, label="max safe pre-impact speed (looked up)")
    if baseline is not None:
        a.plot(baseline.t, baseline.zd, "c--", lw=1.2, label="baseline (guarded, fixed speed)")
    v, t = run.pre_impact_velocity, run.touch_time
    if v is not None and t is not None:  # both come from the same first sample inside the material
        a.plot([t], [v], "ro", ms=4, label=f"impact {v:.3f} m/s at {t:.3f} s")
    a.set_ylabel("m/s")
    a.legend(fontsize=7, loc="lower left")
    a.set_title("velocity along n")


def _force_panel(a: Axes, run: ImpactRun, baseline: ImpactRun | None) -> None:
    a.plot(run.t, run.f_true, "k", lw=1.5, label="contact force (true)")
    a.plot(run.t, run.f_meas, color="0.6", lw=0.6, label="measured")
    a.plot(run.t, run.f_ref, "g", lw=1.2, label="force reference")
    if baseline is not None:
        a.plot(baseline.t, baseline.f_true, "c--", lw=1.0, label="baseline")
    a.set_ylabel("N")
    a.legend(fontsize=7)
    a.set_title("contact force")


def _penetration_panel(a: Axes, run: ImpactRun, baseline: ImpactRun | None, plan: PlanResult | None) -> None:
    a.plot(run.t, np.maximum(run.z, 0.0) * 1e3, "k", lw=1.5, label="penetration z (true)")
    a.axhline(run.max_penetration * 1e3, color="r", lw=1.0, ls="--", label="allowed z_max")
    tc = run.contact_time
    if plan is not None and plan.trajectory is not None and tc is not None:
        tr = plan.trajectory
        a.plot(tc + tr.t, tr.z * 1e3, "o:", color="tab:orange", ms=3, lw=1.0, label="planned at contact")
    if baseline is not None:
        a.plot(baseline.t, np.maximum(baseline.z, 0.0) * 1e3, "c--", lw=1.0, label="baseline")
    a.set_ylabel("mm")
    a.legend(fontsize=7)
    a.set_title("penetration")


def _limit_panels(ax: Sequence[Axes], run: ImpactRun, limits: JointLimits, colors: np.ndarray) -> None:
    """Each joint's velocity, commanded and physical acceleration and torque as a fraction of its limit."""
    panels = [(_ratios(run.qd, limits.qd_max), "joint velocity / limit"),
              (_ratios(run.qdd_cmd, limits.qdd_max), "commanded joint acceleration / limit"),
              (_ratios(run.qdd, limits.qdd_max), "physical joint acceleration / limit"),
              (_ratios(run.tau_sent, limits.tau_max), "joint torque / limit")]
    for a, (ratios, name) in zip(ax, panels):
        for j in range(ratios.shape[1]):
            a.plot(run.t, ratios[:, j], color=colors[j], lw=1.0, label=f"joint {j + 1}")
        a.axhline(1.0, color="r", lw=1.0, ls="--")
        a.set_title(name)
        a.set_ylabel("|value| / limit (1)")
        a.set_ylim(0.0, max(1.1, float(np.nanmax(ratios)) * 1.05))
    ax[0].legend(fontsize=7, ncol=4)


def _mass_panel(a: Axes, run: ImpactRun) -> None:
    a.plot(run.t, run.effective_mass, "k", lw=1.5)
    a.set_title(f"effective mass along n (range {np.min(run.effective_mass):.2f} to "
                f"{np.max(run.effective_mass):.2f} kg)")
    a.set_ylabel("kg")
