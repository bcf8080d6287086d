"""The lattice of a build: the table's axes, the refined points the build solves and their split into chunks.

Every axis is refined by 2 (a midpoint between neighbouring nodes); ``build.interior`` picks which points of
the refined lattice are solved by the number of midpoint coordinates they have (impact.tables.conservative).
Chunks are runs of configuration points in C order (``build.chunk_size`` each), the unit of parallel work
and of resume.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from impact.tables.conservative import allowed_odd_counts, refined_shape
from impact.tables.format import Axis
from impact.tables.grid_spec import GridSpec


@dataclass(frozen=True)
class Lattice:
    """Axes of the table and the refined lattice of points that the build solves."""

    spec: GridSpec
    axes: tuple[Axis, ...]
    continuous: tuple[bool, ...]
    counts: tuple[int, ...]
    refined: tuple[int, ...]  # refined-lattice shape over all axes
    n_config: int  # number of configuration axes (the first axes)
    config_points: np.ndarray  # (P, n_config) refined indices of configuration points to solve, C order
    allowed: frozenset[int]  # allowed numbers of midpoint coordinates

    @property
    def material_shape(self) -> tuple[int, ...]:
        return self.refined[self.n_config:]

    @property
    def chunk_count(self) -> int:
        return max(1, math.ceil(len(self.config_points) / self.spec.chunk_size))

    def material_points(self, config_odd: int) -> np.ndarray:
        """Refined indices of the material points solved at a configuration point with ``config_odd`` midpoints."""
        shape = self.material_shape
        grid = np.indices(shape).reshape(len(shape), -1).T
        cont = self.continuous[self.n_config:]
        odd = np.zeros(len(grid), dtype=int)
        for j, c in enumerate(cont):
            if c:
                odd += grid[:, j] % 2
        keep = np.isin(config_odd + odd, sorted(self.allowed))
        chosen: np.ndarray = grid[keep]
        return chosen

    def chunk(self, index: int) -> np.ndarray:
        size = self.spec.chunk_size
        return self.config_points[index * size:(index + 1) * size]

    def sample_count(self) -> int:
        """Number of MPC solves of the whole build."""
        odd = (self.config_points % 2).sum(axis=1)
        per = {o: len(self.material_points(int(o))) for o in np.unique(odd)}
        return int(sum(per[int(o)] for o in odd))

    def config_value(self, index: np.ndarray) -> np.ndarray:
        """Coordinates (m or rad) of a refined configuration index."""
        return np.array([a.refined()[i] for a, i in zip(self.spec.config_axes, index, strict=True)])


def lattice(spec: GridSpec) -> Lattice:
    """The axes of ``spec`` and the configuration points its build solves."""
    axes: list[Axis] = list(spec.config_axes)  # regular axes already (impact.tables.axis)
    continuous = [True] * len(spec.config_axes)
    if spec.discrete_materials:
        axes.append(Axis.discrete("material", [m.label for m in spec.materials]))
        continuous.append(False)
    else:
        axes.extend(spec.material_axes)
        continuous.extend([True] * len(spec.material_axes))
    counts = tuple(a.count for a in axes)
    refined = refined_shape(counts, continuous)
    allowed = allowed_odd_counts(spec.interior, sum(continuous))
    n_config = len(spec.config_axes)
    grid = np.indices(refined[:n_config]).reshape(n_config, -1).T
    config_odd = (grid % 2).sum(axis=1)
    n_material_cont = sum(continuous[n_config:])
    # A configuration point is solved if some material point completes an allowed midpoint count.
    needed = np.zeros(len(grid), dtype=bool)
    for total in allowed:
        needed |= (config_odd <= total) & (total - config_odd <= n_material_cont)
    return Lattice(spec, tuple(axes), tuple(continuous), counts, refined, n_config, grid[needed], allowed)
