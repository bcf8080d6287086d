"""Tool motion of a joint stream, computed once per sample for every fit of one identification.

The delay scan refits the log several times (the first fit, one or two refinements,
the final fit) over contact windows that differ by a sample or two; each fit needs the
forward kinematics of the same joint samples. The plain way calls
:func:`impact.identify.kinematics.tool_motion` each time; this memo calls it only for
the samples not computed yet and keeps the results (one array per quantity over the
whole stream). Every sample's motion is computed on its own, so the values are the same
bits either way (``tests/test_identify_motion_memo.py``).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from impact.identify.kinematics import tool_motion
from impact.robot import RobotModel


@dataclass
class _Entry:
    """The samples computed so far, in the order computed; ``slot`` says where each sample is."""

    slot: np.ndarray  # (N,) int32, each sample's row in the arrays below, -1 when not computed yet
    pos: np.ndarray
    vel: np.ndarray | None
    rot: np.ndarray | None

    def add(self, rows: np.ndarray, pos: np.ndarray, vel: np.ndarray | None, rot: np.ndarray | None) -> None:
        self.slot[rows] = np.arange(len(self.pos), len(self.pos) + len(rows), dtype=np.int32)
        self.pos = np.concatenate([self.pos, pos])
        self.vel = None if self.vel is None or vel is None else np.concatenate([self.vel, vel])
        self.rot = None if self.rot is None or rot is None else np.concatenate([self.rot, rot])


@dataclass
class MotionMemo:
    """``at(rows, frame)`` = ``tool_motion(robot, q, qd, frame, rows=rows)``, each sample computed once
    (and kept for the samples asked for only, not the whole stream)."""

    robot: RobotModel
    q: np.ndarray
    qd: np.ndarray | None
    _entries: dict[int | None, _Entry] = field(default_factory=dict)

    def at(self, rows: np.ndarray, rotation_frame: int | None = None
           ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        entry = self._entries.get(rotation_frame)
        if entry is None:
            entry = _Entry(np.full(len(self.q), -1, dtype=np.int32), np.empty((0, 3)),
                           None if self.qd is None else np.empty((0, 3)),
                           None if rotation_frame is None else np.empty((0, 3, 3)))
            self._entries[rotation_frame] = entry
        rows = np.asarray(rows, dtype=np.intp)
        todo = np.zeros(len(entry.slot), dtype=bool)
        todo[rows] = True
        missing = np.flatnonzero(todo & (entry.slot < 0))  # = np.unique of the rows not computed yet
        if len(missing):
            entry.add(missing, *tool_motion(self.robot, self.q, self.qd, rotation_frame, rows=missing))
        at = entry.slot[rows]
        return (entry.pos[at], None if entry.vel is None else entry.vel[at],
                None if entry.rot is None else entry.rot[at])
