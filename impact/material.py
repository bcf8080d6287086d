"""Material files: the Kelvin-Voigt parameters of one contact pair (TOML).

Layout (written by ``impact identify``, read by ``impact plan`` and tables)::

    [material]
    name = "foam_cube"
    stiffness = 1000.0          # k, N/m
    damping = 20.0              # d, N s/m
    max_penetration = 0.05      # z_max, m

    [fit]                       # optional: statistics of the identification
    stiffness_ci95 = [990.0, 1010.0]
    damping_ci95 = [19.5, 20.5]
    ...

    [provenance]                # optional: inputs, topics, package version
"""
from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomli_w

from impact.atomic import write_text_atomic
from impact.bounds import MAX_PENETRATION
from impact.errors import InputError

if sys.version_info >= (3, 11):
    import tomllib
else:  # Python 3.10 (ROS 2 Humble): tomli is the same parser, declared for it in pyproject.toml
    import tomli as tomllib


@dataclass(frozen=True)
class Material:
    """Kelvin-Voigt contact: ``f = k z + d zd`` for ``0 <= z <= max_penetration``."""

    name: str
    stiffness: float  # k, N/m
    damping: float  # d, N s/m
    max_penetration: float  # z_max, m
    stiffness_ci95: tuple[float, float] | None = None  # N/m
    damping_ci95: tuple[float, float] | None = None  # N s/m

    def __post_init__(self) -> None:
        check_physical(self.stiffness, self.damping, self.max_penetration, self.name)
        check_interval(self.stiffness_ci95, self.stiffness, "stiffness", "N/m", self.name)
        check_interval(self.damping_ci95, self.damping, "damping", "N s/m", self.name)

    def with_parameters(self, stiffness: float, damping: float) -> Material:
        """The same material with other stiffness and damping (no intervals)."""
        return Material(self.name, stiffness, damping, self.max_penetration)

    def as_floats(self) -> Material:
        """The same material with every value a float (a TOML ``stiffness = 1000`` is read as an int)."""
        return Material(self.name, float(self.stiffness), float(self.damping), float(self.max_penetration),
                        interval_of(self.stiffness_ci95), interval_of(self.damping_ci95))


def interval_of(value: Sequence[float] | None) -> tuple[float, float] | None:
    """A 95 % interval as a tuple of two floats (JSON stores it as a list), or None."""
    return None if value is None else (float(value[0]), float(value[1]))


def check_physical(stiffness: float, damping: float, max_penetration: float, name: str = "material") -> None:
    """Raise InputError unless ``k > 0``, ``d >= 0``, ``z_max >= 0``, all finite."""
    values = {"stiffness": stiffness, "damping": damping, "max_penetration": max_penetration}
    for key, value in values.items():
        # bool is an int in Python: `stiffness = true` would otherwise be read as 1 N/m
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise InputError(f"{name}: {key} = {_show(value)} is not a finite number ({_UNITS[key]}); give its value")
    if stiffness <= 0:
        raise InputError(f"{name}: stiffness must be positive (N/m), got {stiffness}")
    if damping < 0:
        raise InputError(f"{name}: damping must be zero or positive (N s/m), got {damping}")
    if max_penetration < 0:
        raise InputError(f"{name}: max_penetration must be zero or positive (m), got {max_penetration}")
    if max_penetration > MAX_PENETRATION:
        raise InputError(f"{name}: max_penetration = {max_penetration:g} m is past {MAX_PENETRATION:g} m, more than "
                         "any soft material deforms under a robot tool (a depth in millimetres read as metres? 20 mm is 0.02)")


_UNITS = {"stiffness": "N/m", "damping": "N s/m", "max_penetration": "m"}


def _show(value: Any) -> str:
    """A value as the user wrote it in TOML (``true``, not Python's ``True``)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value)


def check_interval(interval: tuple[float, float] | None, nominal: float, key: str, unit: str,
                   name: str = "material") -> None:
    """Raise InputError unless a 95 % interval is two finite, ordered numbers that contain the nominal value.

    A box that excludes its own nominal point is not a confidence interval of that estimate (robust
    planning over it could give more than the nominal plan); such a file is refused, not repaired.
    """
    if interval is None:
        return
    if len(interval) != 2 or not all(
            not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v) for v in interval):
        raise InputError(f"{name}: {key}_ci95 = {list(interval)!r} must be two finite numbers ({unit})")
    low, high = interval
    if low > high:
        raise InputError(f"{name}: {key}_ci95 = [{low}, {high}] {unit} has its bounds swapped; write [low, high]")
    if not low <= nominal <= high:
        raise InputError(
            f"{name}: {key}_ci95 = [{low}, {high}] {unit} does not contain the nominal {key} {nominal} {unit}; "
            "an interval must surround its estimate: identify the material again (`impact identify`) or fix the file"
        )


def _interval(fit: dict[str, Any], key: str, path: Path) -> tuple[float, float] | None:
    value = fit.get(key)
    if value is None:
        return None
    if not isinstance(value, list) or len(value) != 2 or not all(
            not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v) for v in value):
        raise InputError(f"material file {path}: [fit] {key} = {_show(value)} must be a list of two finite numbers")
    low, high = float(value[0]), float(value[1])
    if low > high:
        raise InputError(f"material file {path}: [fit] {key} = [{low}, {high}] has its bounds swapped; "
                         "write [low, high]")
    return low, high


def read_material(path: Path | str) -> Material:
    """Read a material file; InputError naming what is missing or wrong."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"material file {path} not found") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise InputError(f"material file {path} is not a valid TOML file: {exc}") from None
    table = data.get("material")
    if not isinstance(table, dict):
        raise InputError(f"material file {path} has no [material] table; write one with `impact identify -o`")
    missing = [k for k in ("stiffness", "damping", "max_penetration") if k not in table]
    if missing:
        raise InputError(f"material file {path}: [material] lacks {', '.join(missing)}")
    fit = data.get("fit", {})
    if not isinstance(fit, dict):
        raise InputError(f"material file {path}: fit = {_show(fit)} must be a [fit] table")
    stiffness_ci95, damping_ci95 = _interval(fit, "stiffness_ci95", path), _interval(fit, "damping_ci95", path)
    try:
        return Material(
            name=str(table.get("name", path.stem)),
            stiffness=table["stiffness"],
            damping=table["damping"],
            max_penetration=table["max_penetration"],
            stiffness_ci95=stiffness_ci95,
            damping_ci95=damping_ci95,
        )
    except InputError as exc:
        raise InputError(f"material file {path}: {exc}") from None


@dataclass
class MaterialDocument:
    """A material with the optional ``[fit]`` and ``[provenance]`` tables, as written to disk."""

    material: Material
    fit: dict[str, Any] = field(default_factory=dict)
    provenance: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        m = self.material
        doc: dict[str, Any] = {
            "material": {
                "name": m.name,
                "stiffness": m.stiffness,
                "damping": m.damping,
                "max_penetration": m.max_penetration,
            }
        }
        fit = dict(self.fit)
        if m.stiffness_ci95 is not None:
            fit.setdefault("stiffness_ci95", list(m.stiffness_ci95))
        if m.damping_ci95 is not None:
            fit.setdefault("damping_ci95", list(m.damping_ci95))
        if fit:
            doc["fit"] = fit
        if self.provenance:
            doc["provenance"] = self.provenance
        return doc

    def to_toml(self) -> str:
        header = "# impact material file: Kelvin-Voigt f = k z + d zd; SI units (N/m, N s/m, m)\n"
        return header + tomli_w.dumps(_drop_none(self.to_dict()))


def _drop_none(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _drop_none(v) for k, v in value.items() if v is not None}
    if isinstance(value, list):
        return [_drop_none(v) for v in value]
    return value


def write_material(path: Path | str, document: MaterialDocument, force: bool = False) -> None:
    """Write a material file atomically."""
    write_text_atomic(path, document.to_toml(), force)
