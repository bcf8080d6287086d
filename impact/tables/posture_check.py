"""The posture check of posture-checked lookups: measured joint angles against a table's node postures.

A table built with posture certification holds, per node, the joint angles of the build's inverse
kinematics (channels ``q_node_<i>``, rad) and the certified tolerance (``posture_tolerance``). A
lookup at a cell accepts the measured ``q`` when every recorded joint is within the smallest
tolerance of the cell's corners of its posture interpolated at the point (float32, as ``v_safe``);
the same decisions as ``Table::lookup_checked`` in C++ (``docs/tables.md``, "Posture").
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from functools import cached_property

import numpy as np

from impact.errors import TableError
from impact.tables.cells import reduce_many, reduce_rows
from impact.tables.layout import POSTURE_CHANNEL_PREFIX, DType, Status, TableContents


class PostureChannels:
    """The posture channels of a table: the joints they record and their flat float32 values."""

    def __init__(self, joints: tuple[int, ...], names: tuple[str, ...], flat: Mapping[str, np.ndarray],
                 source: str) -> None:
        self.joints = joints
        self.names = names
        self.source = source
        self._flat = flat
        self._tolerance = flat["posture_tolerance"]

    @cached_property
    def _stack(self) -> np.ndarray:
        """(nodes, joints) float32: one gather per scalar check (built on the first one)."""
        return np.ascontiguousarray(np.stack([self._flat[name] for name in self.names], axis=1))

    def require(self, n_angles: int) -> None:
        """TableError unless ``n_angles`` measured angles cover every recorded joint."""
        if n_angles <= max(self.joints, default=-1):
            raise TableError(f"{self.source}: a posture-checked lookup needs the measured angles of joints "
                             f"0..{max(self.joints)} (robot order), got {n_angles}")

    def check_one(self, corners: np.ndarray, ts: list[float], q: Sequence[float] | np.ndarray) -> Status:
        """``OK``, ``NOT_FINITE`` or ``POSTURE_MISMATCH`` for one cell (flat corner indices, float64 weights)."""
        self.require(len(q))
        tol = float(self._tolerance[corners].min())
        qhat = reduce_rows(self._stack[corners], ts).tolist()  # corner b in row b, all joints at once
        for k, j in enumerate(self.joints):
            qj = float(q[j])
            if not math.isfinite(qj):
                return Status.NOT_FINITE
            if not abs(qj - qhat[k]) <= tol:
                return Status.POSTURE_MISMATCH
        return Status.OK

    def check_many(self, corners: np.ndarray, weights: dict[int, np.ndarray], interp: Sequence[int],
                   qs: np.ndarray) -> np.ndarray:
        """Status codes (uint8) of :meth:`check_one` for (n, 2**m) corner indices and (n, nq) angles."""
        self.require(qs.shape[1])
        tol = self._tolerance[corners].min(axis=1).astype(np.float64)
        code = np.zeros(corners.shape[0], dtype=np.uint8)
        for j, name in zip(self.joints, self.names):
            qhat = reduce_many(self._flat[name][corners], weights, interp).astype(np.float64)
            qj = qs[:, j]
            with np.errstate(invalid="ignore"):
                bad = np.where(np.isfinite(qj), ~(np.abs(qj - qhat) <= tol), False)
            code = np.where((code == 0) & ~np.isfinite(qj), np.uint8(Status.NOT_FINITE), code)
            code = np.where((code == 0) & bad, np.uint8(Status.POSTURE_MISMATCH), code)
        return code


def posture_joint_channels(contents: TableContents) -> tuple[tuple[int, ...], tuple[str, ...]] | None:
    """Joint indices and names of the ``q_node_<i>`` channels, or None when the table has no posture data."""
    names = {c.name: c for c in contents.channels}
    if "posture_tolerance" not in names:
        return None
    found = []
    for c in contents.channels:
        if c.name.startswith(POSTURE_CHANNEL_PREFIX) and c.dtype == DType.FLOAT32:
            digits = c.name[len(POSTURE_CHANNEL_PREFIX):]
            if 1 <= len(digits) <= 2 and all(ch in "0123456789" for ch in digits) \
                    and str(int(digits)) == digits:
                found.append((int(digits), c.name))
    found.sort()
    return tuple(j for j, _ in found), tuple(n for _, n in found)


def posture_channels(contents: TableContents, flat: Mapping[str, np.ndarray],
                     source: str) -> PostureChannels | None:
    """The table's :class:`PostureChannels`, or None without posture data (a table built before certification)."""
    found = posture_joint_channels(contents)
    return None if found is None else PostureChannels(found[0], found[1], flat, source)
