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
    assert len(memo._entries[frame].pos) == len(rows)  # only the latest call's samples are kept


def test_memo_computes_only_the_samples_it_does_not_hold(robot, monkeypatch) -> None:
    import impact.identify.motion_memo as mm

    rng = np.random.default_rng(6)
    q0 = np.array([0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398])
    q = q0 + rng.normal(0, 0.2, (2000, 7))
    qd = rng.normal(0, 0.3, (2000, 7))
    asked: list[int] = []

    def counting(robot_, q_, qd_, frame, rows):
        asked.append(len(rows))
        return tool_motion(robot_, q_, qd_, frame, rows=rows)

    monkeypatch.setattr(mm, "tool_motion", counting)
    memo = MotionMemo(robot, q, qd)
    first = np.arange(100, 900)
    pos, vel, _ = memo.at(first)
    assert asked == [800]
    again = memo.at(first)
    assert again[0] is pos and again[1] is vel  # the same rows: the kept arrays themselves, no copy
    shifted = np.arange(98, 903)  # a window a few samples wider, as a refit asks
    got = memo.at(shifted)
    assert asked == [800, 5]  # only the five new samples computed
    ref = tool_motion(robot, q, qd, None, rows=shifted)
    assert np.array_equal(got[0], ref[0]) and np.array_equal(got[1], ref[1])
    assert np.array_equal(pos, tool_motion(robot, q, qd, None, rows=first)[0])  # the old arrays left as they were
