"""Hardware limits of the robot (manufacturer's tables), and limit files.

All values SI: rad, rad/s, rad/s^2, rad/s^3, N m, N m/s; Cartesian m/s, m/s^2,
m/s^3. Lower bounds are the negatives of the maxima except joint positions.
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path

import numpy as np

from impact.errors import InputError

if sys.version_info >= (3, 11):
    import tomllib
else:  # Python 3.10 (ROS 2 Humble): tomli is the same parser, declared for it in pyproject.toml
    import tomli as tomllib

PANDA_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))


@dataclass(frozen=True)
class CartesianLimits:
    """Translational and rotational limits of the tool (Franka's Cartesian table)."""

    velocity: float  # m/s
    acceleration: float  # m/s^2
    jerk: float  # m/s^3
    angular_velocity: float  # rad/s
    angular_acceleration: float  # rad/s^2
    angular_jerk: float  # rad/s^3


@dataclass(frozen=True)
class JointLimits:
    """Joint-space limits of one arm, joint order as ``joint_names``."""

    name: str
    joint_names: tuple[str, ...]
    q_min: np.ndarray  # rad
    q_max: np.ndarray  # rad
    qd_max: np.ndarray  # rad/s
    qdd_max: np.ndarray  # rad/s^2
    jerk_max: np.ndarray  # rad/s^3
    tau_max: np.ndarray  # N m
    tau_rate_max: float  # N m/s, every joint
    cartesian: CartesianLimits | None = field(default=None)

    @property
    def n(self) -> int:
        return len(self.joint_names)

    def scaled(self, torque: float = 1.0, velocity: float = 1.0, acceleration: float = 1.0) -> "JointLimits":
        """A copy with the torque, velocity and acceleration limits multiplied by factors."""
        return replace(
            self,
            tau_max=self.tau_max * torque,
            qd_max=self.qd_max * velocity,
            qdd_max=self.qdd_max * acceleration,
        )


def _arr(values: list[float]) -> np.ndarray:
    a = np.array(values, dtype=float)
    a.setflags(write=False)
    return a


def preset_limits(name: str) -> JointLimits:
    """The limit table of a named robot (``panda`` or ``fr3``)."""
    try:
        return PRESETS[name.lower()]
    except KeyError:
        raise InputError(f"unknown limits preset {name!r}; choose one of {', '.join(PRESETS)}") from None


JOINT_KEYS = ("q_min", "q_max", "qd_max", "qdd_max", "jerk_max", "tau_max")
UNITS = {"q_min": "rad", "q_max": "rad", "qd_max": "rad/s", "qdd_max": "rad/s^2", "jerk_max": "rad/s^3",
         "tau_max": "N m", "tau_rate_max": "N m/s"}
_CARTESIAN_UNIT = {"velocity": "m/s", "acceleration": "m/s^2", "jerk": "m/s^3", "angular_velocity": "rad/s",
                   "angular_acceleration": "rad/s^2", "angular_jerk": "rad/s^3"}


def _finite_number(path: Path, key: str, value: object, unit: str) -> float:
    """A TOML number that is finite (a boolean is not a number here, although Python says it is an int)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        shown = ("true" if value else "false") if isinstance(value, bool) else repr(value)  # as written in TOML
        raise InputError(f"limits file {path}: {key} = {shown} must be a finite number ({unit}); fix the file")
    return float(value)


def _positive(path: Path, key: str, value: object, unit: str) -> float:
    v = _finite_number(path, key, value, unit)
    if v <= 0:
        raise InputError(f"limits file {path}: {key} = {v} {unit} must be positive; a limit of zero or below "
                         "allows no motion at all, fix the file")
    return v


def _joint_array(path: Path, key: str, values: object, names: tuple[str, ...]) -> np.ndarray:
    if not isinstance(values, list) or len(values) != len(names):
        raise InputError(f"limits file {path}: {key} must list {len(names)} numbers, one per joint")
    check = _finite_number if key in ("q_min", "q_max") else _positive
    return _arr([check(path, f"{key}[{i}] (joint {names[i]})", v, UNITS[key]) for i, v in enumerate(values)])


def load_limits(path: Path | str) -> JointLimits:
    """Read a limits TOML file.

    Layout: top-level ``name``, ``joint_names`` (list), one list per key of
    ``q_min, q_max, qd_max, qdd_max, jerk_max, tau_max`` (SI units), and
    ``tau_rate_max``; an optional ``[cartesian]`` table with the fields of
    :class:`CartesianLimits`. Every value must be a finite number, every
    maximum positive and ``q_min < q_max`` for every joint: a NaN or infinite
    limit would silently drop that limit from the plan (InputError naming the
    key and the joint index).
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"limits file {path} not found") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise InputError(f"limits file {path} is not valid TOML: {exc}") from None
    known = {"name", "joint_names", "tau_rate_max", "cartesian", *JOINT_KEYS}
    unknown = sorted(set(data) - known)
    if unknown:
        raise InputError(f"limits file {path}: unknown key(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}")
    missing = [k for k in ("joint_names", "tau_rate_max", *JOINT_KEYS) if k not in data]
    if missing:
        raise InputError(f"limits file {path}: missing key(s) {', '.join(missing)}")
    raw_names = data["joint_names"]
    if (not isinstance(raw_names, list) or not raw_names or not all(isinstance(n, str) and n for n in raw_names)
            or len(set(raw_names)) != len(raw_names)):
        raise InputError(f"limits file {path}: joint_names must be a non-empty list of distinct joint names")
    names = tuple(raw_names)
    arrays = {key: _joint_array(path, key, data[key], names) for key in JOINT_KEYS}
    for i, (lo, hi) in enumerate(zip(arrays["q_min"], arrays["q_max"], strict=True)):
        if not lo < hi:
            raise InputError(f"limits file {path}: q_min[{i}] = {lo} rad must be below q_max[{i}] = {hi} rad "
                             f"(joint {names[i]}); fix the file")
    tau_rate_max = _positive(path, "tau_rate_max", data["tau_rate_max"], UNITS["tau_rate_max"])
    cart = data.get("cartesian")
    cartesian = None
    if cart is not None and cart != {}:  # an empty [cartesian] table means none
        if not isinstance(cart, dict):
            raise InputError(f"limits file {path}: [cartesian] must be a table of {', '.join(_CARTESIAN_UNIT)}")
        wrong = sorted(set(cart) ^ set(_CARTESIAN_UNIT))
        if wrong:
            raise InputError(f"limits file {path}: [cartesian] needs exactly the keys {', '.join(_CARTESIAN_UNIT)}; "
                             f"unknown or missing: {', '.join(wrong)}")
        cartesian = CartesianLimits(**{k: _positive(path, f"cartesian.{k}", cart[k], u)
                                       for k, u in _CARTESIAN_UNIT.items()})
    name = data.get("name", path.stem)
    if not isinstance(name, str):
        raise InputError(f"limits file {path}: name = {name!r} must be a string")
    return JointLimits(name=name, joint_names=names, tau_rate_max=tau_rate_max, cartesian=cartesian, **arrays)


def _preset(file_name: str) -> JointLimits:
    """A manufacturer's table shipped with the package (``impact/data/*_limits.toml``, read as any limits file)."""
    return load_limits(Path(str(resources.files("impact") / "data" / file_name)))


PANDA_LIMITS = _preset("panda_limits.toml")  # Franka's "Limits for Panda"
FR3_LIMITS = _preset("fr3_limits.toml")  # Franka's "Limits for Franka Research 3" (the source's URL in the file)
PRESETS = {"panda": PANDA_LIMITS, "fr3": FR3_LIMITS}
