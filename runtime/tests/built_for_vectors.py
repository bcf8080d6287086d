"""Tables built by `impact tables build` for three robots, and what Python reads and decides about them.

Called by write_vectors.py (``write_built_for(out)``), for runtime/tests/test_built_for.cpp. Each table
``built_for_NAME.imptab`` is built by the real builder (``impact.tables.build.build_table``) from a tiny grid
spec; ``built_for_NAME.expected`` holds, as exact hex floats:

- the spec's robot fields as ``Table.open(...).metadata['spec']`` gives them (robot, tool_frame,
  payload_mass, f_t_ee: ``null`` or 16 numbers, column-major);
- ``resolved``: the F_T_EE the Python robot client compares with the robot's (impact/franka/tables.py:
  FRANKA_HAND_F_T_EE when f_t_ee is null), column-major, or ``none`` for a robot other than the FR3;
- ``model``: the same transform as the build's robot model has it (the tool frame relative to its parent
  frame, pinocchio), or ``none``;
- ``mass M_EE M_LOAD VERDICT``: the verdict (1 accepted, 0 refused) of the Python robot client's mass check
  (``RobotTable.check_load``) for a robot that reports those m_ee and m_load, around the 5 g edges.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from impact.errors import InputError
from impact.franka.connection import EndEffector
from impact.franka.tables import LOAD_TOLERANCE, RobotTable
from impact.robot.presets import FRANKA_HAND_F_T_EE
from impact.tables.build import build_table
from impact.tables.evaluate import spec_robot
from impact.tables.grid import GridSpec, load_grid
from impact.tables.reader import Table
from impact.tables.robot_match import table_spec

GRID = """
[configuration]
x = { min = 0.40, max = 0.50, count = 2 }
y = { min = -0.05, max = 0.05, count = 2 }
z = { min = 0.20, max = 0.30, count = 2 }
[material]
stiffness = { min = 500.0, max = 1000.0, count = 2 }
damping = 20.0
max_penetration = 0.05
[build]
interior = "none"
"""

ROBOTS = {
    "panda": "[robot]\n",
    "fr3_hand": '[robot]\nrobot = "fr3"\n',
    # 6 numbers: x, y, z (m), roll, pitch, yaw (rad): a rotated tool, so that the column-major order matters
    "fr3_tool": '[robot]\nrobot = "fr3"\nf_t_ee = [0.012, -0.021, 0.117, 0.0, 0.0, -0.6]\npayload_mass = 0.73\n',
}


def _hex(values: np.ndarray | list[float]) -> str:
    return " ".join(float(v).hex() for v in values)


def _spec(table: Table) -> GridSpec:
    spec = table_spec(table)
    assert spec is not None, "the builder stores its grid spec"
    return spec


def _model_f_t_ee(table: Table) -> np.ndarray:
    """The tool frame relative to its parent frame in the build's own robot model (column-major)."""
    robot = spec_robot(_spec(table))
    frame = robot.model.frames[robot.tool_id]
    parent = robot.model.frames[frame.parentFrame].placement
    T: np.ndarray = (parent.inverse() * frame.placement).homogeneous
    return T.T.reshape(-1)


def _mass_cases(payload: float) -> list[tuple[float, float]]:
    """(m_ee, m_load) pairs: inside, at and just beyond the tolerance either way, split two ways."""
    totals = [payload + d for d in (-0.006, -0.005, -0.004999, 0.0, 0.004999, 0.005, 0.006)]
    for edge in (payload - LOAD_TOLERANCE, payload + LOAD_TOLERANCE):
        totals += [math.nextafter(edge, -math.inf), edge, math.nextafter(edge, math.inf)]
    return [(t, 0.0) for t in totals] + [(0.25 * t, t - 0.25 * t) for t in totals] + [(0.0, 0.73), (0.73, 0.0)]


def _mass_verdict(robot_table: RobotTable, m_ee: float, m_load: float) -> int:
    try:
        robot_table.check_load(EndEffector(m_ee, m_load, np.eye(4)).total)
    except InputError:
        return 0
    return 1


def write_one(folder: Path, name: str) -> list[str]:
    grid = folder / f"built_for_{name}.toml"
    grid.write_text(ROBOTS[name] + GRID)
    path = folder / f"built_for_{name}.imptab"
    build_table(load_grid(grid), path, workers=1, progress=False, force=True)
    table = Table.open(path)
    spec = table.metadata["spec"]
    stored = spec["f_t_ee"]
    lines = [f"robot {spec['robot']}", f"tool_frame {spec['tool_frame']}",
             f"payload_mass {float(spec['payload_mass']).hex()}",
             "f_t_ee null" if stored is None else f"f_t_ee {_hex(stored)}"]
    if spec["robot"] == "fr3":
        resolved = FRANKA_HAND_F_T_EE if stored is None else np.array(stored).reshape(4, 4).T
        lines += [f"resolved {_hex(resolved.T.reshape(-1))}", f"model {_hex(_model_f_t_ee(table))}"]
    else:
        resolved = np.eye(4)  # not compared: only the mass verdicts are read from this RobotTable
        lines += ["resolved none", "model none"]
    robot_table = RobotTable(table, _spec(table), spec_robot(_spec(table)), {}, 0.0, resolved)
    for m_ee, m_load in _mass_cases(float(spec["payload_mass"])):
        lines.append(f"mass {m_ee.hex()} {m_load.hex()} {_mass_verdict(robot_table, m_ee, m_load)}")
    expected = folder / f"built_for_{name}.expected"
    expected.write_text("\n".join(lines) + "\n")
    grid.unlink()
    return [f"built_for {path.name} {expected.name}"]


def write_built_for(folder: Path) -> list[str]:
    """Builds the three tables into ``folder``; the manifest rows naming them."""
    rows: list[str] = []
    for name in ROBOTS:
        rows += write_one(folder, name)
    return rows
