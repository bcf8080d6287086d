"""A table is simulated only with the robot it was built for (impact/tables/robot_match.py).

The danger, measured with the planner: an FR3 table's speed at a node is above what the Panda's own planner
allows there, and a 3 kg payload's optimum is above the bare arm's (a heavier payload leaves more torque for
the contact force), so neither table's guarantee carries over. Before the check, ``simulate impact``
and ``simulate campaign`` ran such pairs with status ok. The comparison is by what the plan reads (tool pose,
mass matrix, gravity torques, limits); the same robot given by other words (a limits file equal to the preset)
is the same robot.
"""
from __future__ import annotations

import numpy as np
import pytest

from conftest import DICE_GRID, build_dice_table, run_cli
from impact.material import Material
from impact.plan import Planner
from impact.robot.presets import parse_f_t_ee, resolve_robot
from impact.tables.build import build_table
from impact.tables.evaluate import spec_robot
from impact.tables.grid import load_grid
from impact.tables.reader import Table
from impact.tables.robot_match import robot_differences, table_spec

DICE = Material("dice", 1000.0, 20.0, 0.05)
DOWN = np.array([0.0, 0.0, -1.0])
NODE = np.array([0.5, 0.05, 0.3])


@pytest.fixture(scope="module")
def tables(tmp_path_factory):
    w = tmp_path_factory.mktemp("robot_match")
    build_dice_table(w)
    for name, robot in (("fr3", '[robot]\nrobot = "fr3"\n'), ("heavy", "[robot]\npayload_mass = 3.0\n")):
        (w / f"{name}.toml").write_text(robot + DICE_GRID)
        build_table(load_grid(w / f"{name}.toml"), w / f"{name}.table", workers=1, progress=False)
    return w


def node_value(table: Table) -> float:
    r = table.lookup_one([*NODE, 0.0])  # the dice label is material 0
    assert r.ok
    return float(r.value)


def test_another_robots_table_is_faster_than_this_robots_planner(tables):
    """Why: at a node, the FR3 table's value is above the Panda's exact optimum (its own table's is not), and
    the 3 kg robot's exact optimum is above the bare arm's, so a 3 kg table's guarantee does not carry over."""
    panda = resolve_robot("panda")
    q = panda.inverse_kinematics(NODE, DOWN)
    exact = float(Planner(panda).solve(q, DICE, DOWN).v_max)
    assert node_value(Table.open(tables / "fr3.table")) > exact * 1.01
    assert node_value(Table.open(tables / "t.table")) <= exact + 1e-9
    heavy = resolve_robot("panda", payload_mass=3.0)
    assert float(Planner(heavy).solve(heavy.inverse_kinematics(NODE, DOWN), DICE, DOWN).v_max) > exact


def test_the_differences_are_named_and_the_same_robot_has_none(tables, tmp_path):
    spec = table_spec(Table.open(tables / "t.table"))
    built_for = spec_robot(spec)
    assert robot_differences(built_for, resolve_robot("panda")) == []
    from impact.robot.limits import PANDA_LIMITS
    from test_limit_bounds import limits_toml

    same = tmp_path / "same.toml"
    same.write_text(limits_toml(PANDA_LIMITS))
    assert robot_differences(built_for, resolve_robot("panda", str(same))) == []  # other words, same robot
    assert any("dynamics" in d for d in robot_differences(built_for, resolve_robot("panda", payload_mass=0.73)))
    fr3 = robot_differences(built_for, resolve_robot("fr3"))
    assert any("limits" in d for d in fr3) and any("dynamics" in d for d in fr3)
    moved = robot_differences(spec_robot(table_spec(Table.open(tables / "fr3.table"))),
                              resolve_robot("fr3", f_t_ee=parse_f_t_ee("0,0,0.12")))
    assert any("tool pose" in d for d in moved)


@pytest.mark.parametrize("args, table, words", [
    (["--robot", "fr3"], "t.table", "limits"),
    (["--payload-mass", "1"], "t.table", "dynamics"),
    ([], "fr3.table", "robot 'fr3'"),
    ([], "heavy.table", "payload 3 kg"),
])
def test_simulate_refuses_a_table_of_another_robot(tables, args, table, words):
    for command in (["simulate", "impact", "--duration", "0.05", "--no-baseline"],
                    ["simulate", "campaign", "--n", "1", "-o", str(tables / "c.json")]):
        r = run_cli(*command, "--table", str(tables / table), *args)
        lines = r.stderr.strip().splitlines()
        assert r.exit_code == 2 and lines[-1].startswith("error: ") and "built for another robot" in lines[-1], r.stderr
        assert words in lines[-1] and "Traceback" not in r.stderr
        assert not (tables / "c.json").exists()


def test_a_grid_spec_payload_past_any_tool_of_these_arms_is_refused(tmp_path):
    from impact.errors import TableError

    (tmp_path / "dice.toml").write_text('[material]\nname = "dice"\nstiffness = 1000.0\ndamping = 20.0\n'
                                        'max_penetration = 0.05\n')
    for mass, ok in ((20.0, True), (20.5, False), (1e308, False)):
        (tmp_path / "g.toml").write_text(f"[robot]\npayload_mass = {mass!r}\n" + DICE_GRID)
        if ok:
            assert load_grid(tmp_path / "g.toml").payload_mass == mass
        else:
            with pytest.raises(TableError, match="more than 20 kg"):
                load_grid(tmp_path / "g.toml")
