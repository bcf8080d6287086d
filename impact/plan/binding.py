"""Which limit bounds the safe pre-impact velocity.

:class:`Binding` is a small integer code for tables; :func:`describe` turns a code
and the joint it concerns into text such as ``"panda_joint4 torque"``.
"""
from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from functools import lru_cache


class Binding(IntEnum):
    """The kind of limit that binds at the optimum (0: none, the problem is infeasible)."""

    NONE = 0
    PENETRATION = 1  # z <= z_max
    VELOCITY = 2  # a joint velocity limit, through zd_min/zd_max
    TORQUE = 3  # a joint torque limit, through the polygon
    ACCELERATION = 4  # a joint acceleration limit, through the polygon
    FORCE = 5  # f <= f_max
    CONTACT = 6  # unilateral contact: f >= 0 or z >= 0
    CARTESIAN = 7  # Cartesian velocity or acceleration limit of the tool


@dataclass(frozen=True)
class LimitSource:
    """One limit: its kind, the joint it belongs to (-1 for none) and its side (+1 upper, -1 lower)."""

    kind: Binding
    joint: int = -1
    side: int = 1

    @property
    def code(self) -> int:
        return encode(self.kind, self.joint, self.side)

    def describe(self, joint_names: tuple[str, ...] | list[str]) -> str:
        side = "upper" if self.side > 0 else "lower"
        name = joint_names[self.joint] if 0 <= self.joint < len(joint_names) else ""
        if self.kind is Binding.TORQUE:
            return f"{name} torque ({side} limit)"
        if self.kind is Binding.ACCELERATION:
            return f"{name} acceleration ({side} limit)"
        if self.kind is Binding.VELOCITY:
            return f"{name} velocity ({side} limit)"
        if self.kind is Binding.PENETRATION:
            return "maximum penetration z_max"
        if self.kind is Binding.FORCE:
            return "maximum contact force f_max"
        if self.kind is Binding.CONTACT:
            return "unilateral contact (f >= 0 or z >= 0)"
        if self.kind is Binding.CARTESIAN:
            return "Cartesian tool limit"
        return "none (infeasible)"


def encode(kind: Binding, joint: int = -1, side: int = 1) -> int:
    """An integer code of a limit, for arrays of constraint rows: ``kind*1000 + 2*(joint+1) + (side > 0)``."""
    return int(kind) * 1000 + 2 * (joint + 1) + (1 if side > 0 else 0)


@lru_cache(maxsize=1024)  # LimitSource is immutable: one per code
def decode(code: int) -> LimitSource:
    rest = int(code) % 1000
    return LimitSource(Binding(int(code) // 1000), rest // 2 - 1, 1 if rest % 2 else -1)
