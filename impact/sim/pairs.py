"""The paper's three contact pairs as simulation presets (ground-truth materials).

- ``foam``: rigid flat tool on a soft foam cube (like the paper's 0.16 m, 0.1 kg dice).
- ``suction``: flexible suction cup on the tool pressing on a rigid table (stiffer).
- ``soft-soft``: the suction cup on the foam cube. Two Kelvin-Voigt elements in
  series are not exactly a Kelvin-Voigt element; the preset uses the series
  combination of both stiffnesses and both dampings (``x1 x2 / (x1 + x2)``) as
  the simulated block, so its ``k`` and ``d`` are still exact ground truth.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from impact.errors import InputError


@dataclass(frozen=True)
class ContactPair:
    name: str
    stiffness: float  # k, N/m
    damping: float  # d, N s/m
    max_penetration: float  # suggested allowed deformation z_max, m
    description: str


def series(a: float, b: float) -> float:
    """Series combination ``a b / (a + b)`` of two springs (or two dashpots)."""
    return a * b / (a + b)


FOAM = ContactPair("foam", 1000.0, 20.0, 0.04, "rigid flat tool on a soft foam cube (0.16 m dice)")
SUCTION = ContactPair("suction", 4000.0, 30.0, 0.015, "flexible suction cup on a rigid table")
SOFT_SOFT = ContactPair(
    "soft-soft", series(FOAM.stiffness, SUCTION.stiffness), series(FOAM.damping, SUCTION.damping), 0.05,
    "suction cup on the foam cube (series combination)",
)
PAIRS: dict[str, ContactPair] = {p.name: p for p in (FOAM, SUCTION, SOFT_SOFT)}


def contact_pair(name: str, stiffness: float | None = None, damping: float | None = None,
                 max_penetration: float | None = None) -> ContactPair:
    """A preset by name, or ``custom`` with the given ``stiffness`` and ``damping``."""
    if name == "custom":
        if stiffness is None or damping is None:
            raise InputError("--pair custom needs --stiffness K (N/m) and --damping D (N s/m)")
        z_max = 0.03 if max_penetration is None else float(max_penetration)
        if not (math.isfinite(stiffness) and stiffness > 0 and math.isfinite(damping) and damping >= 0
                and math.isfinite(z_max) and z_max > 0):
            raise InputError(f"--pair custom: k = {stiffness} N/m and z_max = {z_max} m must be positive and d = "
                             f"{damping} N s/m zero or positive, all finite")
        return ContactPair("custom", float(stiffness), float(damping), z_max, "custom material")
    if name not in PAIRS:
        raise InputError(f"unknown contact pair {name!r}; choose one of {', '.join([*PAIRS, 'custom'])}")
    pair = PAIRS[name]
    if stiffness is not None or damping is not None or max_penetration is not None:
        raise InputError(f"--stiffness, --damping and --max-penetration are for --pair custom; {name!r} has "
                         f"k = {pair.stiffness} N/m, d = {pair.damping} N s/m, z_max = {pair.max_penetration} m")
    return pair
