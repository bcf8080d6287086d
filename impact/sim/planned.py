"""The planned material of a closed-loop run, the table its safe speed is looked up in (if any), and its planner.

``--table`` alone: the material is the one of the table's discrete material axis
named by its label (default: the first); ``--material`` gives it from a file
(with or without a table). Used by ``impact simulate impact`` and ``campaign``.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from impact.errors import InputError
from impact.material import Material, read_material
from impact.plan import PlanOptions
from impact.tables import Table
from impact.tables.grid import MaterialEntry


@dataclass(frozen=True)
class PlannedMaterial:
    """What the controller plans with: the material, its label on the table (if any), and the table."""

    material: Material
    label: str | None
    table: Table | None = None


def table_material(table: Table, label: str | None) -> tuple[Material, str]:
    """The planned material stored in a table's metadata (discrete axis), and its label."""
    entries: list[dict[str, Any]] = table.metadata.get("spec", {}).get("materials", [])
    if not entries:
        raise InputError(f"{table.source} has continuous material axes; give the planned material with --material")
    chosen = entries[0] if label is None else next((e for e in entries if e["label"] == label), None)
    if chosen is None:
        raise InputError(f"{table.source} has no material labelled {label!r}; labels: "
                         f"{', '.join(e['label'] for e in entries)}")
    return MaterialEntry.from_dict(chosen).material, chosen["label"]


def planned_material(table_path: Path | None, material_path: Path | None, label: str | None) -> PlannedMaterial:
    """The table (opened) and the planned material from ``--table``/``--material``/``--label``."""
    if table_path is None and material_path is None:
        raise InputError("give --table FILE (look the safe speed up) or --material FILE (plan it every cycle)")
    table = None
    if table_path is not None:
        table = Table.open(table_path)
    if material_path is not None:
        material = read_material(material_path)
        return PlannedMaterial(material, label or (material.name if table is not None else None), table)
    assert table is not None  # one of the two paths is given (checked above)
    material, label = table_material(table, label)
    return PlannedMaterial(material, label, table)


def table_plan_options(table: Table) -> PlanOptions:
    """The planner settings a table was built with (its grid spec), for comparisons at its nodes."""
    spec = table.metadata.get("spec", {})
    return PlanOptions(horizon=int(spec.get("horizon", 20)), dt=float(spec.get("dt", 0.025)),
                       f_des=float(spec.get("force", 60.0)), secondary="none", force_max=spec.get("force_max"),
                       solver=str(spec.get("solver", "daqp")), between_samples=str(spec.get("between_samples", "off")))
