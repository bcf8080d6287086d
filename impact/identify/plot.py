"""Figure of an identification: the data against the fitted plane (paper Fig. 3) and residuals."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from impact.atomic import atomic_path
from impact.figure_files import figure_format, save_figure
from impact.identify.pipeline import IdentifyResult


def draw(res: IdentifyResult, path: Path | str, force: bool = False) -> None:
    """Write a figure (PNG, PDF or SVG by the extension): left, (z, zd, f) with the plane f = k z + d zd; right,
    residuals over time. Colour keys the contact segment (one per press or impact of the log)."""
    figure_format(path)
    import matplotlib  # optional at start-up: only --plot needs it (about 0.3 s to import)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # after choosing the Agg back end, which must precede it

    data = res.data
    k, d = res.stiffness, res.damping
    step = max(1, len(data.z) // 5000)  # keep the scatter light
    z, zd, f = data.z[::step], data.zd[::step], data.f[::step]
    fig = plt.figure(figsize=(12, 5))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    points = ax.scatter(z * 1e3, zd, f, s=2, c=data.group[::step], cmap="viridis", label="contact samples")
    fig.colorbar(points, ax=ax, shrink=0.6, pad=0.12, label="contact segment (index)")
    zg, zdg = np.meshgrid(np.linspace(data.z.min(), data.z.max(), 12), np.linspace(data.zd.min(), data.zd.max(), 12))
    ax.plot_surface(zg * 1e3, zdg, k * zg + d * zdg, alpha=0.3, color="tab:red", label="fitted plane")
    ax.legend(loc="upper left", fontsize=8)
    ax.set_xlabel("z (mm)")
    ax.set_ylabel("zd (m/s)")
    ax.set_zlabel("f (N)")
    ax.set_title(f"f = k z + d zd: k = {k:.4g} N/m, d = {d:.4g} N s/m")
    ax2 = fig.add_subplot(1, 2, 2)
    resid = data.f - (k * data.z + d * data.zd)
    ax2.plot(data.t, resid, ".", ms=1.5, label="contact samples")
    ax2.legend(loc="upper right", fontsize=8)
    ax2.axhline(0.0, color="k", lw=0.8)
    ax2.set_xlabel("time (s)")
    ax2.set_ylabel("residual f - (k z + d zd) (N)")
    ax2.set_title(f"residuals: RMSE {res.stats.rmse:.3g} N, R^2 {res.stats.r2:.4f}")
    fig.tight_layout()
    with atomic_path(path, force) as tmp:
        save_figure(fig, tmp, dpi=110)
    plt.close(fig)
