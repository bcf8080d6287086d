"""A grid spec, validated: the :class:`GridSpec` dataclass and its JSON form (see :mod:`impact.tables.grid`).

Parsing the TOML is :mod:`impact.tables.grid_parse`'s job; this module holds what the parsed spec is,
so that the parser, the build and the readers of a table's stored spec share one definition.
"""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, field, replace
from typing import Any

from impact.errors import TableError
from impact.material import Material, interval_of
from impact.tables.axis import Axis

SPEC_VERSION = 1
INTERIOR_LEVELS = ("none", "centres", "faces", "edges", "all")
NODE_RULES = ("min", "lp", "lp_subcell")  # build.node_rule: impact.tables.node_fit
MAX_PROGRAMME_NODES = 20_000  # nodes of one programme (one slice of the discrete axes) a node_rule other than min takes
POSITION_AXES = ("x", "y", "z")
MATERIAL_PARAMETERS = ("stiffness", "damping", "max_penetration")
DEFAULT_POSTURE_TOLERANCE = 0.02  # rad, configuration.posture_tolerance
MAX_POSTURE_TOLERANCE = 0.5  # rad: beyond this a first-order certification means nothing
AXIS_UNITS = {"x": "m", "y": "m", "z": "m", "stiffness": "N/m", "damping": "N s/m", "max_penetration": "m"}


@dataclass(frozen=True)
class MaterialEntry:
    """One label of a discrete material axis: a :class:`~impact.material.Material` (its name is the label)
    and the file it was read from.

    The fields are the material's own, flat, because they are the grid spec's JSON layout (tables store it,
    and ``dataclasses.asdict`` of an entry is what :mod:`impact.tables.inputs` digests). An entry is checked
    as a Material when made; :attr:`material` is that Material.
    """

    label: str
    stiffness: float  # N/m
    damping: float  # N s/m
    max_penetration: float  # m
    stiffness_ci95: tuple[float, float] | None = None
    damping_ci95: tuple[float, float] | None = None
    source: str = ""  # the file it was read from (informative only)

    def __post_init__(self) -> None:
        self.material  # noqa: B018 - the Material's own checks (InputError naming the value)

    @staticmethod
    def of(material: Material, source: str = "") -> MaterialEntry:
        """The entry of a material read from the file ``source`` (its name is the label)."""
        m = material.as_floats()
        return MaterialEntry(m.name, m.stiffness, m.damping, m.max_penetration, m.stiffness_ci95, m.damping_ci95,
                             source=source)

    @staticmethod
    def from_dict(d: dict[str, Any]) -> MaterialEntry:
        """An entry as stored in a table's spec (JSON: intervals as lists); TypeError on other keys."""
        return MaterialEntry(**{**d, "stiffness_ci95": interval_of(d.get("stiffness_ci95")),
                                "damping_ci95": interval_of(d.get("damping_ci95"))})

    @property
    def material(self) -> Material:
        """The :class:`~impact.material.Material` this label stands for (the planner's input)."""
        return Material(self.label, self.stiffness, self.damping, self.max_penetration, self.stiffness_ci95,
                        self.damping_ci95)


@dataclass(frozen=True)
class GridSpec:
    """A validated grid specification (all SI units)."""

    mode: str  # "position" or "joint"
    config_axes: tuple[Axis, ...]  # x, y, z (m) or joint angles (rad)
    q_ref: tuple[float, ...]  # IK reference posture (position mode) / fixed joints (joint mode), rad
    materials: tuple[MaterialEntry, ...]  # discrete material axis (empty when continuous)
    material_axes: tuple[Axis, ...]  # continuous material axes (empty when discrete)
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
    def continuous_axes(self) -> tuple[Axis, ...]:
        return self.config_axes + self.material_axes

    def node_count(self) -> int:
        n = math.prod(a.count for a in self.continuous_axes)
        return n * (len(self.materials) if self.materials else 1)

    def canonical(self) -> dict[str, Any]:
        """A plain, ordered dict of everything that determines the table's values."""
        d = asdict(self)
        d.pop("extra")
        d["config_axes"] = [a.range_dict() for a in self.config_axes]  # the JSON layout of a range
        d["material_axes"] = [a.range_dict() for a in self.material_axes]
        d["spec_version"] = SPEC_VERSION
        return d

    def to_json(self) -> str:
        return json.dumps(self.canonical(), sort_keys=True, separators=(",", ":"))

    def digest(self) -> str:
        """SHA-256 of the canonical JSON: identical specs give identical digests."""
        return hashlib.sha256(self.to_json().encode()).hexdigest()

    def with_robust(self, robust: bool) -> GridSpec:
        spec = replace(self, robust=robust)
        check_robust(spec)
        return spec

    @staticmethod
    def from_json(text: str) -> GridSpec:
        d = json.loads(text)
        d.pop("spec_version", None)
        d.setdefault("robot", "panda")
        d["f_t_ee"] = tuple(d["f_t_ee"]) if d.get("f_t_ee") is not None else None
        d.setdefault("posture_tolerance", 0.0)  # specs written before posture certification: none certified
        d.setdefault("node_rule", "min")  # specs written before the node programme: the plain rule
        d["config_axes"] = tuple(Axis.from_range_dict(a) for a in d["config_axes"])
        d["material_axes"] = tuple(Axis.from_range_dict(a) for a in d["material_axes"])
        d["materials"] = tuple(MaterialEntry.from_dict(m) for m in d["materials"])
        d["q_ref"] = tuple(d["q_ref"])
        d["normal"] = tuple(d["normal"])
        return GridSpec(**d)


def check_robust(spec: GridSpec) -> None:
    """A robust spec needs material files with 95 % intervals."""
    if not spec.robust:
        return
    if not spec.discrete_materials:
        raise TableError("grid spec: robust planning needs material files with 95 % intervals; "
                         "continuous material axes have none (set build.robust = false)")
    lacking = [m.label for m in spec.materials if m.stiffness_ci95 is None and m.damping_ci95 is None]
    if lacking:
        raise TableError(f"grid spec: robust planning needs 95 % intervals, and material(s) {', '.join(lacking)} "
                         "have none in their [fit] table; identify them with `impact identify` or drop --robust")
