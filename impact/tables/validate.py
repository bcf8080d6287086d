"""The rules every table obeys: the writer and both readers enforce the same ones (TableError names the first)."""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from impact.errors import TableError
from impact.tables.axis import Axis, AxisKind
from impact.tables.layout import (
    MAX_AXES,
    MAX_COUNT,
    MAX_MARGIN,
    NODE_STATUSES,
    REQUIRED_CHANNELS,
    STANDARD_CHANNELS,
    Channel,
    DType,
    Status,
)


def check_axis(axis: Axis, where: str) -> None:
    """An axis's name, count, bounds and labels."""
    if not axis.name:
        raise TableError(f"{where}: an axis has an empty name")
    if not 1 <= axis.count <= MAX_COUNT:
        raise TableError(f"{where}: axis {axis.name!r} has {axis.count} nodes; it needs 1 to {MAX_COUNT}")
    if axis.kind == AxisKind.REGULAR:
        _check_regular(axis, where)
    elif axis.kind == AxisKind.DISCRETE:
        if len(axis.labels) != axis.count:
            raise TableError(f"{where}: discrete axis {axis.name!r} has {len(axis.labels)} labels "
                             f"for {axis.count} nodes")
        if axis.min != 0.0 or axis.max != float(axis.count - 1):
            raise TableError(f"{where}: discrete axis {axis.name!r} must span 0..{axis.count - 1}")
    else:  # pragma: no cover - enum guards it
        raise TableError(f"{where}: axis {axis.name!r} has an unknown kind {axis.kind}")


def _check_regular(axis: Axis, where: str) -> None:
    if not (math.isfinite(axis.min) and math.isfinite(axis.max)):
        raise TableError(f"{where}: axis {axis.name!r} has a bound that is not finite")
    if axis.count == 1 and axis.min != axis.max:
        raise TableError(f"{where}: axis {axis.name!r} has 1 node but min {axis.min} != max {axis.max}")
    if axis.count >= 2 and not axis.min < axis.max:
        raise TableError(f"{where}: axis {axis.name!r} needs min < max, got [{axis.min}, {axis.max}]")
    if axis.count >= 2 and not math.isfinite(axis.max - axis.min):
        raise TableError(f"{where}: axis {axis.name!r} spans [{axis.min}, {axis.max}], whose width overflows "
                         "a double; give a range whose width is finite")
    if axis.count >= 2 and not np.all(np.diff(axis.nodes()) > 0.0):
        raise TableError(f"{where}: axis {axis.name!r} has {axis.count} nodes in [{axis.min}, {axis.max}], "
                         "closer than the double resolution (degenerate spacing); use fewer nodes or a wider range")
    if axis.labels:
        raise TableError(f"{where}: regular axis {axis.name!r} must not have labels")


def _check_channels(channels: Sequence[Channel], where: str) -> None:
    ch_names = [c.name for c in channels]
    if len(set(ch_names)) != len(ch_names):
        raise TableError(f"{where}: channel names repeat: {ch_names}")
    for c in channels:
        if not c.name:
            raise TableError(f"{where}: a channel has an empty name")
        if c.name in STANDARD_CHANNELS and STANDARD_CHANNELS[c.name][1] != c.dtype:
            raise TableError(f"{where}: channel {c.name!r} must be {STANDARD_CHANNELS[c.name][1].name.lower()}")
    for required in REQUIRED_CHANNELS:
        if required not in ch_names:
            raise TableError(f"{where}: the table has no {required!r} channel (channels: {ch_names})")


def _check_values(channels: Sequence[Channel], data: Mapping[str, np.ndarray], where: str) -> None:
    status = data["status"]
    bad = ~np.isin(status, np.array(sorted(NODE_STATUSES), dtype=np.uint8))
    if np.any(bad):
        raise TableError(f"{where}: channel 'status' holds {int(status[bad].flat[0])}, "
                         f"which is not a node status {sorted(int(s) for s in NODE_STATUSES)}")
    ok = status == Status.OK
    v_safe = data["v_safe"]
    if not np.all(np.isfinite(v_safe)):
        raise TableError(f"{where}: channel 'v_safe' holds values that are not finite")
    if np.any(v_safe[ok] < 0):
        raise TableError(f"{where}: channel 'v_safe' is negative at a node whose status is ok")
    for c in channels:
        if c.dtype == DType.FLOAT32:
            values = data[c.name]
            if np.any(np.isinf(values)) or not np.all(np.isfinite(values[ok])):
                raise TableError(f"{where}: channel {c.name!r} is not finite at a node whose status is ok "
                                 "(NaN is allowed only at nodes that are not ok)")
    if "v_max" in data and np.any(v_safe[ok] > data["v_max"][ok]):
        raise TableError(f"{where}: 'v_safe' exceeds 'v_max' at a node; v_safe must be the lowered value")


def check_contents(axes: Sequence[Axis], channels: Sequence[Channel], data: Mapping[str, np.ndarray],
                   margin: float, where: str) -> None:
    """The rules every table obeys; the writer and both readers enforce the same ones."""
    if not 1 <= len(axes) <= MAX_AXES:
        raise TableError(f"{where}: a table needs 1 to {MAX_AXES} axes, got {len(axes)}")
    names = [a.name for a in axes]
    if len(set(names)) != len(names):
        raise TableError(f"{where}: axis names repeat: {names}")
    for axis in axes:
        check_axis(axis, where)
    if not (math.isfinite(margin) and 0.0 <= margin <= MAX_MARGIN):
        raise TableError(f"{where}: margin {margin} m/s must be finite, >= 0 and at most {MAX_MARGIN:g} "
                         "(lookups subtract it in float32)")
    _check_channels(channels, where)
    _check_values(channels, data, where)
