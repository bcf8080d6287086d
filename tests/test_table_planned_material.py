"""The closed loop's table must be for the material it plans with (impact.tables.material_query.check_planned_material).

`simulate impact --table T --material M` looks the table up by M's label (a table of material files) or by
M's values on the table's axes (a continuous table), and plans its fallback, its optimum and its true
material from M. Until this check a table was used whatever M's values were: a table built for the dice's
5 cm answered for a 'dice' of 1 cm, more than twice the planner's speed for it (measured below).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from conftest import DICE_GRID, build_dice_table, run_cli
from impact.errors import InputError
from impact.material import Material, MaterialDocument, write_material
from impact.sim.speed_limits import TableSpeedLimit
from impact.tables import Table
from impact.tables.build import build_table
from impact.tables.grid import load_grid

CONTINUOUS = DICE_GRID.replace('files = ["dice.toml"]', "stiffness = { min = 500.0, max = 1500.0, count = 2 }\n"
                               "damping = 20.0\nmax_penetration = 0.02")


@pytest.fixture(scope="module")
def tables(tmp_path_factory) -> tuple[Path, Path]:
    folder = tmp_path_factory.mktemp("planned")
    dice = build_dice_table(folder)
    (folder / "k.toml").write_text(CONTINUOUS)
    build_table(load_grid(folder / "k.toml"), folder / "k.table", workers=1, progress=False)
    return dice, folder / "k.table"


def test_the_table_of_another_material_answers_too_fast_and_is_refused(tables, tmp_path):
    dice, _ = tables
    table_v = json.loads(run_cli("tables", "lookup", str(dice), "--position", "0.45,0,0.25", "--json").stdout)["v_safe"]
    planned = run_cli("plan", "--position", "0.45,0,0.25", "--stiffness", "1000", "--damping", "20",
                      "--max-penetration", "0.01", "--json")
    assert planned.exit_code == 0
    assert table_v > 2.0 * json.loads(planned.stdout)["v_max"]  # the 5 cm table against the 1 cm dice's plan
    with pytest.raises(InputError, match=r"max_penetration 0.01 against the table's 0.05 m"):
        TableSpeedLimit(Table.open(dice), Material("dice", 1000.0, 20.0, 0.01))
    TableSpeedLimit(Table.open(dice), Material("dice", 1000.0, 20.0, 0.05))  # its own material
    write_material(tmp_path / "dice.toml", MaterialDocument(Material("dice", 1000.0, 20.0, 0.01)))
    r = run_cli("simulate", "impact", "--table", str(dice), "--material", str(tmp_path / "dice.toml"),
                "--contact", "0.45,0,0.25", "--height", "0.05", "--json")
    assert r.exit_code == 2 and "built for another material" in r.stderr and r.stdout == ""


@pytest.mark.parametrize(("material", "refused"), [
    (Material("k", 800.0, 20.0, 0.02), None),
    (Material("k", 1400.0, 20.0, 0.02), None),  # any stiffness on the axis: the lookup asks it there
    (Material("k", 800.0, 20.0, 0.01), "max_penetration 0.01"),
    (Material("k", 800.0, 35.0, 0.02), "damping 35"),
])
def test_a_continuous_table_must_hold_the_planned_fixed_parameters(tables, material, refused):
    _, continuous = tables
    if refused is None:
        limit = TableSpeedLimit(Table.open(continuous), material)
        assert limit.table.lookup_one(np.array([0.45, 0.0, 0.25, material.stiffness])).ok
        return
    with pytest.raises(InputError, match=refused):
        TableSpeedLimit(Table.open(continuous), material)
