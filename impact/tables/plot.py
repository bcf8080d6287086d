"""Velocity maps: the table's safe speed over the workspace, one panel per slice."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from impact.atomic import atomic_path
from impact.errors import TableError
from impact.tables.format import AxisKind, Status
from impact.tables.reader import Table


def _fixed_index(table: Table, material: str | None) -> dict[int, int]:
    """Node index of every axis that is not drawn: the chosen material, else the first label / middle node."""
    fixed = {}
    for i, a in enumerate(table.axes[3:], start=3):
        if a.kind == AxisKind.DISCRETE and material is not None:
            fixed[i] = table.label_index(i, material)
        else:
            fixed[i] = 0 if a.kind == AxisKind.DISCRETE else a.count // 2
    if material is not None and not any(a.kind == AxisKind.DISCRETE for a in table.axes[3:]):
        raise TableError(f"{table.source}: the table has no discrete material axis; --material does not apply")
    return fixed


def plot_table(path: Path | str, out: Path | str, channel: str = "v_safe", material: str | None = None,
               max_slices: int = 6, force: bool = False) -> Path:
    """Heat maps of ``channel`` over the first two axes, one panel per node of the third (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    table = Table.open(path)
    axes = table.axes
    if len(axes) < 2 or axes[0].kind != AxisKind.REGULAR or axes[1].kind != AxisKind.REGULAR:
        raise TableError(f"{table.source}: a velocity map needs two continuous axes first")
    values = np.asarray(table.channel(channel), dtype=float)
    status = np.asarray(table.channel("status"))
    fixed = _fixed_index(table, material)
    index = [slice(None), slice(None)] + ([slice(None)] if len(axes) > 2 else [])
    index += [fixed[i] for i in range(3, len(axes))]
    values, status = values[tuple(index)], status[tuple(index)]
    if values.ndim == 2:
        values, status = values[:, :, None], status[:, :, None]
    third = axes[2] if len(axes) > 2 else None
    n3 = values.shape[2]
    picks = np.unique(np.linspace(0, n3 - 1, min(n3, max_slices)).round().astype(int))
    ncols = min(3, len(picks))
    nrows = int(np.ceil(len(picks) / ncols))
    fig, grid = plt.subplots(nrows, ncols, figsize=(4.2 * ncols, 3.6 * nrows), squeeze=False,
                             constrained_layout=True)
    vmax = float(np.nanmax(values)) if np.any(np.isfinite(values)) else 1.0
    a0, a1 = axes[0], axes[1]
    extent = (a0.min, a0.max, a1.min, a1.max)
    image = None
    for panel, k in zip(grid.flat, picks, strict=False):
        v = np.where(status[:, :, k] == Status.OK, values[:, :, k], np.nan)
        image = panel.imshow(v.T, origin="lower", extent=extent, aspect="auto", vmin=0.0, vmax=vmax,
                             cmap="viridis", interpolation="bilinear")
        bad = status[:, :, k] != Status.OK
        if np.any(bad):
            xs, ys = np.meshgrid(a0.nodes(), a1.nodes(), indexing="ij")
            panel.scatter(xs[bad], ys[bad], marker="x", color="red", s=12, label="not ok")
            panel.legend(loc="upper right", fontsize=7)
        title = f"{third.name} = {third.nodes()[k]:.3g} {third.unit}" if third is not None else ""
        panel.set_title(title)
        panel.set_xlabel(f"{a0.name} ({a0.unit})")
        panel.set_ylabel(f"{a1.name} ({a1.unit})")
    for panel in list(grid.flat)[len(picks):]:
        panel.axis("off")
    unit = next((c.unit for c in table.channels if c.name == channel), "")
    fig.colorbar(image, ax=grid, label=f"{channel} ({unit})")
    parts = []
    for i, j in fixed.items():
        a = axes[i]
        parts.append(f"{a.name} = {a.labels[j]}" if a.kind == AxisKind.DISCRETE else f"{a.name} = {a.nodes()[j]:.6g} {a.unit}")
    label = ", ".join(parts)
    fig.suptitle(f"{Path(table.source).name}: {channel}" + (f" ({label})" if label else ""))
    out = Path(out)
    with atomic_path(out, force, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return out
