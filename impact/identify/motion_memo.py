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
    pos: np.ndarray
    vel: np.ndarray | None
    rot: np.ndarray | None
    done: np.ndarray  # bool per sample


@dataclass
class MotionMemo:
    """``at(rows, frame)`` = ``tool_motion(robot, q, qd, frame, rows=rows)``, each sample computed once."""

    robot: RobotModel
    q: np.ndarray
    qd: np.ndarray | None
    _entries: dict[int | None, _Entry] = field(default_factory=dict)

    def at(self, rows: np.ndarray, rotation_frame: int | None = None
           ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        entry = self._entries.get(rotation_frame)
        if entry is None:
            n = len(self.q)
            entry = _Entry(np.empty((n, 3)), None if self.qd is None else np.empty((n, 3)),
                           None if rotation_frame is None else np.empty((n, 3, 3)), np.zeros(n, dtype=bool))
            self._entries[rotation_frame] = entry
        rows = np.asarray(rows, dtype=np.intp)
        todo = np.zeros(len(entry.done), dtype=bool)
        todo[rows] = True
        missing = np.flatnonzero(todo & ~entry.done)  # = np.unique(rows[~done[rows]]), without sorting
        if len(missing):
            pos, vel, rot = tool_motion(self.robot, self.q, self.qd, rotation_frame, rows=missing)
            entry.pos[missing] = pos
            if entry.vel is not None and vel is not None:
                entry.vel[missing] = vel
            if entry.rot is not None and rot is not None:
                entry.rot[missing] = rot
            entry.done[missing] = True
        return (entry.pos[rows], None if entry.vel is None else entry.vel[rows],
                None if entry.rot is None else entry.rot[rows])
