"""Python table reader: multilinear lookups against scipy, statuses, the conservative property."""
from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.interpolate import RegularGridInterpolator

from impact.errors import TableError
from impact.tables import Axis, Status, Table, encode_table

CONT_AXES = [
    Axis.regular("x", "m", 0.3, 0.7, 6),
    Axis.regular("y", "m", -0.3, 0.3, 5),
    Axis.regular("z", "m", 0.1, 0.5, 4),
    Axis.regular("stiffness", "N/m", 500.0, 5000.0, 3),
]


def table_from(axes, v_max, status=None, margin=0.0, v_safe=None):
    shape = tuple(a.count for a in axes)
    status = np.zeros(shape, np.uint8) if status is None else status
    channels = {"v_safe": v_max if v_safe is None else v_safe, "v_max": v_max, "status": status}
    return Table.from_bytes(encode_table(axes, channels, {}, margin=margin))


def random_points(axes, n, rng):
    cols = []
    for a in axes:
        if a.kind.name == "DISCRETE":
            cols.append(rng.integers(0, a.count, n).astype(float))
        else:
            cols.append(rng.uniform(a.min, a.max, n))
    return np.column_stack(cols)


def test_interior_lookup_matches_scipy_multilinear():
    rng = np.random.default_rng(1)
    shape = tuple(a.count for a in CONT_AXES)
    v = rng.uniform(0.1, 1.5, shape).astype(np.float32)
    table = table_from(CONT_AXES, v)
    pts = random_points(CONT_AXES, 20000, rng)
    reference = RegularGridInterpolator([a.nodes() for a in CONT_AXES], v.astype(np.float64), method="linear")(pts)
    got = table.lookup(pts, channel="v_max")
    assert np.all(got.status == Status.OK)
    assert got.value.dtype == np.float32
    np.testing.assert_allclose(got.value, reference, rtol=3e-6, atol=1e-7)
    # v_safe with zero margin is the same interpolant (clamped to the corner maximum, which a true
    # multilinear value never exceeds)
    np.testing.assert_allclose(table.lookup(pts).value, reference, rtol=3e-6, atol=1e-7)


def test_discrete_axis_selects_the_slice_exactly():
    rng = np.random.default_rng(2)
    axes = CONT_AXES[:3] + [Axis.discrete("material", ["dice", "sponge", "cup"])]
    shape = tuple(a.count for a in axes)
    v = rng.uniform(0.1, 1.5, shape).astype(np.float32)
    table = table_from(axes, v)
    pts = random_points(axes, 5000, rng)
    got = table.lookup(pts, "v_max")
    for m in range(3):
        rows = pts[:, 3] == m
        ref = RegularGridInterpolator([a.nodes() for a in axes[:3]], v[..., m].astype(np.float64))(pts[rows, :3])
        np.testing.assert_allclose(got.value[rows], ref, rtol=3e-6, atol=1e-7)
    assert table.label_index("material", "sponge") == 1
    with pytest.raises(TableError, match="not on axis"):
        table.label_index("material", "steel")


def test_lookup_at_nodes_returns_the_node_values():
    rng = np.random.default_rng(3)
    shape = tuple(a.count for a in CONT_AXES)
    v = rng.uniform(0.1, 1.5, shape).astype(np.float32)
    table = table_from(CONT_AXES, v)
    grid = np.stack(np.meshgrid(*[a.nodes() for a in CONT_AXES], indexing="ij"), axis=-1).reshape(-1, 4)
    got = table.lookup(grid, "v_max")
    assert np.all(got.status == Status.OK)
    np.testing.assert_array_equal(got.value, v.reshape(-1))


def test_scalar_lookup_agrees_with_vectorised():
    rng = np.random.default_rng(4)
    v = rng.uniform(0.1, 1.5, tuple(a.count for a in CONT_AXES)).astype(np.float32)
    table = table_from(CONT_AXES, v, margin=0.05)
    pts = random_points(CONT_AXES, 50, rng)
    vec = table.lookup(pts)
    for p, value, status in zip(pts, vec.value, vec.status):
        one = table.lookup_one(p)
        assert one.value == float(value) and one.status == status and one.ok


def test_out_of_range_nan_and_bad_index_give_zero_and_a_status():
    axes = CONT_AXES[:2] + [Axis.discrete("material", ["a", "b"])]
    v = np.full(tuple(a.count for a in axes), 0.8, np.float32)
    table = table_from(axes, v)
    inside = [0.5, 0.0, 1.0]
    cases = [
        ([0.3, -0.3, 0.0], Status.OK),  # lower corner of the box is inside
        ([0.7, 0.3, 1.0], Status.OK),  # upper corner too
        ([np.nextafter(0.3, 0), 0.0, 0.0], Status.OUT_OF_RANGE),
        ([np.nextafter(0.7, 1), 0.0, 0.0], Status.OUT_OF_RANGE),
        ([0.5, 0.31, 0.0], Status.OUT_OF_RANGE),
        ([0.5, -1e9, 0.0], Status.OUT_OF_RANGE),
        ([np.nan, 0.0, 0.0], Status.NOT_FINITE),
        ([0.5, np.inf, 0.0], Status.NOT_FINITE),
        ([0.5, -np.inf, 0.0], Status.NOT_FINITE),
        ([0.5, 0.0, np.nan], Status.NOT_FINITE),
        ([0.5, 0.0, 2.0], Status.BAD_INDEX),
        ([0.5, 0.0, -1.0], Status.BAD_INDEX),
        ([0.5, 0.0, 0.5], Status.BAD_INDEX),
        ([0.9, 0.0, 7.0], Status.BAD_INDEX),  # the worse problem wins (codes: larger is worse)
        ([np.nan, 0.0, 7.0], Status.NOT_FINITE),
    ]
    pts = np.array([c[0] for c in cases])
    got = table.lookup(pts)
    for (point, expected), value, status in zip(cases, got.value, got.status):
        assert status == expected, point
        assert value == (np.float32(0.8) if expected == Status.OK else 0.0), point
    assert table.lookup_one(inside).value == pytest.approx(0.8)


def cell_of(axes, pts):
    """Lower node index of the cell holding each point (independent of the reader)."""
    idx = []
    for a, col in zip(axes, pts.T):
        if a.kind.name == "DISCRETE":
            idx.append(col.astype(int))
        else:
            idx.append(np.clip(np.searchsorted(a.nodes(), col, side="right") - 1, 0, a.count - 2))
    return np.array(idx).T


def test_a_node_that_is_not_ok_zeroes_every_cell_touching_it():
    rng = np.random.default_rng(5)
    shape = tuple(a.count for a in CONT_AXES)
    v = rng.uniform(0.1, 1.5, shape).astype(np.float32)
    status = np.zeros(shape, np.uint8)
    bad_node = (2, 1, 3, 0)
    status[bad_node] = Status.UNREACHABLE
    status[5, 4, 0, 2] = Status.INFEASIBLE
    table = table_from(CONT_AXES, v, status)
    pts = random_points(CONT_AXES, 20000, rng)
    got = table.lookup(pts)
    cells = cell_of(CONT_AXES, pts)
    touches_unreachable = np.all((cells <= bad_node) & (cells + 1 >= bad_node), axis=1)
    touches_infeasible = np.all((cells <= (5, 4, 0, 2)) & (cells + 1 >= (5, 4, 0, 2)), axis=1)
    assert touches_unreachable.sum() > 100 and touches_infeasible.sum() > 100
    np.testing.assert_array_equal(got.status[touches_unreachable], Status.UNREACHABLE)
    np.testing.assert_array_equal(got.status[touches_infeasible], Status.INFEASIBLE)
    clean = ~touches_unreachable & ~touches_infeasible
    assert np.all(got.status[clean] == Status.OK) and np.all(got.value[clean] > 0)
    assert np.all(got.value[~clean] == 0.0)


def test_margin_is_subtracted_and_the_result_never_negative():
    rng = np.random.default_rng(6)
    shape = tuple(a.count for a in CONT_AXES)
    v = rng.uniform(0.0, 0.3, shape).astype(np.float32)
    plain = table_from(CONT_AXES, v)
    lowered = table_from(CONT_AXES, v, margin=0.1)
    pts = random_points(CONT_AXES, 10000, rng)
    a, b = plain.lookup(pts).value, lowered.lookup(pts).value
    np.testing.assert_array_equal(b, np.maximum(np.float32(0), a - np.float32(0.1)))
    assert np.any(b == 0.0) and np.all(b >= 0.0)
    # the margin applies to v_safe only
    np.testing.assert_array_equal(lowered.lookup(pts, "v_max").value, plain.lookup(pts, "v_max").value)


def bumpy(x, y, z):
    """An analytic 'optimum' with curvature of both signs (m/s)."""
    return 0.9 + 0.3 * np.sin(7.0 * x) * np.cos(5.0 * y) - 0.4 * (z - 0.3) ** 2 + 0.2 * np.cos(11.0 * x * y)


def conservative_nodes(axes, f, sub=4):
    """The builder's rule, written independently: cell minimum over sub-samples, node = min over its cells."""
    nodes = [a.nodes() for a in axes]
    cell_shape = tuple(a.count - 1 for a in axes)
    cell_min = np.empty(cell_shape)
    fine = [np.concatenate([np.linspace(n[i], n[i + 1], sub + 1)[:-1] for i in range(len(n) - 1)] + [n[-1:]])
            for n in nodes]
    values = f(*np.meshgrid(*fine, indexing="ij"))
    for cell in itertools.product(*[range(c) for c in cell_shape]):
        sl = tuple(slice(i * sub, (i + 1) * sub + 1) for i in cell)
        cell_min[cell] = values[sl].min()
    node = np.full(tuple(a.count for a in axes), np.inf)
    for offset in itertools.product((0, 1), repeat=len(axes)):
        sl = tuple(slice(o, o + c) for o, c in zip(offset, cell_shape))
        node[sl] = np.minimum(node[sl], cell_min)
    return node, cell_min, values


def test_conservative_table_never_exceeds_the_cells_sampled_minimum():
    axes = CONT_AXES[:3]
    v_safe, cell_min, _ = conservative_nodes(axes, bumpy)
    nodes = [a.nodes() for a in axes]
    v_max = bumpy(*np.meshgrid(*nodes, indexing="ij"))
    v_safe32 = v_safe.astype(np.float32)  # float32 rounding may go up: step those down by one ulp
    v_safe32 = np.where(v_safe32.astype(np.float64) <= v_safe, v_safe32, np.nextafter(v_safe32, np.float32(-1)))
    table = table_from(axes, v_max.astype(np.float32), v_safe=v_safe32.astype(np.float32))
    rng = np.random.default_rng(7)
    pts = random_points(axes, 200000, rng)
    got = table.lookup(pts)
    assert np.all(got.status == Status.OK)
    bound = cell_min[tuple(cell_of(axes, pts).T)]
    assert np.all(got.value.astype(np.float64) <= bound)
    # the test has teeth: plain interpolation of the raw optimum overshoots the cell minimum
    raw = table.lookup(pts, "v_max").value.astype(np.float64)
    assert np.mean(raw > bound) > 0.5
    # and the conservative value is close to useful: median ratio to the truth
    truth = bumpy(*pts.T)
    assert 0.8 < np.median(got.value / truth) <= 1.0


def test_bad_calls_raise_table_errors():
    v = np.ones(tuple(a.count for a in CONT_AXES), np.float32)
    table = table_from(CONT_AXES, v)
    with pytest.raises(TableError, match=r"shape \(N, 4\)"):
        table.lookup(np.zeros((3, 2)))
    with pytest.raises(TableError, match="no channel 'speed'"):
        table.lookup(np.zeros((1, 4)), channel="speed")
    with pytest.raises(TableError, match="holds codes"):
        table.lookup(np.zeros((1, 4)), channel="status")
    with pytest.raises(TableError, match="no axis 'q1'"):
        table.axis_index("q1")
    assert table.lookup(np.zeros((0, 4))).value.shape == (0,)


def test_with_margin_changes_only_the_margin():
    rng = np.random.default_rng(8)
    v = rng.uniform(0.0, 0.5, tuple(a.count for a in CONT_AXES)).astype(np.float32)
    table = table_from(CONT_AXES, v, margin=0.2)
    raw = table.with_margin(0.0)
    assert raw.margin == 0.0 and table.margin == 0.2
    pts = random_points(CONT_AXES, 1000, rng)
    np.testing.assert_array_equal(table.lookup(pts).value,
                                  np.maximum(np.float32(0), raw.lookup(pts).value - np.float32(0.2)))
    with pytest.raises(TableError, match="margin"):
        table.with_margin(-1.0)
