"""The merged concepts of the table package: one axis type, one material entry, one query builder."""
from __future__ import annotations

import json
from dataclasses import asdict

import numpy as np
import pytest

from impact.errors import InputError
from impact.material import Material
from impact.tables import Axis, Status, Table, encode_table
from impact.tables.grid import MaterialEntry
from impact.tables.query import lookup_point, material_coordinates, table_point

RANGES = [(0.0, 1.0), (-0.25, 0.25), (0.35, 0.65), (0.058, 0.538), (-2.6, -1.6), (300.0, 3000.0), (-2.8973, 2.8973)]


@pytest.mark.parametrize("lo, hi", RANGES)
def test_build_coordinates_are_linspace_and_nodes_the_readers_formula(lo, hi):
    for count in range(2, 61):
        axis = Axis.regular("a", "m", lo, hi, count)
        assert np.array_equal(axis.values(), np.linspace(lo, hi, count))
        assert np.array_equal(axis.refined(), np.linspace(lo, hi, 2 * count - 1))
        assert np.array_equal(axis.refined()[::2], axis.values())  # the build's nodes are its refined even points
        formula = [lo + (hi - lo) * j / (count - 1) for j in range(count - 1)] + [hi]
        assert axis.nodes().tolist() == formula
        # the two formulas differ by a few roundings at most
        assert np.max(np.abs(axis.nodes() - axis.values())) <= 4 * np.spacing(max(abs(lo), abs(hi)))


def test_single_node_and_discrete_axes():
    single = Axis.regular("y", "m", 0.1, 0.1, 1)
    assert single.values().tolist() == single.nodes().tolist() == [0.1]
    materials = Axis.discrete("material", ["foam", "cup"])
    assert materials.values().tolist() == materials.nodes().tolist() == [0.0, 1.0]
    with pytest.raises(Exception, match="discrete"):
        materials.refined()
    with pytest.raises(Exception, match="discrete"):
        materials.range_dict()


def test_a_range_is_stored_as_before():
    axis = Axis.regular("stiffness", "N/m", 300, 3000, 6)
    stored = json.loads(json.dumps(axis.range_dict()))
    assert stored == {"name": "stiffness", "min": 300.0, "max": 3000.0, "count": 6, "unit": "N/m"}
    assert Axis.from_range_dict(stored) == axis
    with pytest.raises(TypeError):
        Axis.from_range_dict({**stored, "kind": "regular"})


def test_material_entry_is_a_checked_material_in_the_stored_layout():
    entry = MaterialEntry.of(Material("cup", 3000, 10, 0.01, stiffness_ci95=(2800.0, 3200.0)), source="cup.toml")
    stored = json.loads(json.dumps(asdict(entry)))
    assert stored == {"label": "cup", "stiffness": 3000.0, "damping": 10.0, "max_penetration": 0.01,
                      "stiffness_ci95": [2800.0, 3200.0], "damping_ci95": None, "source": "cup.toml"}
    assert isinstance(stored["stiffness"], float)  # a TOML integer is stored as a float
    assert MaterialEntry.from_dict(stored) == entry
    assert entry.material == Material("cup", 3000.0, 10.0, 0.01, stiffness_ci95=(2800.0, 3200.0))
    with pytest.raises(InputError, match="stiffness"):
        MaterialEntry("bad", -1.0, 10.0, 0.01)
    with pytest.raises(InputError, match="does not contain"):
        MaterialEntry.from_dict({**stored, "stiffness_ci95": [1.0, 2.0]})
    with pytest.raises(TypeError):
        MaterialEntry.from_dict({**stored, "colour": "red"})


def _table(axes: list[Axis]) -> Table:
    shape = tuple(a.count for a in axes)
    grids = np.meshgrid(*[a.nodes() for a in axes], indexing="ij")
    v = (1.0 + sum(g * (i + 1) for i, g in enumerate(grids))).astype(np.float32)  # linear: exact at any point
    return Table.from_bytes(encode_table(axes, {"v_safe": v, "v_max": v, "status": np.zeros(shape, np.uint8)}))


def test_query_of_a_discrete_material_table():
    table = _table([Axis.regular("x", "m", 0.3, 0.7, 3), Axis.regular("y", "m", -0.2, 0.2, 3),
                    Axis.regular("z", "m", 0.1, 0.5, 3), Axis.discrete("material", ["foam", "cup"])])
    cup = Material("cup", 3000.0, 10.0, 0.01)
    position = np.array([0.4, 0.1, 0.2])
    assert table_point(table, position, cup).tolist() == [0.4, 0.1, 0.2, 1.0]
    assert table_point(table, position, cup, label="foam").tolist() == [0.4, 0.1, 0.2, 0.0]
    assert material_coordinates(table, cup) == {"material": 1.0}
    answer = table.lookup_one(table_point(table, position, cup))
    assert answer.status == Status.OK
    assert answer.value == pytest.approx(1.0 + 0.4 + 2 * 0.1 + 3 * 0.2 + 4 * 1.0, rel=1e-6)
    with pytest.raises(Exception, match="sponge"):
        table_point(table, position, Material("sponge", 100.0, 1.0, 0.02))


def test_query_of_continuous_material_axes_in_table_order():
    table = _table([Axis.regular("damping", "N s/m", 5.0, 40.0, 2), Axis.regular("x", "m", 0.3, 0.7, 2),
                    Axis.regular("z", "m", 0.1, 0.5, 2), Axis.regular("stiffness", "N/m", 300.0, 3000.0, 2)])
    foam = Material("foam", 1000.0, 20.0, 0.05)
    assert table_point(table, [0.5, 0.0, 0.3], foam).tolist() == [20.0, 0.5, 0.3, 1000.0]
    # the robot's form: coordinates by axis name (here what it reads from --stiffness and --damping)
    assert lookup_point(table.axes, [0.5, 0.0, 0.3], {"stiffness": 1000.0, "damping": 20.0}).tolist() == \
        [20.0, 0.5, 0.3, 1000.0]


def test_query_refuses_an_axis_that_is_neither_position_nor_material():
    table = _table([Axis.regular("panda_joint2", "rad", -0.5, 0.5, 2), Axis.regular("stiffness", "N/m", 1e3, 4e3, 2)])
    with pytest.raises(InputError, match="panda_joint2"):
        table_point(table, np.zeros(3), Material("foam", 1000.0, 20.0, 0.05))
