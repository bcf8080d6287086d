"""`Table.lookup_one` (the scalar path of the 1 kHz runtime) gives the same bits as the vectorised `lookup`."""
from __future__ import annotations

import numpy as np
import pytest

from impact.errors import TableError
from impact.tables import Axis, Status, Table, encode_table


def _table(axes, rng, margin=0.0, unreachable=0.1):
    shape = tuple(a.count for a in axes)
    v = rng.uniform(0.1, 1.5, shape).astype(np.float32)
    status = np.where(rng.uniform(size=shape) < unreachable, np.uint8(Status.UNREACHABLE), np.uint8(0)).astype(np.uint8)
    v_safe = np.where(status == 0, v * np.float32(0.9), np.float32(0.0)).astype(np.float32)
    return Table.from_bytes(encode_table(axes, {"v_safe": v_safe, "v_max": v, "status": status}, {}, margin=margin))


def _points(axes, n, rng):
    cols = []
    for a in axes:
        if a.kind.name == "DISCRETE":
            c = rng.integers(-1, a.count + 1, n).astype(float)  # some bad indices
            c[rng.uniform(size=n) < 0.05] += 0.5  # some non-integers
        else:
            span = max(a.max - a.min, 1e-3)
            c = rng.uniform(a.min - 0.1 * span, a.max + 0.1 * span, n)  # some outside the grid
            c[rng.uniform(size=n) < 0.05] = a.min
            c[rng.uniform(size=n) < 0.05] = a.max
        cols.append(c)
    pts = np.column_stack(cols)
    pts[rng.uniform(size=n) < 0.02, 0] = np.nan
    pts[rng.uniform(size=n) < 0.02, -1] = np.inf
    return pts


@pytest.mark.parametrize("margin", [0.0, 0.013])
def test_lookup_one_is_bit_identical_to_lookup(margin):
    rng = np.random.default_rng(7)
    axes = [Axis.regular("x", "m", 0.3, 0.7, 6), Axis.regular("y", "m", -0.2, 0.2, 3),
            Axis.regular("z", "m", 0.05, 0.65, 13), Axis.discrete("material", ["dice", "cup", "foam"])]
    table = _table(axes, rng, margin)
    pts = _points(axes, 4000, rng)
    for channel in ("v_safe", "v_max"):
        ref = table.lookup(pts, channel)
        got = [table.lookup_one(p, channel) for p in pts]
        value = np.array([g.value for g in got], dtype=np.float64)
        status = np.array([int(g.status) for g in got])
        np.testing.assert_array_equal(status, ref.status)
        # the same bits: float32 values compared exactly
        np.testing.assert_array_equal(value.astype(np.float32).view(np.uint32), ref.value.view(np.uint32))
        np.testing.assert_array_equal(value, ref.value.astype(np.float64))
    assert {Status.OK, Status.OUT_OF_RANGE, Status.NOT_FINITE, Status.BAD_INDEX, Status.UNREACHABLE} <= \
        {Status(int(s)) for s in table.lookup(pts).status}


def test_lookup_one_single_node_and_continuous_material_axes():
    rng = np.random.default_rng(8)
    axes = [Axis.regular("x", "m", 0.4, 0.4, 1), Axis.regular("z", "m", 0.1, 0.5, 5),
            Axis.regular("stiffness", "N/m", 500.0, 5000.0, 4)]
    table = _table(axes, rng, 0.005, unreachable=0.0)
    pts = _points(axes, 2000, rng)
    pts[: 1000, 0] = 0.4  # on the single node half of the time
    ref = table.lookup(pts)
    for p, v, s in zip(pts, ref.value, ref.status):
        one = table.lookup_one(p)
        assert int(one.status) == int(s)
        assert np.float32(one.value).view(np.uint32) == v.view(np.uint32)


def test_lookup_one_rejects_a_point_of_the_wrong_size():
    table = _table([Axis.regular("x", "m", 0.0, 1.0, 3)], np.random.default_rng(9))
    with pytest.raises(TableError, match="coordinates"):
        table.lookup_one([0.1, 0.2])
