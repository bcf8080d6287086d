"""Unilateral Kelvin-Voigt contact: a flat block of soft material.

The block is the half-space behind a plane through ``surface`` with unit
normal ``n`` pointing *into* the material (``shared/spec/model.md``). At a tool
position ``p`` moving with velocity ``v``:

- penetration ``z = n^T (p - surface)`` (contact when ``z > 0``), ``zd = n^T v``;
- force magnitude ``f = max(0, k z + d zd)`` in contact, else ``0`` (the
  material pushes, it never pulls, so contact ends as soon as the tool leaves);
- the force of the material on the robot's tool is ``-f n``.

The same block describes the three contact pairs of the paper (rigid tool on
soft object, soft tool on rigid object, soft on soft): only ``k`` and ``d`` differ.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from impact.errors import InputError


@dataclass(frozen=True)
class ContactState:
    """The contact at one instant (ground truth of the simulation)."""

    z: float  # penetration along n, m (negative: distance to the surface)
    zd: float  # penetration rate n^T v, m/s
    f: float  # normal force magnitude, N, >= 0
    force: np.ndarray  # (3,) force of the material on the tool, N, base frame (= -f n)

    @property
    def in_contact(self) -> bool:
        """True when the tool is inside the material (``z > 0``)."""
        return self.z > 0.0


@dataclass(frozen=True)
class KelvinVoigtBlock:
    """A plane of material with stiffness ``k`` (N/m) and damping ``d`` (N s/m)."""

    stiffness: float  # k, N/m
    damping: float  # d, N s/m
    surface: np.ndarray = field(default_factory=lambda: np.zeros(3))  # a point of the undeformed surface, m
    normal: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -1.0]))  # unit, into the material

    def __post_init__(self) -> None:
        if not np.isfinite(self.stiffness) or self.stiffness <= 0.0:
            raise InputError(f"stiffness k = {self.stiffness} N/m must be positive")
        if not np.isfinite(self.damping) or self.damping < 0.0:
            raise InputError(f"damping d = {self.damping} N s/m must be zero or positive")
        surface = np.asarray(self.surface, dtype=float).reshape(3)
        normal = np.asarray(self.normal, dtype=float).reshape(3)
        norm = float(np.linalg.norm(normal))
        if not np.isfinite(norm) or norm < 1e-12:
            raise InputError(f"contact normal {normal.tolist()} has no direction; give a non-zero 3-vector")
        object.__setattr__(self, "surface", surface)
        object.__setattr__(self, "normal", normal / norm)

    def penetration(self, position: np.ndarray) -> float:
        """``z = n^T (p - surface)``, m (positive inside the material)."""
        return float(self.normal @ (np.asarray(position, dtype=float) - self.surface))

    def force_magnitude(self, z: float, zd: float) -> float:
        """``f = max(0, k z + d zd)`` for ``z > 0``, else 0 (spec: Kelvin-Voigt, unilateral)."""
        if z <= 0.0:
            return 0.0
        return max(0.0, self.stiffness * z + self.damping * zd)

    def evaluate(self, position: np.ndarray, velocity: np.ndarray) -> ContactState:
        """Penetration, rate and force at tool position ``p`` (m) and velocity ``v`` (m/s)."""
        z = self.penetration(position)
        zd = float(self.normal @ np.asarray(velocity, dtype=float))
        f = self.force_magnitude(z, zd)
        return ContactState(z=z, zd=zd, f=f, force=-f * self.normal)

    def stored_energy(self, z: float) -> float:
        """Elastic energy ``k z^2 / 2`` of the spring at penetration ``z`` (0 outside), J."""
        return 0.5 * self.stiffness * z * z if z > 0.0 else 0.0
