"""The forward-kinematics memo of identify against tool_motion called directly."""
from __future__ import annotations

import numpy as np

from impact.identify.kinematics import tool_motion
from impact.identify.motion_memo import MotionMemo


def test_memo_gives_the_same_bits_as_tool_motion(robot) -> None:
    rng = np.random.default_rng(5)
    q0 = np.array([0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398])
    q = q0 + rng.normal(0, 0.2, (3000, 7))
    qd = rng.normal(0, 0.3, (3000, 7))
    memo = MotionMemo(robot, q, qd)
    for frame in (None, robot.tool_id):
        for _ in range(4):  # overlapping, unsorted, repeated row sets, as successive fits ask
            rows = rng.integers(0, 3000, int(rng.integers(10, 1500)))
            got = memo.at(rows, frame)
            ref = tool_motion(robot, q, qd, frame, rows=rows)
            for a, b in zip(got, ref):
                assert (a is None) == (b is None)
                if a is not None:
                    assert np.array_equal(a, b)
    assert (memo._entries[None].slot >= 0).sum() < 3000 * 0.9  # only what was asked was computed
    assert len(memo._entries[None].pos) == (memo._entries[None].slot >= 0).sum()  # and only that is kept
