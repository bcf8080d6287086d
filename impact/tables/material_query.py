"""Which material of a table a query asks for: the one rule of `tables lookup` and `robot impact`.

A table holds its materials either as a discrete ``material`` axis (one label per material file) or as
continuous ``stiffness``, ``damping`` and ``max_penetration`` axes, each parameter not on an axis fixed by
the grid spec. A query names a label for the first kind and gives values for the second; what it gives
must be what the table can answer:

* a label on a table of continuous axes, or values on a table of labels, are refused (they would be
  ignored: a ``--max-penetration 0.01`` asked of a table of materials with 5 cm would plan and guard 5 cm);
* with more than one label, the label must be given (the first would otherwise answer for all of them);
* a value given for a parameter the spec fixes must be the fixed value; otherwise it is ``outside``.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from impact.errors import InputError
from impact.material import Material
from impact.tables.grid import table_spec
from impact.tables.grid_spec import AXIS_UNITS
from impact.tables.query import MATERIAL_PARAMETERS
from impact.tables.reader import Table


@dataclass(frozen=True)
class MaterialQuery:
    """The material coordinates of a query, and what the table's fixed material does not hold."""

    coords: Mapping[str, float]  # by axis name: a label's index, or a parameter's value
    max_penetration: float  # m, z_max of the material asked for (nan where the table does not record it)
    outside: tuple[str, ...]  # "damping = 25.0 (the table holds only 20.0)" for each such value


def material_query(table: Table, source: str, label: str | None, given: Mapping[str, float | None],
                   label_flag: str = "--material") -> MaterialQuery:
    """The material of ``table`` (named ``source`` in messages) for a ``label`` or the parameters ``given``
    (``stiffness`` N/m, ``damping`` N s/m, ``max_penetration`` m; None where not given). InputError for a
    query the table cannot answer as asked (the module's rules); ``label_flag`` names the label's option."""
    names = [a.name for a in table.axes]
    if "material" in names:
        return _labelled(table, source, label, given, label_flag, names.index("material"))
    if label is not None:
        raise InputError(f"{source} has continuous material axes; give --stiffness, --damping and "
                         f"--max-penetration instead of {label_flag}")
    fixed = _fixed_material(table)
    coords: dict[str, float] = {}
    outside = []
    for key in MATERIAL_PARAMETERS:
        value = given.get(key)
        if key in names:
            if value is None:
                raise InputError(f"{source} has a {key} axis; give --{key.replace('_', '-')}")
            coords[key] = float(value)
        elif value is not None and key in fixed and not math.isclose(value, fixed[key], rel_tol=1e-9):
            outside.append(f"{key} = {value} (the table holds only {fixed[key]})")
    z_max = coords.get("max_penetration", fixed.get("max_penetration", math.nan))
    return MaterialQuery(coords, float(z_max), tuple(outside))


def _labelled(table: Table, source: str, label: str | None, given: Mapping[str, float | None],
              label_flag: str, axis: int) -> MaterialQuery:
    """A table with a discrete material axis: the label's index (given, or the only one)."""
    labels = table.axes[axis].labels
    if any(v is not None for v in given.values()):
        raise InputError(f"{source} has a discrete material axis; give {label_flag} NAME "
                         f"(one of {', '.join(labels)}) instead of --stiffness/--damping/--max-penetration")
    if label is None:
        if len(labels) != 1:
            raise InputError(f"{source} holds {len(labels)} materials: give {label_flag} NAME, one of "
                             f"{', '.join(labels)}")
        label = labels[0]
    if label not in labels:
        raise InputError(f"{source} has no material {label!r}; give {label_flag} NAME, one of {', '.join(labels)}")
    index = labels.index(label)
    spec = table_spec(table)
    z_max = spec.materials[index].max_penetration if spec is not None and spec.materials else math.nan
    return MaterialQuery({"material": float(index)}, float(z_max), ())


def _fixed_material(table: Table) -> dict[str, float]:
    """The material parameters the table's grid spec fixes (none recorded: {})."""
    spec = table_spec(table)
    return {} if spec is None else {k: float(v) for k, v in spec.material_fixed.items()}



def check_planned_material(table: Table, material: Material, label: str | None = None) -> None:
    """InputError unless ``material`` (the material a caller plans with, beside the table) is the one the table
    answers for: on a table of labels, the entry of ``label`` (default: the material's name) with the same
    k, d and z_max; on a continuous table, the spec's fixed parameters. Otherwise the table's speeds are for
    another material than the one planned, compared with and guarded (a z_max fixed at 2 cm answers faster
    than a 1 cm material may be hit)."""
    spec = table_spec(table)
    if spec is None:
        return
    ours = {k: float(getattr(material, k)) for k in MATERIAL_PARAMETERS}
    if spec.discrete_materials:
        name = label or material.name
        labels = [m.label for m in spec.materials]
        if name not in labels:
            return  # the lookup itself refuses an unknown label, with the labels
        entry = spec.materials[labels.index(name)]
        theirs = {k: float(getattr(entry, k)) for k in MATERIAL_PARAMETERS}
        what = f"its material {name!r}"
    else:
        theirs = {k: float(v) for k, v in spec.material_fixed.items()}
        what = "its fixed material parameters"
    differ = [f"{k} {ours[k]:g} against the table's {theirs[k]:g} {AXIS_UNITS[k]}" for k in theirs
              if not math.isclose(ours[k], theirs[k], rel_tol=1e-9)]
    if differ:
        raise InputError(f"{table.source} was built for another material than {material.name!r} in "
                         f"{what}: {'; '.join(differ)}; give the material file the table was built from, "
                         "or rebuild the table")

