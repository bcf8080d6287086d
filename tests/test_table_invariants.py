"""Property-based invariants of table lookups against the exact planner (hypothesis, deterministic).

Over randomly drawn table kinds (position and joint configuration axes; discrete
and continuous material axes; robust), query points inside the table and measured
postures inside the table's recorded posture tolerance:

* every ok posture-checked lookup is <= the exact planner's optimum (``impact.plan``:
  ``Planner.solve``, or ``plan_robust`` for a robust table) at the configuration and
  material actually queried, not at the table's node posture;
* a posture inside the tolerance (by an independent float64 interpolation of the
  stored node postures, 1e-5 rad inside) is accepted;
* a posture with one joint outside the tolerance is never ok.

The tables are small (a handful of nodes, about 3 s to build all five) and every
example costs one planner solve, so the module stays within a few seconds.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.interpolate import RegularGridInterpolator

from impact.material import Material, MaterialDocument, write_material
from impact.plan import Planner, plan_robust
from impact.robot import READY_POSE
from impact.tables import Status, Table
from impact.tables.format import AxisKind

FOAM = Material("foam", 1000.0, 20.0, 0.04, stiffness_ci95=(950.0, 1050.0), damping_ci95=(18.0, 22.0))
CUP = Material("cup", 4000.0, 40.0, 0.01, stiffness_ci95=(3600.0, 4400.0), damping_ci95=(35.0, 45.0))
RADIUS = 0.05  # rad, configuration.posture_tolerance of every table here
SOLVER_TOLERANCE = 1e-6  # m/s, as `impact tables verify`

BOX = """x = {{ min = 0.44, max = 0.48, count = 2 }}
y = {{ min = -0.02, max = 0.02, count = 2 }}
z = {{ min = 0.24, max = 0.28, count = 2 }}
posture_tolerance = {r}"""
JOINTS = """mode = "joint"
posture_tolerance = {r}
joints = {{ panda_joint2 = {{ min = -0.4, max = 0.0, count = 2 }}, panda_joint4 = {{ min = -2.0, max = -1.6, count = 2 }} }}"""
SPECS = {
    "position_discrete": (BOX, "files = ['foam.toml', 'cup.toml']", "interior = 'faces'"),
    "position_robust": (BOX, "files = ['cup.toml']", "interior = 'none'\nrobust = true"),
    "position_continuous": (BOX, "stiffness = { min = 500.0, max = 3000.0, count = 2 }\ndamping = 20.0\n"
                                 "max_penetration = { min = 0.02, max = 0.05, count = 2 }", "interior = 'centres'"),
    "joint_discrete": (JOINTS, "files = ['foam.toml', 'cup.toml']", "interior = 'faces'"),
    "joint_continuous": (JOINTS, "stiffness = { min = 800.0, max = 4000.0, count = 2 }\n"
                                 "damping = { min = 10.0, max = 40.0, count = 2 }\nmax_penetration = 0.03",
                         "interior = 'centres'"),
}


@dataclass(frozen=True)
class Built:
    table: Table
    mode: str
    tolerance: float
    robust: bool
    config_axes: int
    qhat: tuple[RegularGridInterpolator, ...]  # float64 interpolants of the stored node postures, per free joint
    joints: tuple[int, ...]


@pytest.fixture(scope="module")
def tables(tmp_path_factory) -> dict[str, Built]:
    from impact.tables.build import build_table
    from impact.tables.grid import load_grid

    folder: Path = tmp_path_factory.mktemp("invariants")
    write_material(folder / "foam.toml", MaterialDocument(FOAM))
    write_material(folder / "cup.toml", MaterialDocument(CUP))
    out: dict[str, Built] = {}
    for name, (conf, material, build) in SPECS.items():
        (folder / f"{name}.toml").write_text(f"[configuration]\n{conf.format(r=RADIUS)}\n[material]\n{material}\n"
                                             f"[build]\n{build}\n")
        build_table(load_grid(folder / f"{name}.toml"), folder / f"{name}.table", workers=1, progress=False)
        t = Table.open(folder / f"{name}.table")
        nc = 3 if t.metadata["mode"] == "position" else 2
        grids = [a.nodes() for a in t.axes[:nc]]
        first = (slice(None),) * nc + (0,) * (len(t.axes) - nc)  # node postures do not depend on the material
        qhat = tuple(RegularGridInterpolator(grids, np.asarray(t.channel(f"q_node_{j}")[first], dtype=float))
                     for j in t.posture_joints)
        out[name] = Built(t, t.metadata["mode"], float(t.metadata["posture"]["tolerance_rad"]),
                          bool(t.metadata["robust"]), nc, qhat, t.posture_joints)
    return out


def test_every_table_records_a_usable_certified_tolerance(tables):
    for name, b in tables.items():
        # the certified radius less the measured interpolation error of the node postures (0 for joint tables)
        info = b.table.metadata["posture"]
        assert info["certified_radius_rad"] == RADIUS
        assert 0.5 * RADIUS < b.tolerance <= RADIUS - 1e-6, (name, info)
        assert b.tolerance == pytest.approx(RADIUS - info["interpolation_error_rad"] - 1e-6, abs=1e-12)
        assert b.joints == tuple(range(7))  # every joint is checked (a joint table's axis joints too)
        if b.mode == "joint":  # node postures linear in the coordinates: nothing lost by interpolating them
            assert info["interpolation_error_rad"] < 1e-12


def _query(b: Built, fractions: list[float], material_pick: float) -> tuple[np.ndarray, Material]:
    """A point inside the table (axis order) and the material it queries."""
    point = np.empty(len(b.table.axes))
    params = {"damping": None, "stiffness": None, "max_penetration": None}
    spec = b.table.metadata["spec"]
    label = None
    for i, axis in enumerate(b.table.axes):
        if axis.kind == AxisKind.DISCRETE:
            point[i] = min(axis.count - 1, int(material_pick * axis.count))
            label = axis.labels[int(point[i])]
        else:
            point[i] = axis.min + fractions[i] * (axis.max - axis.min)
            if axis.name in params:
                params[axis.name] = float(point[i])
    if label is not None:
        return point, {"foam": FOAM, "cup": CUP}[label]
    values = {k: (v if v is not None else spec["material_fixed"][k]) for k, v in params.items()}
    return point, Material("grid", values["stiffness"], values["damping"], values["max_penetration"])


def _posture(b: Built, point: np.ndarray, offsets: list[float]) -> tuple[np.ndarray, np.ndarray]:
    """The measured q: the node posture interpolated at the point (independently, float64) plus offsets (rad)."""
    config = point[:b.config_axes]
    qhat = np.array([f(config)[0] for f in b.qhat])
    q = np.array(READY_POSE, dtype=float) if b.mode == "position" else np.array(b.table.metadata["spec"]["q_ref"])
    if b.mode == "joint":
        names = b.table.metadata["joint_names"]
        for axis, v in zip(b.table.axes[:b.config_axes], config):
            q[names.index(axis.name)] = v
    q[list(b.joints)] = qhat + np.asarray(offsets[:len(b.joints)])
    return q, qhat


def _exact(robot, b: Built, q: np.ndarray, material: Material, planners: dict) -> float:
    from impact.sim.experiment import table_plan_options

    planner = planners.setdefault(id(b.table), Planner(robot, table_plan_options(b.table)))
    normal = np.array(b.table.metadata["normal"])
    if b.robust:
        return float(plan_robust(planner, q, material, normal=normal)[0].v_max)
    return float(planner.solve(q, material, normal).v_max)


_PLANNERS: dict = {}
unit = st.floats(0.0, 1.0, allow_nan=False)
offset = st.floats(-1.0, 1.0, allow_nan=False)


@settings(max_examples=60, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(kind=st.sampled_from(sorted(SPECS)), fractions=st.lists(unit, min_size=8, max_size=8), pick=unit,
       offsets=st.lists(offset, min_size=7, max_size=7), corner=st.booleans())
def test_ok_lookups_never_exceed_the_exact_planner_at_the_queried_posture(tables, robot, kind, fractions, pick,
                                                                          offsets, corner):
    b = tables[kind]
    point, material = _query(b, fractions, pick)
    # inside the tolerance by 1e-5 rad (float32 postures); corner draws sit on the faces of the tolerance box
    scale = b.tolerance - 1e-5
    q, _ = _posture(b, point, [scale * (math.copysign(1.0, o) if corner else o) for o in offsets])
    assume(np.all(q >= robot.limits.q_min) and np.all(q <= robot.limits.q_max))
    answer = b.table.lookup_checked_one(point, q)
    assert answer.status == Status.OK, (kind, point.tolist(), answer)  # inside the box and the tolerance: ok
    exact = _exact(robot, b, q, material, _PLANNERS)
    assert answer.value <= exact + SOLVER_TOLERANCE, (kind, point.tolist(), q.tolist(), answer.value, exact)
    if b.robust:  # robust <= nominal, so the lookup is below the nominal optimum too
        assert exact <= _exact(robot, Built(**{**b.__dict__, "robust": False}), q, material, {}) + SOLVER_TOLERANCE


@settings(max_examples=40, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(kind=st.sampled_from(sorted(SPECS)), fractions=st.lists(unit, min_size=8, max_size=8), pick=unit,
       joint=st.integers(0, 6), sign=st.sampled_from([-1.0, 1.0]), excess=st.floats(1e-4, 1.0),
       offsets=st.lists(offset, min_size=7, max_size=7))
def test_a_posture_outside_the_tolerance_is_never_ok(tables, kind, fractions, pick, joint, sign, excess, offsets):
    b = tables[kind]
    point, _ = _query(b, fractions, pick)
    k = joint % len(b.joints)
    inside = [0.9 * b.tolerance * o for o in offsets]
    inside[k] = sign * (b.tolerance + excess)  # this joint beyond the tolerance by `excess` rad
    q, _ = _posture(b, point, inside)
    answer = b.table.lookup_checked_one(point, q)
    assert answer.status == Status.POSTURE_MISMATCH and answer.value == 0.0, (kind, answer)
    vector = b.table.lookup_checked(point[None, :], q[None, :])  # the vectorised reader agrees
    assert vector.status[0] == Status.POSTURE_MISMATCH and vector.value[0] == 0.0
