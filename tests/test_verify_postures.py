"""`tables verify` at postures inside the recorded posture tolerance, against a fresh planner."""
from __future__ import annotations

import numpy as np
import pytest

from impact.material import Material
from impact.plan import PlanOptions, Planner
from impact.tables.format import Status, write_table
from impact.tables.reader import Table
from impact.tables.verify import certified_margin, verify_table

GRID = """
[configuration]
mode = "position"
x = { min = 0.42, max = 0.48, count = 2 }
y = { min = -0.03, max = 0.03, count = 2 }
z = { min = 0.28, max = 0.32, count = 2 }
posture_tolerance = 0.02
[material]
stiffness = { min = 900.0, max = 1100.0, count = 2 }
damping = 20.0
max_penetration = 0.03
"""


@pytest.fixture(scope="module")
def table_path(tmp_path_factory):
    from impact.tables.build import build_table
    from impact.tables.grid import parse_grid
    import tomllib

    path = tmp_path_factory.mktemp("verify_postures") / "t.table"
    build_table(parse_grid(tomllib.loads(GRID)), path)
    return path


def test_postures_inside_the_tolerance_are_checked_against_the_planner(table_path, robot) -> None:
    report, comparison = verify_table(table_path, samples=40, seed=3)
    table = Table.open(table_path)
    p = comparison.posture
    assert p is not None and report.posture_tolerance == pytest.approx(table.metadata["posture"]["tolerance_rad"], rel=1e-5)
    assert report.posture_samples >= 10 and report.posture_violations == 0  # others: moved off the grid or refused
    planner = Planner(robot, PlanOptions(horizon=20, dt=0.025, f_des=60.0))
    for i in np.flatnonzero(p.solved)[:6]:
        q_node = robot.inverse_kinematics(comparison.points[i, :3], np.array([0.0, 0.0, -1.0]))
        moved = p.q[i]
        assert np.max(np.abs(moved - q_node)) <= p.tolerance + 1e-6  # inside the box around the build's posture
        assert np.allclose(robot.tool_position(moved), p.points[i, :3], atol=1e-12)  # looked up where it is
        optimum = planner.solve(moved, Material("m", float(p.points[i, 3]), 20.0, 0.03), np.array([0.0, 0.0, -1.0]))
        assert p.optimum[i] == pytest.approx(optimum.v_max, rel=1e-9, abs=1e-12)
        if p.status[i] == Status.OK:
            assert p.lookup[i] <= p.optimum[i] + 1e-6


def test_an_uncertified_table_is_caught_at_the_moved_postures(table_path, tmp_path) -> None:
    """v_safe replaced by the raw optimum at the node postures (no posture certificate): the postures moved
    inside the tolerance show the overshoot, and the certified margin covers it."""
    table = Table.open(table_path)
    channels = {c.name: np.array(table.channel(c.name)) for c in table.channels}
    channels["v_safe"] = channels["v_max"].copy()
    units = {c.name: c.unit for c in table.channels}
    bad = tmp_path / "uncertified.table"
    write_table(bad, table.axes, channels, dict(table.metadata), margin=0.0, units=units)
    report, _ = verify_table(bad, samples=40, seed=5)
    assert report.posture_raw_worst_overshoot > 0.0
    assert certified_margin(report) >= 2.0 * report.posture_raw_worst_overshoot


def test_cli_verify_certify_reports_and_covers_the_moved_postures(table_path, tmp_path, cli) -> None:
    import json
    import shutil

    copy = tmp_path / "c.table"
    shutil.copy(table_path, copy)
    r = cli("tables", "verify", str(copy), "--samples", "30", "--certify", "--json", "--workers", "1")
    assert r.exit_code == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["posture_samples"] > 0 and out["posture_violations"] == 0
    assert out["after_certify"]["posture_violations"] == 0
    assert Table.open(copy).metadata["certification"]["posture_samples"] == out["posture_samples"]
