"""Velocity maps: the table's safe speed over the workspace, one panel per slice."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure  # the object-oriented API: no pyplot, no global backend to select

from impact.atomic import atomic_path
from impact.errors import TableError
from impact.figure_files import figure_format, save_figure
from impact.tables.format import AxisKind, Status
from impact.tables.reader import Table


def _layout(table: Table, material: str | None) -> tuple[list[int], int | None, dict[int, int]]:
    """The two mapped axes, the slicing axis (a third regular axis, if any) and the node index of every other axis.

    Other axes are fixed at the chosen material (discrete axes) or their middle node (regular ones).
    """
    regular = [i for i, a in enumerate(table.axes) if a.kind == AxisKind.REGULAR]
    if len(regular) < 2:
        raise TableError(f"{table.source}: a velocity map needs two continuous axes")
    mapped, rest = regular[:2], regular[2:]
    sliced = rest[0] if rest else None
    discrete = [i for i, a in enumerate(table.axes) if a.kind == AxisKind.DISCRETE]
    if material is not None and not discrete:
        raise TableError(f"{table.source}: the table has no discrete material axis; --material does not apply")
    fixed = {}
    for i, a in enumerate(table.axes):
        if i in mapped or i == sliced:
            continue
        if a.kind == AxisKind.DISCRETE:
            fixed[i] = table.label_index(i, material) if material is not None else 0
        else:
            fixed[i] = a.count // 2
    return mapped, sliced, fixed


def plot_table(path: Path | str, out: Path | str, channel: str = "v_safe", material: str | None = None,
               max_slices: int = 6, force: bool = False) -> Path:
    """Heat maps of ``channel`` over the first two continuous axes, one panel per node of the third (PNG, PDF or
    SVG by the extension of ``out``); the colour bar keys the channel's value and unit."""
    figure_format(out, "-o")
    table = Table.open(path)
    axes = table.axes
    mapped, sliced, fixed = _layout(table, material)
    order = mapped + ([sliced] if sliced is not None else [])
    index = tuple(fixed[i] if i in fixed else slice(None) for i in range(len(axes)))
    kept = [i for i in range(len(axes)) if i not in fixed]  # the axes left after indexing, in table order
    values = np.moveaxis(np.asarray(table.channel(channel), dtype=float)[index], [kept.index(i) for i in order],
                         list(range(len(order))))
    status = np.moveaxis(np.asarray(table.channel("status"))[index], [kept.index(i) for i in order],
                         list(range(len(order))))
    if values.ndim == 2:
        values, status = values[:, :, None], status[:, :, None]
    third = axes[sliced] if sliced is not None else None
    n3 = values.shape[2]
    picks = np.unique(np.linspace(0, n3 - 1, min(n3, max_slices)).round().astype(int))
    ncols = min(3, len(picks))
    nrows = int(np.ceil(len(picks) / ncols))
    fig = Figure(figsize=(4.2 * ncols, 3.6 * nrows), layout="constrained")
    grid = fig.subplots(nrows, ncols, squeeze=False)
    ok_values = values[status == Status.OK]
    vmax = float(ok_values.max()) if ok_values.size else 1.0
    a0, a1 = axes[mapped[0]], axes[mapped[1]]
    extent = (a0.min, a0.max, a1.min, a1.max)
    image = None
    for panel, k in zip(grid.flat, picks, strict=False):
        v = np.where(status[:, :, k] == Status.OK, values[:, :, k], np.nan)
        image = panel.imshow(v.T, origin="lower", extent=extent, aspect="auto", vmin=0.0, vmax=max(vmax, 1e-9),
                             cmap="viridis", interpolation="bilinear")
        bad = status[:, :, k] != Status.OK
        if np.any(bad):
            xs, ys = np.meshgrid(a0.nodes(), a1.nodes(), indexing="ij")
            panel.scatter(xs[bad], ys[bad], marker="x", color="red", s=12, label="not ok")
            panel.legend(loc="upper right", fontsize=7)
        panel.set_title(f"{third.name} = {third.nodes()[k]:.4g} {third.unit}" if third is not None else "")
        panel.set_xlabel(f"{a0.name} ({a0.unit})")
        panel.set_ylabel(f"{a1.name} ({a1.unit})")
    for panel in list(grid.flat)[len(picks):]:
        panel.axis("off")
    unit = next((c.unit for c in table.channels if c.name == channel), "")
    if image is not None:  # always: there is at least one panel
        fig.colorbar(image, ax=grid, label=f"{channel} ({unit})")
    parts = []
    for i, j in fixed.items():
        a = axes[i]
        parts.append(f"{a.name} = {a.labels[j]}" if a.kind == AxisKind.DISCRETE else f"{a.name} = {a.nodes()[j]:.6g} {a.unit}")
    label = ", ".join(parts)
    fig.suptitle(f"{Path(table.source).name}: {channel}" + (f" ({label})" if label else ""))
    out = Path(out)
    with atomic_path(out, force) as tmp:
        save_figure(fig, tmp, dpi=110, option="-o")
    return out
