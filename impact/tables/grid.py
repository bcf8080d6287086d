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
"""
from __future__ import annotations

import hashlib
import json
import math
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from impact.errors import TableError

if sys.version_info >= (3, 11):
    import tomllib
else:  # Python 3.10 (ROS 2 Humble): tomli is the same parser, declared for it in pyproject.toml
    import tomli as tomllib

if TYPE_CHECKING:
    from impact.material import Material

SPEC_VERSION = 1
INTERIOR_LEVELS = ("none", "centres", "faces", "edges", "all")
NODE_RULES = ("min", "lp", "lp_subcell")  # build.node_rule: impact.tables.node_fit
MAX_PROGRAMME_NODES = 20_000  # nodes of one programme (one slice of the discrete axes) a node_rule other than min takes
POSITION_AXES = ("x", "y", "z")
MATERIAL_PARAMETERS = ("stiffness", "damping", "max_penetration")
DEFAULT_POSTURE_TOLERANCE = 0.02  # rad, configuration.posture_tolerance
MAX_POSTURE_TOLERANCE = 0.5  # rad: beyond this a first-order certification means nothing
_UNITS = {"x": "m", "y": "m", "z": "m", "stiffness": "N/m", "damping": "N s/m", "max_penetration": "m"}


@dataclass(frozen=True)
class RangeAxis:
    """A regular axis: ``count`` evenly spaced values from ``min`` to ``max`` (both included)."""

    name: str
    min: float
    max: float
    count: int
    unit: str

    def values(self) -> np.ndarray:
        return np.linspace(self.min, self.max, self.count)

    def refined(self) -> np.ndarray:
        """Nodes and the midpoints between them (``2 count - 1`` values)."""
        return np.linspace(self.min, self.max, 2 * self.count - 1)


@dataclass(frozen=True)
class MaterialEntry:
    """One label of a discrete material axis, with the values read from its file."""

    label: str
    stiffness: float  # N/m
    damping: float  # N s/m
    max_penetration: float  # m
    stiffness_ci95: tuple[float, float] | None = None
    damping_ci95: tuple[float, float] | None = None
    source: str = ""  # the file it was read from (informative only)

    @staticmethod
    def of(material: "Material", source: str = "") -> "MaterialEntry":
        """The entry of a material read from the file ``source`` (its name is the label)."""
        return MaterialEntry(material.name, float(material.stiffness), float(material.damping),
                             float(material.max_penetration), material.stiffness_ci95, material.damping_ci95,
                             source=source)

    @staticmethod
    def from_dict(d: dict[str, Any]) -> "MaterialEntry":
        """An entry as stored in a table's spec (JSON: intervals as lists)."""
        return MaterialEntry(**{**d, "stiffness_ci95": _tuple(d.get("stiffness_ci95")),
                                "damping_ci95": _tuple(d.get("damping_ci95"))})

    @property
    def material(self) -> "Material":
        """The :class:`~impact.material.Material` this label stands for (the planner's input)."""
        from impact.material import Material

        return Material(self.label, self.stiffness, self.damping, self.max_penetration, self.stiffness_ci95,
                        self.damping_ci95)


@dataclass(frozen=True)
class GridSpec:
    """A validated grid specification (all SI units)."""

    mode: str  # "position" or "joint"
    config_axes: tuple[RangeAxis, ...]  # x, y, z (m) or joint angles (rad)
    q_ref: tuple[float, ...]  # IK reference posture (position mode) / fixed joints (joint mode), rad
    materials: tuple[MaterialEntry, ...]  # discrete material axis (empty when continuous)
    material_axes: tuple[RangeAxis, ...]  # continuous material axes (empty when discrete)
    material_fixed: dict[str, float]  # continuous mode: parameters that are not axes
    normal: tuple[float, float, float]
    force: float  # f_des, N
    force_max: float | None  # N
    horizon: int
    dt: float  # s
    solver: str
    between_samples: str
    urdf: str | None
    tool_frame: str
    limits: str
    payload_mass: float  # kg
    interior: str  # sub-samples per cell, see INTERIOR_LEVELS
    robust: bool
    chunk_size: int  # configuration points per chunk
    ik_tolerance: float = 1e-6  # m (and rad for the axis)
    ik_posture_gain: float = 0.5  # step of the null-space pull toward q_ref per IK iteration
    robot: str = "panda"  # named robot (impact.robot.presets): panda | fr3
    f_t_ee: tuple[float, ...] | None = None  # fr3: flange -> tool transform, 16 numbers column-major (libfranka's)
    # rad: a posture-checked lookup accepts measured joint angles this close to the node postures; the build
    # certifies the values for it (impact.tables.posture). 0 = no posture may differ (every checked lookup refuses).
    posture_tolerance: float = DEFAULT_POSTURE_TOLERANCE
    node_rule: str = "min"  # node values from the samples: "min" (plain) | "lp" | "lp_subcell" (tables.node_fit)
    extra: dict[str, Any] = field(default_factory=dict)

    # -- derived -------------------------------------------------------------
    @property
    def discrete_materials(self) -> bool:
        return bool(self.materials)

    @property
    def continuous_axes(self) -> tuple[RangeAxis, ...]:
        return self.config_axes + self.material_axes

    def node_count(self) -> int:
        n = math.prod(a.count for a in self.continuous_axes)
        return n * (len(self.materials) if self.materials else 1)

    def canonical(self) -> dict[str, Any]:
        """A plain, ordered dict of everything that determines the table's values."""
        d = asdict(self)
        d.pop("extra")
        d["spec_version"] = SPEC_VERSION
        return d

    def to_json(self) -> str:
        return json.dumps(self.canonical(), sort_keys=True, separators=(",", ":"))

    def digest(self) -> str:
        """SHA-256 of the canonical JSON: identical specs give identical digests."""
        return hashlib.sha256(self.to_json().encode()).hexdigest()

    def with_robust(self, robust: bool) -> "GridSpec":
        from dataclasses import replace

        from impact.tables.grid_parse import check_robust

        spec = replace(self, robust=robust)
        check_robust(spec)
        return spec

    @staticmethod
    def from_json(text: str) -> "GridSpec":
        d = json.loads(text)
        d.pop("spec_version", None)
        d.setdefault("robot", "panda")
        d["f_t_ee"] = tuple(d["f_t_ee"]) if d.get("f_t_ee") is not None else None
        d.setdefault("posture_tolerance", 0.0)  # specs written before posture certification: none certified
        d.setdefault("node_rule", "min")  # specs written before the node programme: the plain rule
        d["config_axes"] = tuple(RangeAxis(**a) for a in d["config_axes"])
        d["material_axes"] = tuple(RangeAxis(**a) for a in d["material_axes"])
        d["materials"] = tuple(MaterialEntry.from_dict(m) for m in d["materials"])
        d["q_ref"] = tuple(d["q_ref"])
        d["normal"] = tuple(d["normal"])
        return GridSpec(**d)


def _tuple(v: Any) -> tuple[float, float] | None:
    return None if v is None else (float(v[0]), float(v[1]))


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
    from impact.tables.grid_parse import parse_grid as parse

    return parse(data, base)
