"""A figure like the paper's Fig. 4 for one closed-loop impact (and its baseline)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from impact.atomic import atomic_path
from impact.figure_files import figure_format, save_figure
from impact.sim.experiment import ImpactRun


def _ratios(values: np.ndarray, limit: np.ndarray) -> np.ndarray:
    return np.abs(values) / np.asarray(limit, dtype=float)[None, :]


def fig4(run: ImpactRun, path: Path | str, limits, baseline: ImpactRun | None = None,
         plan=None, title: str = "", force: bool = False) -> Path:
    """Draw ``run`` (and ``baseline``, dashed) to ``path`` (PNG/PDF/SVG by suffix), atomically.

    Panels: tool speed along n with the safe speed looked up every cycle; contact
    force with its reference; penetration with z_max; each joint's velocity,
    commanded and physical acceleration, torque and torque rate as a fraction of
    its limit; effective mass along n. ``plan`` (a PlanResult at the contact)
    overlays the planned penetration from the detection instant.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    figure_format(path)
    fig, axes = plt.subplots(4, 2, figsize=(12, 12), sharex=True)
    ax = axes.ravel()
    t = run.t
    tc = run.contact_time
    colors = plt.cm.tab10(np.arange(run.q.shape[1]))

    def mark(a) -> None:
        if tc is not None:
            a.axvline(tc, color="0.5", lw=0.8, ls=":")
        if baseline is not None and baseline.contact_time is not None:
            a.axvline(baseline.contact_time, color="c", lw=0.8, ls=":")

    a = ax[0]
    a.plot(t, run.zd, "k", lw=1.5, label="tool speed along n")
    a.plot(t, run.v_limit, color="tab:blue", lw=1.2, label="max safe pre-impact speed (looked up)")
    if baseline is not None:
        a.plot(baseline.t, baseline.zd, "c--", lw=1.2, label="baseline (guarded, fixed speed)")
    if run.pre_impact_velocity is not None:
        a.plot([run.touch_time], [run.pre_impact_velocity], "ro", ms=4,
               label=f"impact {run.pre_impact_velocity:.3f} m/s at {run.touch_time:.3f} s")
    a.set_ylabel("m/s")
    a.legend(fontsize=7, loc="lower left")
    a.set_title("velocity along n")

    a = ax[1]
    a.plot(t, run.f_true, "k", lw=1.5, label="contact force (true)")
    a.plot(t, run.f_meas, color="0.6", lw=0.6, label="measured")
    a.plot(t, run.f_ref, "g", lw=1.2, label="force reference")
    if baseline is not None:
        a.plot(baseline.t, baseline.f_true, "c--", lw=1.0, label="baseline")
    a.set_ylabel("N")
    a.legend(fontsize=7)
    a.set_title("contact force")

    a = ax[2]
    a.plot(t, np.maximum(run.z, 0.0) * 1e3, "k", lw=1.5, label="penetration z (true)")
    a.axhline(run.max_penetration * 1e3, color="r", lw=1.0, ls="--", label="allowed z_max")
    if plan is not None and plan.trajectory is not None and tc is not None:
        tr = plan.trajectory
        a.plot(tc + tr.t, tr.z * 1e3, "o:", color="tab:orange", ms=3, lw=1.0, label="planned at contact")
    if baseline is not None:
        a.plot(baseline.t, np.maximum(baseline.z, 0.0) * 1e3, "c--", lw=1.0, label="baseline")
    a.set_ylabel("mm")
    a.legend(fontsize=7)
    a.set_title("penetration")

    panels = [(ax[3], _ratios(run.qd, limits.qd_max), "joint velocity / limit"),
              (ax[4], _ratios(run.qdd_cmd, limits.qdd_max), "commanded joint acceleration / limit"),
              (ax[5], _ratios(run.qdd, limits.qdd_max), "physical joint acceleration / limit"),
              (ax[6], _ratios(run.tau_sent, limits.tau_max), "joint torque / limit")]
    for a, ratios, name in panels:
        for j in range(ratios.shape[1]):
            a.plot(t, ratios[:, j], color=colors[j], lw=1.0, label=f"joint {j + 1}")
        a.axhline(1.0, color="r", lw=1.0, ls="--")
        a.set_title(name)
        a.set_ylabel("|value| / limit (1)")
        a.set_ylim(0.0, max(1.1, float(np.nanmax(ratios)) * 1.05))
    ax[3].legend(fontsize=7, ncol=4)

    a = ax[7]
    a.plot(t, run.effective_mass, "k", lw=1.5)
    a.set_title(f"effective mass along n (range {np.min(run.effective_mass):.2f} to "
                f"{np.max(run.effective_mass):.2f} kg)")
    a.set_ylabel("kg")
    for a in ax:
        mark(a)
        a.grid(alpha=0.3)
    for a in axes[-1]:
        a.set_xlabel("time (s)")
    fig.suptitle(title or "Closed-loop impact at the maximum safe velocity (Pinocchio dynamics, 1 kHz)")
    fig.tight_layout()
    with atomic_path(path, force) as tmp:
        save_figure(fig, tmp, dpi=110)
    plt.close(fig)
    return path
