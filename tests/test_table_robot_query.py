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


@pytest.mark.parametrize("label, material", [("block", BLOCK), ("foam", FOAM)])
def test_robot_and_closed_loop_look_up_the_same_point(fr3_table, fr3, label, material):
    rt = RobotTable.open(fr3_table, fr3, label, {})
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
        RobotTable.open(fr3_table, fr3, "cup", {})


CONTINUOUS_GRID = GRID.replace('files = ["block.toml", "foam.toml"]',
                               "stiffness = { min = 500.0, max = 1500.0, count = 2 }\ndamping = 20.0\n"
                               "max_penetration = 0.02")


@pytest.fixture(scope="module")
def continuous_table(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("fr3_continuous")
    (folder / "grid.toml").write_text(CONTINUOUS_GRID)
    out = folder / "fr3_k.tbl"
    build_table(load_grid(folder / "grid.toml"), out, workers=1, progress=False)
    return out


def test_a_table_of_two_materials_needs_the_label(fr3_table, fr3):
    """Without --label the first material answered for both: the block's speed and 1 cm for the foam's 4 cm
    (and the reverse order would give the foam's speed to the block)."""
    with pytest.raises(InputError, match="holds 2 materials: give --label NAME, one of block, foam"):
        RobotTable.open(fr3_table, fr3, None, {})


@pytest.mark.parametrize("given", [{"max_penetration": 0.005}, {"stiffness": 1000.0}, {"damping": 20.0}])
def test_material_values_for_a_table_of_labels_are_refused_not_ignored(fr3_table, fr3, given):
    """A --max-penetration 0.005 on the block's table would plan and guard the block's 1 cm, silently."""
    with pytest.raises(InputError, match="discrete material axis; give --label NAME"):
        RobotTable.open(fr3_table, fr3, "block", given)


def test_a_continuous_table_takes_its_axes_and_refuses_other_fixed_values(continuous_table, fr3):
    rt = RobotTable.open(continuous_table, fr3, None, {"stiffness": 800.0})
    assert rt.coords == {"stiffness": 800.0} and rt.z_max == 0.02  # z_max: the spec's fixed value
    same = RobotTable.open(continuous_table, fr3, None, {"stiffness": 800.0, "damping": 20.0, "max_penetration": 0.02})
    assert same.coords == rt.coords and same.z_max == rt.z_max
    with pytest.raises(InputError, match=r"max_penetration = 0.01 \(the table holds only 0.02\)"):
        RobotTable.open(continuous_table, fr3, None, {"stiffness": 800.0, "max_penetration": 0.01})
    with pytest.raises(InputError, match="has a stiffness axis; give --stiffness"):
        RobotTable.open(continuous_table, fr3, None, {})
    with pytest.raises(InputError, match="continuous material axes; give --stiffness.*instead of --label"):
        RobotTable.open(continuous_table, fr3, "block", {"stiffness": 800.0})


@pytest.mark.parametrize("which", ["labels", "continuous"])
def test_the_posture_for_a_move_is_every_materials_posture(fr3_table, continuous_table, fr3, which):
    """`robot move --table` asks the table's posture without a material: the same joint angles as each of them."""
    table, opened = ((fr3_table, [RobotTable.open(fr3_table, fr3, m, {}) for m in ("block", "foam")])
                     if which == "labels" else
                     (continuous_table, [RobotTable.open(continuous_table, fr3, None, {"stiffness": k})
                                         for k in (500.0, 1100.0, 1500.0)]))
    moving = RobotTable.for_posture(table, fr3)
    for p in (np.array([0.45, 0.0, 0.3]), np.array([0.44, 0.01, 0.5])):
        q = moving.posture(p, np.zeros(7))
        assert np.any(q != 0.0)
        for rt in opened:
            assert np.array_equal(rt.posture(p, np.zeros(7)), q)


def test_tables_lookup_follows_the_same_rule(fr3_table, tmp_path):
    from conftest import build_dice_table, run_cli

    build_dice_table(tmp_path)  # one material, dice
    one = [run_cli("tables", "lookup", str(tmp_path / "t.table"), "--position", "0.45,0,0.25", *extra, "--json")
           for extra in ([], ["--material", "dice"])]
    assert one[0].exit_code == one[1].exit_code == 0 and one[0].stdout == one[1].stdout  # the only label
    two = run_cli("tables", "lookup", str(fr3_table), "--position", "0.45,0,0.3", "--json")
    assert two.exit_code == 2 and "holds 2 materials: give --material NAME, one of block, foam" in two.stderr
    given = run_cli("tables", "lookup", str(fr3_table), "--position", "0.45,0,0.3", "--material", "foam",
                    "--max-penetration", "0.01", "--json")
    assert given.exit_code == 2 and "discrete material axis" in given.stderr


def test_an_approach_faster_than_the_table_brakes_and_ends_the_run(fr3_table, fr3):
    """The controller aims at 0.95 of the looked-up speed; an arm measured faster than the table's value itself
    (the tracking failed: a wrong model, a push) brakes with the planned joint accelerations and the run ends
    once it is stopped along n, with the reason. Up to the table's value it approaches as before."""
    from impact.franka.control import ToolState, braking_direction
    from impact.franka.procedures import ImpactConfig, ImpactTask

    rt = RobotTable.open(fr3_table, fr3, "block", {})
    n, p = np.array([0.0, 0.0, -1.0]), np.array([0.45, 0.0, 0.45])
    q = rt.posture(p, np.zeros(7))
    speed, ok, _ = rt.lookup(p, q)
    assert ok and speed > 0.3
    braking = braking_direction(fr3, rt.start_configuration(fr3, np.array([0.45, 0.0, 0.3])), n, fraction=0.95)

    def tool(v: float) -> ToolState:
        return ToolState(p, np.diag([1.0, -1.0, -1.0]), n * v, np.zeros(3))

    def task() -> ImpactTask:
        return ImpactTask(ImpactConfig(normal=tuple(n), contact=(0.45, 0.0, 0.3), force=10.0), tool(0.0),
                          rt.lookup, rt.posture, braking)

    near = task()
    for t in (0.001, 0.002):
        ref = near.reference(t, tool(0.999 * speed), np.zeros(3), q)
        assert ref is not None and ref.qdd is None and near.stop_reason is None and near.phase == "approach"
    fast = task()
    ref = fast.reference(0.001, tool(1.001 * speed), np.zeros(3), q)
    assert fast.phase == "abort" and f"above the table's {speed:.3f} m/s" in fast.stop_reason
    assert ref is not None and np.array_equal(ref.qdd, braking[1])  # full braking above 0.05 m/s
    ref = fast.reference(0.002, tool(0.02), np.zeros(3), q)
    assert ref is not None and np.allclose(ref.qdd, braking[1] * 0.4)  # the ramp to rest
    assert fast.reference(0.003, tool(-1e-4), np.zeros(3), q) is None  # stopped: the run ends
    unbraked = ImpactTask(ImpactConfig(normal=tuple(n), contact=(0.45, 0.0, 0.3), force=10.0), tool(0.0),
                          rt.lookup, rt.posture, None)
    assert unbraked.reference(0.001, tool(1.01 * speed), np.zeros(3), q) is None  # no plan: libfranka's stop
