"""Parsing and validating a grid spec's TOML, one section at a time (see :mod:`impact.tables.grid`).

Each ``[section]`` has its function returning the :class:`~impact.tables.grid.GridSpec` fields it sets;
:func:`parse_grid` checks the keys, calls them in order and checks the whole. Every error is a
:class:`TableError` naming the key.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from impact.bounds import MAX_PAYLOAD_MASS, MAX_PENETRATION
from impact.errors import ImpactError, TableError
from impact.material import read_material
from impact.robot import READY_POSE
from impact.robot.model import DEFAULT_TOOL_FRAME
from impact.robot.presets import is_limits_file, parse_f_t_ee, robot_limits
from impact.tables.axis import Axis
from impact.tables.evaluate import planner_options
from impact.tables.grid_spec import (
    AXIS_UNITS,
    DEFAULT_POSTURE_TOLERANCE,
    INTERIOR_LEVELS,
    MATERIAL_PARAMETERS,
    MAX_POSTURE_TOLERANCE,
    MAX_PROGRAMME_NODES,
    NODE_RULES,
    POSITION_AXES,
    GridSpec,
    MaterialEntry,
    check_robust,
)
from impact.tables.layout import MAX_AXES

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


def _range(key: str, value: Any, name: str, unit: str, low: float = -math.inf, high: float = math.inf) -> Axis:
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
    return Axis.regular(name, unit, vmin, vmax, count)


def _vector(key: str, value: Any, size: int) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != size:
        raise TableError(f"grid spec: {key} must be a list of {size} numbers")
    return tuple(_number(f"{key}[{i}]", v) for i, v in enumerate(value))


def parse_grid(data: dict[str, Any], base: Path = Path(".")) -> GridSpec:
    """Validate a grid spec already read from TOML (see :func:`load_grid`): one section after the other."""
    _unknown("", data, _TOP_KEYS)
    for section, known in _SECTION_KEYS.items():
        value = data.get(section, {})
        if not isinstance(value, dict):
            raise TableError(f"grid spec: [{section}] must be a table")
        _unknown(section, value, known)
    for required in ("configuration", "material"):
        if required not in data:
            raise TableError(f"grid spec: missing section [{required}]")
    robot, lim = _robot_section(data.get("robot", {}), base)
    configuration = _configuration_section(data["configuration"], lim)
    material = _material_section(data["material"], base)
    contact = _contact_section(data.get("contact", {}))
    planner = _planner_section(data.get("planner", {}))
    slice_nodes = math.prod(a.count for a in configuration["config_axes"] + material["material_axes"])
    build = _build_section(data.get("build", {}), slice_nodes)
    spec = GridSpec(**configuration, **material, **contact, **planner, **robot, **build)
    check_robust(spec)
    _check_size(spec)
    _check_planner(spec)
    return spec


def _robot_section(robot: dict[str, Any], base: Path) -> tuple[dict[str, Any], Any]:
    """[robot]: the named robot, its model, tool and limits (and the limits, for the sections after)."""
    robot_name = robot.get("robot", "panda")
    if robot_name not in ("panda", "fr3"):
        raise TableError(f"grid spec: robot.robot = {robot_name!r} must be 'panda' or 'fr3'")
    f_t_ee = robot.get("f_t_ee")
    if f_t_ee is not None:
        if robot_name != "fr3" or not isinstance(f_t_ee, list):
            raise TableError("grid spec: robot.f_t_ee is a list of 3, 6 or 16 numbers, for robot = 'fr3'")
        try:
            matrix = parse_f_t_ee(",".join(repr(float(v)) for v in f_t_ee))
            if matrix is None:  # parse_f_t_ee gives None only for no text
                raise TypeError("no transform given")
            f_t_ee = tuple(float(v) for v in matrix.T.reshape(-1))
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
    if payload_mass > MAX_PAYLOAD_MASS:
        raise TableError(f"grid spec: robot.payload_mass = {payload_mass:g} kg is more than {MAX_PAYLOAD_MASS:g} kg, "
                         "more than any tool of these arms; give the tool's mass in kg")
    return {"urdf": urdf, "tool_frame": tool_frame, "limits": limits, "payload_mass": payload_mass,
            "robot": robot_name, "f_t_ee": f_t_ee}, lim


def _configuration_section(conf: dict[str, Any], lim: Any) -> dict[str, Any]:
    """[configuration]: the mode, its axes, q_ref, the IK settings and the posture tolerance."""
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
    return {"mode": mode, "config_axes": config_axes, "q_ref": q_ref, "ik_tolerance": ik_tol,
            "ik_posture_gain": ik_gain, "posture_tolerance": posture_tol}


def _material_section(mat: dict[str, Any], base: Path) -> dict[str, Any]:
    """[material]: material files (a discrete axis) or stiffness, damping and max_penetration (axes or fixed)."""
    materials: tuple[MaterialEntry, ...] = ()
    material_axes: tuple[Axis, ...] = ()
    fixed: dict[str, float] = {}
    if "files" in mat:
        others = [k for k in MATERIAL_PARAMETERS if k in mat]
        if others:
            raise TableError(f"grid spec: material.{others[0]} cannot be combined with material.files")
        materials = _read_materials(mat["files"], base)
    else:
        limits_of = {"stiffness": (1e-12, math.inf), "damping": (0.0, math.inf), "max_penetration": (0.0, MAX_PENETRATION)}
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
                axis = _range(f"material.{key}", value, key, AXIS_UNITS[key], low, high)
                if key == "stiffness" and axis.min <= 0:
                    raise TableError(f"grid spec: material.stiffness.min = {axis.min} N/m must be positive")
                axes.append(axis)
            else:
                v = _number(f"material.{key}", value, positive=key == "stiffness", non_negative=True)
                if v > high:
                    raise TableError(f"grid spec: material.{key} = {v:g} {AXIS_UNITS[key]} is past {high:g} "
                                     f"{AXIS_UNITS[key]} (give metres)")
                fixed[key] = v
        material_axes = tuple(axes)
        if not material_axes:
            raise TableError("grid spec: every material parameter is fixed; give one material file instead, "
                             "or make at least one of them a { min, max, count } axis")
    return {"materials": materials, "material_axes": material_axes, "material_fixed": fixed}


def _contact_section(contact: dict[str, Any]) -> dict[str, Any]:
    """[contact]: the normal (normalised), the desired and the largest contact force."""
    normal = _vector("contact.normal", contact.get("normal", [0.0, 0.0, -1.0]), 3)
    norm = math.sqrt(sum(v * v for v in normal))
    if norm < 1e-9:
        raise TableError("grid spec: contact.normal has no direction; give a non-zero 3-vector")
    normal = tuple(v / norm for v in normal)
    force = _number("contact.force", contact.get("force", 60.0), non_negative=True)
    force_max = contact.get("force_max")
    if force_max is not None:
        force_max = _number("contact.force_max", force_max, positive=True)
    return {"normal": normal, "force": force, "force_max": force_max}


def _planner_section(planner: dict[str, Any]) -> dict[str, Any]:
    """[planner]: horizon, step, solver and the between-samples mode."""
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
    return {"horizon": horizon, "dt": dt, "solver": solver, "between_samples": between}


def _build_section(build: dict[str, Any], slice_nodes: int) -> dict[str, Any]:
    """[build]: interior sub-samples, robust planning, chunk size and the node rule."""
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
    if node_rule != "min" and slice_nodes > MAX_PROGRAMME_NODES:
        raise TableError(f"grid spec: build.node_rule = {node_rule!r} solves one linear programme over the "
                         f"{slice_nodes} nodes of the continuous axes, more than the {MAX_PROGRAMME_NODES} it is "
                         "measured for (12 000 nodes: 15 s; 96 000 did not finish in 500 s): use fewer nodes "
                         "or node_rule = \"min\"")
    return {"interior": interior, "robust": robust, "chunk_size": chunk_size, "node_rule": node_rule}

def _check_planner(spec: GridSpec) -> None:
    """The planner's own validation of [planner] and [contact] (solver names, between-samples modes)."""
    planner_options(spec)


MAX_REFINED_POINTS = 20_000_000  # points of the refined lattice (nodes and midpoints) a build may hold in memory


def _check_size(spec: GridSpec) -> None:
    n_axes = len(spec.continuous_axes) + (1 if spec.discrete_materials else 0)
    if n_axes > MAX_AXES:
        raise TableError(f"grid spec: {n_axes} axes; a table holds at most {MAX_AXES} (fix some joints or "
                         "material parameters instead of giving them an axis)")
    refined = math.prod(2 * a.count - 1 for a in spec.continuous_axes) * max(1, len(spec.materials))
    if refined > MAX_REFINED_POINTS:
        raise TableError(f"grid spec: {spec.node_count()} nodes ({refined} points with the midpoints) is more "
                         f"than a build handles ({MAX_REFINED_POINTS} points); lower some axis counts")


def _read_materials(files: Any, base: Path) -> tuple[MaterialEntry, ...]:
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

