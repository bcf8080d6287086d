"""One grid axis, for the grid spec, the build and the table file alike.

A regular axis has ``count`` nodes evenly spaced from ``min`` to ``max`` and is
interpolated; a discrete axis (material files) is indexed by an integer
``0..count - 1`` and has one label per node.

Two coordinate formulas live here on purpose, side by side:

- :meth:`Axis.values` and :meth:`Axis.refined` are the coordinates the build
  solves at (``np.linspace``, nodes and midpoints); the table's values come
  from them, so they stay ``np.linspace`` to keep the table bytes of every
  build;
- :meth:`Axis.nodes` is the reader's formula ``min + (max - min) j / (count - 1)``
  (the C++ reader's too), used to describe, export and plot a table.

They agree to the last bit at most nodes (about 88 % of those of the grids in
the tests and docs, counts 2 to 60) and differ by a few roundings (at most 4
ulps of the larger bound) at the others. Lookups do not use either: they map a
coordinate to ``(x - min) / (max - min) (count - 1)``.
"""
from __future__ import annotations

import enum
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from impact.errors import TableError


class AxisKind(enum.IntEnum):
    """How an axis is queried: interpolated (regular) or indexed exactly (discrete)."""

    REGULAR = 0
    DISCRETE = 1


_RANGE_KEYS = ("name", "min", "max", "count", "unit")  # a regular axis in a grid spec's JSON


@dataclass(frozen=True)
class Axis:
    """One grid axis.

    A regular axis has ``count`` nodes evenly spaced from ``min`` to ``max``
    (inclusive; ``count == 1`` needs ``min == max``) and is interpolated. A
    discrete axis (e.g. material files) is indexed by an integer ``0..count-1``
    and has one label per node; its ``min``/``max`` are ``0``/``count - 1``.
    """

    name: str
    unit: str
    kind: AxisKind
    count: int
    min: float
    max: float
    labels: tuple[str, ...] = ()

    @staticmethod
    def regular(name: str, unit: str, min: float, max: float, count: int) -> Axis:
        return Axis(name, unit, AxisKind.REGULAR, int(count), float(min), float(max))

    @staticmethod
    def discrete(name: str, labels: Sequence[str], unit: str = "") -> Axis:
        labels = tuple(str(s) for s in labels)
        return Axis(name, unit, AxisKind.DISCRETE, len(labels), 0.0, float(len(labels) - 1), labels)

    # -- coordinates ------------------------------------------------------------
    def values(self) -> np.ndarray:
        """The build's node coordinates: ``np.linspace(min, max, count)`` (indices on a discrete axis)."""
        if self.kind == AxisKind.DISCRETE:
            return np.arange(self.count, dtype=np.float64)
        return np.linspace(self.min, self.max, self.count)

    def refined(self) -> np.ndarray:
        """The build's nodes and the midpoints between them: ``np.linspace`` of ``2 count - 1`` values."""
        if self.kind == AxisKind.DISCRETE:
            raise TableError(f"axis {self.name!r} is discrete; it has no midpoints")
        return np.linspace(self.min, self.max, 2 * self.count - 1)

    def nodes(self) -> np.ndarray:
        """Node coordinates (float64): ``min + (max - min) * j / (count - 1)``, the last one exactly ``max``;
        indices ``0..count-1`` for a discrete axis."""
        if self.kind == AxisKind.DISCRETE or self.count == 1:
            return np.arange(self.count, dtype=np.float64) + (self.min if self.kind == AxisKind.REGULAR else 0.0)
        nodes = self.min + (self.max - self.min) * np.arange(self.count, dtype=np.float64) / (self.count - 1)
        nodes[-1] = self.max  # exactly the bound (the formula can round past it)
        return nodes

    # -- JSON ---------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The axis as a table description shows it (``inspect``)."""
        out: dict[str, Any] = {"name": self.name, "unit": self.unit, "kind": self.kind.name.lower(),
                               "count": self.count}
        if self.kind == AxisKind.REGULAR:
            out.update(min=self.min, max=self.max)
        else:
            out["labels"] = list(self.labels)
        return out

    def range_dict(self) -> dict[str, Any]:
        """A regular axis as a grid spec's JSON stores it (``name, min, max, count, unit``)."""
        if self.kind != AxisKind.REGULAR:
            raise TableError(f"axis {self.name!r} is discrete; a grid spec stores only regular axes as ranges")
        return {"name": self.name, "min": self.min, "max": self.max, "count": self.count, "unit": self.unit}

    @staticmethod
    def from_range_dict(d: Mapping[str, Any]) -> Axis:
        """The inverse of :meth:`range_dict`; TypeError on other keys (as a dataclass constructor would)."""
        if sorted(d) != sorted(_RANGE_KEYS):
            raise TypeError(f"a stored axis has the keys {sorted(d)}; expected {sorted(_RANGE_KEYS)}")
        return Axis.regular(str(d["name"]), str(d["unit"]), d["min"], d["max"], d["count"])
