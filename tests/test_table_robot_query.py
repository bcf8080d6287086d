"""The robot's table (impact.franka.tables) and the closed loop's speed limit ask a table the same question."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from impact.errors import InputError
from impact.franka.tables import RobotTable
from impact.material import Material, MaterialDocument, write_material
from impact.robot.presets import parse_f_t_ee, resolve_robot
from impact.sim.speed_limits import TableSpeedLimit
from impact.tables.build import build_table
from impact.tables.grid import load_grid
from impact.tables.query import table_point

GRID = """
[robot]
robot = "fr3"
f_t_ee = [0.0, 0.0, 0.1]
[configuration]
x = { min = 0.43, max = 0.47, count = 2 }
y = { min = -0.02, max = 0.02, count = 2 }
z = { min = 0.29, max = 0.57, count = 3 }
[material]
files = ["block.toml", "foam.toml"]
[build]
interior = "none"
"""
BLOCK = Material("block", 1000.0, 20.0, 0.01)
FOAM = Material("foam", 300.0, 5.0, 0.04)


@pytest.fixture(scope="module")
def fr3_table(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("fr3_query")
    write_material(folder / "block.toml", MaterialDocument(BLOCK))
    write_material(folder / "foam.toml", MaterialDocument(FOAM))
    (folder / "grid.toml").write_text(GRID)
    out = folder / "fr3.tbl"
    build_table(load_grid(folder / "grid.toml"), out, workers=1, progress=False)
    return out


@pytest.fixture(scope="module")
def fr3():
    return resolve_robot("fr3", f_t_ee=parse_f_t_ee("0,0,0.1"))


@pytest.mark.parametrize("label, material", [(None, BLOCK), ("foam", FOAM)])
def test_robot_and_closed_loop_look_up_the_same_point(fr3_table, fr3, label, material):
    rt = RobotTable.open(fr3_table, fr3, label, None, None, None)
    assert rt.z_max == material.max_penetration
    limit = TableSpeedLimit(rt.table, material)
    rng = np.random.default_rng(4)
    for _ in range(20):
        p = np.array([rng.uniform(0.43, 0.47), rng.uniform(-0.02, 0.02), rng.uniform(0.29, 0.57)])
        assert rt._point(p) == table_point(rt.table, p, material).tolist() == \
            [p[0], p[1], p[2], float(rt.table.label_index("material", material.name))]
        q = rt.posture(p, np.zeros(7))  # the table's own posture there: the check accepts it
        speed, ok, status = rt.lookup(p, q)
        answer = limit(q, np.zeros(7), p)
        assert ok and answer.ok and speed == answer.value > 0.0, status
        # the posture is the table's node postures interpolated at the point
        for j in rt.table.posture_joints:
            assert q[j] == rt.table.lookup_one(rt._point(p), channel=f"q_node_{j}").value


def test_robot_table_refuses_an_unknown_label(fr3_table, fr3):
    with pytest.raises(InputError, match="no material 'cup'"):
        RobotTable.open(fr3_table, fr3, "cup", None, None, None)
