"""Tool motion of a joint stream, computed once per sample for every fit of one identification.

Not used by ``identify_log`` any more: since the forward kinematics went by columns (about four
times faster), each fit computes its windows' motion again rather than hold 16 MiB across the
delay refits (the bench log). Kept, tested, for a caller that would rather spend memory than time.

The delay scan refits the log several times (the first fit, one or two refinements,
the final fit) over contact windows that differ by a sample or two; each fit needs the
forward kinematics of the same joint samples. The plain way calls
:func:`impact.identify.kinematics.tool_motion` each time; this memo calls it only for
the samples the previous call did not hold, and keeps the motion of the latest call's
samples only, in that call's order: the arrays it returns *are* what it keeps (no copy
beside them; callers only read them). Every sample's motion is computed on its own, so
the values are the same bits either way (``tests/test_identify_motion_memo.py``).
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from impact.identify.kinematics import tool_motion
from impact.robot import RobotModel

Motion = tuple[np.ndarray, "np.ndarray | None", "np.ndarray | None"]


def _compact(rows: np.ndarray, n: int) -> np.ndarray:
    """A copy of ``rows`` in the smallest index type that holds ``n`` rows (half the memory)."""
    return rows.astype(np.int32) if n < 2**31 else rows.copy()


@dataclass(frozen=True)
class _Entry:
    """The motion at ``rows`` (the latest call's samples, in its order)."""

    rows: np.ndarray
    pos: np.ndarray
    vel: np.ndarray | None
    rot: np.ndarray | None


def _regather(entry: _Entry, rows: np.ndarray, n: int, compute: Callable[[np.ndarray], Motion]) -> _Entry:
    """The entry of ``rows``: the samples ``entry`` holds copied, the others computed. ``entry`` is
    consumed: each of its arrays is let go as soon as its successor is made (the caller keeps no
    reference), so that only one old and one new array are held at a time."""
    slot = np.full(n, -1, dtype=np.int32)
    slot[entry.rows] = np.arange(len(entry.rows), dtype=np.int32)
    at = slot[rows]
    del slot
    olds: list[np.ndarray | None] = [entry.pos, entry.vel, entry.rot]
    del entry
    missing = np.flatnonzero(at < 0)
    new = compute(rows[missing]) if len(missing) else None
    at[missing] = 0  # gathered from row 0, then written over
    out: list[np.ndarray | None] = []
    for k in range(3):
        old, olds[k] = olds[k], None
        if old is None:
            out.append(None)
            continue
        arr = np.empty((len(rows), *old.shape[1:]))
        np.take(old, at, axis=0, out=arr)  # straight into the new array, no gathered copy beside it
        del old
        if new is not None:
            arr[missing] = new[k]
        out.append(arr)
    return _Entry(_compact(rows, n), out[0], out[1], out[2])  # type: ignore[arg-type]  # pos is never None


@dataclass
class MotionMemo:
    """``at(rows, frame)`` = ``tool_motion(robot, q, qd, frame, rows=rows)``, each sample computed once
    for successive calls over overlapping rows (the latest call's samples kept, not the whole stream's)."""

    robot: RobotModel
    q: np.ndarray
    qd: np.ndarray | None
    _entries: dict[int | None, _Entry] = field(default_factory=dict)

    def at(self, rows: np.ndarray, rotation_frame: int | None = None) -> Motion:
        rows = np.asarray(rows, dtype=np.intp)
        entry = self._entries.get(rotation_frame)

        def compute(some: np.ndarray) -> Motion:
            return tool_motion(self.robot, self.q, self.qd, rotation_frame, rows=some)

        if entry is None:
            entry = _Entry(_compact(rows, len(self.q)), *compute(rows))
        elif not (len(entry.rows) == len(rows) and np.array_equal(entry.rows, rows)):
            # popped, so that each old array is let go as its successor is made (a caller may still read them)
            del entry
            entry = _regather(self._entries.pop(rotation_frame), rows, len(self.q), compute)
        self._entries[rotation_frame] = entry
        return entry.pos, entry.vel, entry.rot
