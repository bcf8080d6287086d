"""Grid specifications for safe-velocity tables (TOML): parse and validate.

A grid spec names the configuration axes (tool position x, y, z placed by
inverse kinematics, or joint angles with the other joints fixed), the material
axes (a discrete list of material files, or continuous stiffness, damping and
maximum-penetration axes), the contact normal, the planner's parameters and the
robot. ``docs/grid-example.toml`` documents every key.

Everything is checked here, before any work starts: an unknown key, a missing
field or an impossible range raises :class:`TableError` naming the key. The
parsed :class:`GridSpec` is self-contained (material files are read and their
values inlined), so a worker on another machine rebuilds the same problem from
its canonical JSON form without touching the user's files.

The spec itself is :mod:`impact.tables.grid_spec`, the TOML sections
:mod:`impact.tables.grid_parse`; this module reads the file and names them all.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from impact.errors import TableError
from impact.tables.axis import Axis
from impact.tables.grid_parse import parse_grid as _parse_sections
from impact.tables.grid_spec import (
    AXIS_UNITS,
    DEFAULT_POSTURE_TOLERANCE,
    INTERIOR_LEVELS,
    MATERIAL_PARAMETERS,
    MAX_POSTURE_TOLERANCE,
    MAX_PROGRAMME_NODES,
    NODE_RULES,
    POSITION_AXES,
    SPEC_VERSION,
    GridSpec,
    MaterialEntry,
    check_robust,
)

if TYPE_CHECKING:  # the reader only as a type: a grid spec is read without opening a table
    from impact.tables.reader import Table

if sys.version_info >= (3, 11):
    import tomllib
else:  # Python 3.10 (ROS 2 Humble): tomli is the same parser, declared for it in pyproject.toml
    import tomli as tomllib

__all__ = [
    "AXIS_UNITS",
    "DEFAULT_POSTURE_TOLERANCE",
    "INTERIOR_LEVELS",
    "MATERIAL_PARAMETERS",
    "MAX_POSTURE_TOLERANCE",
    "MAX_PROGRAMME_NODES",
    "NODE_RULES",
    "POSITION_AXES",
    "SPEC_VERSION",
    "Axis",
    "GridSpec",
    "MaterialEntry",
    "check_robust",
    "load_grid",
    "parse_grid",
]


def load_grid(path: Path | str) -> GridSpec:
    """Read and validate a grid spec file; material file paths are relative to it."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise TableError(f"grid spec {path} not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise TableError(f"grid spec {path} cannot be read: {exc}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise TableError(f"grid spec {path} is not valid TOML: {exc}") from None
    try:
        return parse_grid(data, base=path.parent)
    except TableError as exc:
        raise TableError(f"{path}: {exc}") from None


def parse_grid(data: dict[str, Any], base: Path = Path(".")) -> GridSpec:
    """Validate a grid spec already read from TOML (see :func:`load_grid`; the sections: :mod:`.grid_parse`)."""
    return _parse_sections(data, base)


def table_spec(table: "Table") -> GridSpec | None:
    """The grid spec a table was built from (its metadata's ``spec``); None for a table without one.
    TableError naming the table when the stored spec is from another version of impact."""
    stored = table.metadata.get("spec")
    if not isinstance(stored, dict):
        return None
    try:
        return GridSpec.from_json(json.dumps(stored))
    except (TypeError, KeyError, ValueError) as exc:
        raise TableError(f"{table.source}: its grid spec was written by another version of impact ({exc}); "
                         "rebuild the table") from None
