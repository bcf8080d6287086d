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

from impact.errors import ImpactError, TableError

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

        spec = replace(self, robust=robust)
        _check_robust(spec)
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


# ---------------------------------------------------------------------------
# parsing
_TOP_KEYS = {"robot", "configuration", "material", "contact", "planner", "build"}
_SECTION_KEYS = {
    "robot": {"robot", "urdf", "tool_frame", "limits", "payload_mass", "f_t_ee"},
    "configuration": {"mode", "q_ref", "x", "y", "z", "joints", "ik_tolerance", "ik_posture_gain",
                      "posture_tolerance"},
    "material": {"files", "stiffness", "damping", "max_penetration"},
    "contact": {"normal", "force", "force_max"},
    "planner": {"horizon", "dt", "solver", "between_samples"},
    "build": {"interior", "robust", "chunk_size", "node_rule"},
}
_RANGE_KEYS = {"min", "max", "count"}


def _unknown(where: str, table: dict[str, Any], known: set[str]) -> None:
    unknown = sorted(set(table) - known)
    if unknown:
        names = ", ".join(f"{where}.{k}" if where else k for k in unknown)
        raise TableError(f"grid spec: unknown key {names}; known keys here: {', '.join(sorted(known))}")


def _number(key: str, value: Any, *, positive: bool = False, non_negative: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise TableError(f"grid spec: {key} = {value!r} must be a finite number")
    if positive and value <= 0:
        raise TableError(f"grid spec: {key} = {value} must be positive")
    if non_negative and value < 0:
        raise TableError(f"grid spec: {key} = {value} must be zero or positive")
    return float(value)


def _integer(key: str, value: Any, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise TableError(f"grid spec: {key} = {value!r} must be an integer")
    if value < minimum:
        raise TableError(f"grid spec: {key} = {value} must be at least {minimum}")
    return int(value)


def _range(key: str, value: Any, name: str, unit: str, low: float = -math.inf, high: float = math.inf) -> RangeAxis:
    """``{min, max, count}`` with ``min < max`` and ``count >= 2`` inside ``[low, high]``."""
    if not isinstance(value, dict):
        raise TableError(f"grid spec: {key} must be a table {{ min = ..., max = ..., count = ... }} ({unit})")
    _unknown(key, value, _RANGE_KEYS)
    missing = sorted(_RANGE_KEYS - set(value))
    if missing:
        raise TableError(f"grid spec: {key} lacks {', '.join(f'{key}.{m}' for m in missing)}")
    vmin = _number(f"{key}.min", value["min"])
    vmax = _number(f"{key}.max", value["max"])
    count = _integer(f"{key}.count", value["count"], 2)
    if not vmin < vmax:
        raise TableError(f"grid spec: {key}.min = {vmin} must be below {key}.max = {vmax}")
    if vmin < low or vmax > high:
        raise TableError(f"grid spec: {key} = [{vmin}, {vmax}] {unit} leaves the allowed range [{low}, {high}] {unit}")
    return RangeAxis(name, vmin, vmax, count, unit)


def _vector(key: str, value: Any, size: int) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != size:
        raise TableError(f"grid spec: {key} must be a list of {size} numbers")
    return tuple(_number(f"{key}[{i}]", v) for i, v in enumerate(value))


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
    """Validate a grid spec already read from TOML (see :func:`load_grid`)."""
    from impact.robot import READY_POSE
    from impact.robot.presets import is_limits_file, robot_limits
    from impact.robot.model import DEFAULT_TOOL_FRAME

    _unknown("", data, _TOP_KEYS)
    for section, known in _SECTION_KEYS.items():
        value = data.get(section, {})
        if not isinstance(value, dict):
            raise TableError(f"grid spec: [{section}] must be a table")
        _unknown(section, value, known)
    for required in ("configuration", "material"):
        if required not in data:
            raise TableError(f"grid spec: missing section [{required}]")

    # robot ------------------------------------------------------------------
    robot = data.get("robot", {})
    robot_name = robot.get("robot", "panda")
    if robot_name not in ("panda", "fr3"):
        raise TableError(f"grid spec: robot.robot = {robot_name!r} must be 'panda' or 'fr3'")
    f_t_ee = robot.get("f_t_ee")
    if f_t_ee is not None:
        from impact.robot.presets import parse_f_t_ee

        if robot_name != "fr3" or not isinstance(f_t_ee, list):
            raise TableError("grid spec: robot.f_t_ee is a list of 3, 6 or 16 numbers, for robot = 'fr3'")
        try:
            f_t_ee = tuple(float(v) for v in parse_f_t_ee(",".join(repr(float(v)) for v in f_t_ee)).T.reshape(-1))
        except (ImpactError, TypeError, ValueError) as exc:
            raise TableError(f"grid spec: robot.f_t_ee: {exc}") from None
    urdf = robot.get("urdf")
    if urdf is not None:
        if not isinstance(urdf, str):
            raise TableError("grid spec: robot.urdf must be a path")
        urdf_path = (base / urdf).resolve()
        if not urdf_path.is_file():
            raise TableError(f"grid spec: robot.urdf = {urdf!r}: file {urdf_path} not found")
        urdf = str(urdf_path)
    tool_frame = robot.get("tool_frame", DEFAULT_TOOL_FRAME if robot_name == "panda" else "fr3_ee")
    if not isinstance(tool_frame, str):
        raise TableError("grid spec: robot.tool_frame must be a frame name")
    limits = robot.get("limits", robot_name)
    if not isinstance(limits, str):
        raise TableError("grid spec: robot.limits must be 'panda', 'fr3' or a limits TOML file")
    try:
        if is_limits_file(limits):
            limits = str((base / limits).resolve())
        lim = robot_limits(robot_name, limits, urdf)
    except ImpactError as exc:
        raise TableError(f"grid spec: robot.limits: {exc}") from None
    payload_mass = _number("robot.payload_mass", robot.get("payload_mass", 0.0), non_negative=True)

    # configuration ------------------------------------------------------------
    conf = data["configuration"]
    mode = conf.get("mode", "position")
    if mode not in ("position", "joint"):
        raise TableError(f"grid spec: configuration.mode = {mode!r} must be 'position' or 'joint'")
    nq = lim.n
    q_ref = _vector("configuration.q_ref", conf["q_ref"], nq) if "q_ref" in conf else tuple(float(v) for v in READY_POSE)
    for i, v in enumerate(q_ref):
        if not lim.q_min[i] <= v <= lim.q_max[i]:
            raise TableError(
                f"grid spec: configuration.q_ref[{i}] = {v} rad leaves joint {lim.joint_names[i]}'s "
                f"limits [{lim.q_min[i]}, {lim.q_max[i]}]"
            )
    ik_tol = _number("configuration.ik_tolerance", conf.get("ik_tolerance", 1e-6), positive=True)
    ik_gain = _number("configuration.ik_posture_gain", conf.get("ik_posture_gain", 0.5), positive=True)
    if ik_gain > 1.0:
        raise TableError(f"grid spec: configuration.ik_posture_gain = {ik_gain} must be in (0, 1]")
    posture_tol = _number("configuration.posture_tolerance",
                          conf.get("posture_tolerance", DEFAULT_POSTURE_TOLERANCE), non_negative=True)
    if posture_tol > MAX_POSTURE_TOLERANCE:
        raise TableError(f"grid spec: configuration.posture_tolerance = {posture_tol} rad is more than "
                         f"{MAX_POSTURE_TOLERANCE} rad; give the joint-angle tolerance in rad (e.g. 0.02)")
    if mode == "position":
        if "joints" in conf:
            raise TableError("grid spec: configuration.joints is for mode = 'joint'; position mode uses x, y, z")
        missing = [k for k in POSITION_AXES if k not in conf]
        if missing:
            raise TableError(f"grid spec: position mode needs {', '.join('configuration.' + k for k in missing)}")
        config_axes = tuple(_range(f"configuration.{k}", conf[k], k, "m", -5.0, 5.0) for k in POSITION_AXES)
    else:
        extra = [k for k in POSITION_AXES if k in conf]
        if extra:
            raise TableError(f"grid spec: configuration.{extra[0]} is for mode = 'position'; joint mode uses joints")
        joints = conf.get("joints")
        if not isinstance(joints, dict) or not joints:
            raise TableError("grid spec: joint mode needs configuration.joints = { <joint name> = { min, max, count } }")
        _unknown("configuration.joints", joints, set(lim.joint_names))
        axes = []
        for i, name in enumerate(lim.joint_names):  # joint order, whatever the file's order
            if name in joints:
                axes.append(_range(f"configuration.joints.{name}", joints[name], name, "rad",
                                   float(lim.q_min[i]), float(lim.q_max[i])))
        config_axes = tuple(axes)

    # material -----------------------------------------------------------------
    mat = data["material"]
    materials: tuple[MaterialEntry, ...] = ()
    material_axes: tuple[RangeAxis, ...] = ()
    fixed: dict[str, float] = {}
    if "files" in mat:
        others = [k for k in MATERIAL_PARAMETERS if k in mat]
        if others:
            raise TableError(f"grid spec: material.{others[0]} cannot be combined with material.files")
        materials = _read_materials(mat["files"], base)
    else:
        limits_of = {"stiffness": (1e-12, math.inf), "damping": (0.0, math.inf), "max_penetration": (0.0, math.inf)}
        missing = [k for k in MATERIAL_PARAMETERS if k not in mat]
        if missing:
            raise TableError(
                f"grid spec: give material.files, or all of material.stiffness, material.damping, "
                f"material.max_penetration (missing: {', '.join('material.' + m for m in missing)})"
            )
        axes = []
        for key in MATERIAL_PARAMETERS:
            value = mat[key]
            low, high = limits_of[key]
            if isinstance(value, dict):
                axis = _range(f"material.{key}", value, key, _UNITS[key], low, high)
                if key == "stiffness" and axis.min <= 0:
                    raise TableError(f"grid spec: material.stiffness.min = {axis.min} N/m must be positive")
                axes.append(axis)
            else:
                v = _number(f"material.{key}", value, positive=key == "stiffness", non_negative=True)
                fixed[key] = v
        material_axes = tuple(axes)
        if not material_axes:
            raise TableError("grid spec: every material parameter is fixed; give one material file instead, "
                             "or make at least one of them a { min, max, count } axis")

    # contact and planner -----------------------------------------------------
    contact = data.get("contact", {})
    normal = _vector("contact.normal", contact.get("normal", [0.0, 0.0, -1.0]), 3)
    norm = math.sqrt(sum(v * v for v in normal))
    if norm < 1e-9:
        raise TableError("grid spec: contact.normal has no direction; give a non-zero 3-vector")
    normal = tuple(v / norm for v in normal)
    force = _number("contact.force", contact.get("force", 60.0), non_negative=True)
    force_max = contact.get("force_max")
    if force_max is not None:
        force_max = _number("contact.force_max", force_max, positive=True)
    planner = data.get("planner", {})
    horizon = _integer("planner.horizon", planner.get("horizon", 20), 1)
    if horizon > 1000:
        raise TableError(f"grid spec: planner.horizon = {horizon} steps is unreasonably long (at most 1000)")
    dt = _number("planner.dt", planner.get("dt", 0.025), positive=True)
    if dt > 1.0:
        raise TableError(f"grid spec: planner.dt = {dt} s is longer than a second; give the step in seconds")
    solver = planner.get("solver", "daqp")
    if not isinstance(solver, str) or not solver:
        raise TableError("grid spec: planner.solver must be a solver name such as 'daqp' or 'piqp'")
    between = planner.get("between_samples", "off")
    if not isinstance(between, str):
        raise TableError("grid spec: planner.between_samples must be a string (see `impact plan --help`)")

    build = data.get("build", {})
    interior = build.get("interior", "faces")
    if interior not in INTERIOR_LEVELS:
        raise TableError(f"grid spec: build.interior = {interior!r}; choose one of {', '.join(INTERIOR_LEVELS)}")
    robust = build.get("robust", False)
    if not isinstance(robust, bool):
        raise TableError("grid spec: build.robust must be true or false")
    chunk_size = _integer("build.chunk_size", build.get("chunk_size", 32), 1)
    node_rule = build.get("node_rule", "min")
    if node_rule not in NODE_RULES:
        raise TableError(f"grid spec: build.node_rule = {node_rule!r}; choose \"min\" (the minimum over the cells "
                         "touching a node), \"lp\" or \"lp_subcell\" (the node programmes, docs/tables.md)")
    if node_rule != "min" and interior == "none":
        raise TableError(f"grid spec: build.node_rule = {node_rule!r} needs samples inside the cells (with "
                         "build.interior = \"none\" it would interpolate the corner optima, which overshoots): "
                         "set build.interior = \"faces\" or \"all\", or node_rule = \"min\"")
    slice_nodes = math.prod(a.count for a in config_axes + material_axes)
    if node_rule != "min" and slice_nodes > MAX_PROGRAMME_NODES:
        raise TableError(f"grid spec: build.node_rule = {node_rule!r} solves one linear programme over the "
                         f"{slice_nodes} nodes of the continuous axes, more than the {MAX_PROGRAMME_NODES} it is "
                         "measured for (12 000 nodes: 15 s; 96 000 did not finish in 500 s): use fewer nodes "
                         "or node_rule = \"min\"")

    spec = GridSpec(
        mode=mode, config_axes=config_axes, q_ref=q_ref, materials=materials, material_axes=material_axes,
        material_fixed=fixed, normal=normal, force=force, force_max=force_max, horizon=horizon, dt=dt,
        solver=solver, between_samples=between, urdf=urdf, tool_frame=tool_frame, limits=limits,
        payload_mass=payload_mass, robot=robot_name, f_t_ee=f_t_ee, interior=interior, robust=robust, chunk_size=chunk_size, ik_tolerance=ik_tol,
        ik_posture_gain=ik_gain, posture_tolerance=posture_tol, node_rule=node_rule,
    )
    _check_robust(spec)
    _check_size(spec)
    _check_planner(spec)
    return spec


def _check_planner(spec: GridSpec) -> None:
    """The planner's own validation of [planner] and [contact] (solver names, between-samples modes)."""
    from impact.tables.evaluate import planner_options

    planner_options(spec)


MAX_REFINED_POINTS = 20_000_000  # points of the refined lattice (nodes and midpoints) a build may hold in memory


def _check_size(spec: GridSpec) -> None:
    from impact.tables.format import MAX_AXES

    n_axes = len(spec.continuous_axes) + (1 if spec.discrete_materials else 0)
    if n_axes > MAX_AXES:
        raise TableError(f"grid spec: {n_axes} axes; a table holds at most {MAX_AXES} (fix some joints or "
                         "material parameters instead of giving them an axis)")
    refined = math.prod(2 * a.count - 1 for a in spec.continuous_axes) * max(1, len(spec.materials))
    if refined > MAX_REFINED_POINTS:
        raise TableError(f"grid spec: {spec.node_count()} nodes ({refined} points with the midpoints) is more "
                         f"than a build handles ({MAX_REFINED_POINTS} points); lower some axis counts")


def _check_robust(spec: GridSpec) -> None:
    if not spec.robust:
        return
    if not spec.discrete_materials:
        raise TableError("grid spec: robust planning needs material files with 95 % intervals; "
                         "continuous material axes have none (set build.robust = false)")
    lacking = [m.label for m in spec.materials if m.stiffness_ci95 is None and m.damping_ci95 is None]
    if lacking:
        raise TableError(f"grid spec: robust planning needs 95 % intervals, and material(s) {', '.join(lacking)} "
                         "have none in their [fit] table; identify them with `impact identify` or drop --robust")


def _read_materials(files: Any, base: Path) -> tuple[MaterialEntry, ...]:
    from impact.material import read_material

    if not isinstance(files, list) or not files or not all(isinstance(f, str) for f in files):
        raise TableError("grid spec: material.files must be a non-empty list of material file paths")
    entries = []
    for i, name in enumerate(files):
        p = base / name
        try:
            m = read_material(p)
        except ImpactError as exc:
            raise TableError(f"grid spec: material.files[{i}]: {exc}") from None
        entries.append(MaterialEntry.of(m, source=str(name)))
    labels = [e.label for e in entries]
    dupes = sorted({lb for lb in labels if labels.count(lb) > 1})
    if dupes:
        raise TableError(f"grid spec: material.files: the name {dupes[0]!r} appears twice; "
                         "every material of a table needs its own [material] name")
    return tuple(entries)
