"""The lookup point of a table for a tool position and a material: the one query builder.

A table's axes are position axes ``x, y, z`` (m), then material axes: a discrete
``material`` axis (label index) or continuous ``stiffness``, ``damping``,
``max_penetration`` axes. The closed-loop simulation and the robot ask the
table the same way: the position from the tool, every other coordinate by axis
name.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
import numpy as np

from impact.errors import InputError
from impact.material import Material
from impact.tables.axis import Axis, AxisKind
from impact.tables.reader import Table

POSITION_AXES = ("x", "y", "z")
MATERIAL_PARAMETERS = ("stiffness", "damping", "max_penetration")


def lookup_point(axes: Sequence[Axis], position: Sequence[float] | np.ndarray,
                 coords: Mapping[str, float]) -> np.ndarray:
    """The query in the table's axis order: ``x, y, z`` from ``position`` (m), the other axes from ``coords``."""
    point = np.empty(len(axes))
    for i, axis in enumerate(axes):
        if axis.name in POSITION_AXES:
            point[i] = position[POSITION_AXES.index(axis.name)]
        elif axis.name in coords:
            point[i] = coords[axis.name]
        else:
            raise InputError(f"table axis {axis.name!r} is neither a position nor a material axis; "
                             "the closed-loop simulation looks tables up by tool position and material")
    return point


def material_coordinates(table: Table, material: Material, label: str | None = None) -> dict[str, float]:
    """The material axes' coordinates of ``material``: the index of ``label`` (default: the material's name)
    on a discrete axis, its parameters on continuous ``stiffness``, ``damping``, ``max_penetration`` axes."""
    coords: dict[str, float] = {}
    for i, axis in enumerate(table.axes):
        if axis.name in POSITION_AXES:
            continue
        if axis.kind == AxisKind.DISCRETE:
            coords[axis.name] = float(table.label_index(i, label or material.name))
        elif axis.name in MATERIAL_PARAMETERS:
            coords[axis.name] = float(getattr(material, axis.name))
    return coords


def table_point(table: Table, position: Sequence[float] | np.ndarray, material: Material,
                label: str | None = None) -> np.ndarray:
    """The query of a table (in its axis order) for a tool position (m) and a material (see
    :func:`material_coordinates`); InputError for an axis that is neither."""
    return lookup_point(table.axes, position, material_coordinates(table, material, label))
