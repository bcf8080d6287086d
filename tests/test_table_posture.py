"""Posture-checked lookups (issue 9, items 1 and 2): the table answers only within its certified posture tolerance."""
from __future__ import annotations

import json

import numpy as np
import pytest

from impact.material import Material, MaterialDocument, write_material
from impact.plan import Planner, PlanOptions
from impact.robot import READY_POSE
from impact.tables import Axis, Status, Table, encode_table
from impact.tables.posture import first_order_box_minimum, perturbed_postures

FOAM = Material("foam", 1000.0, 20.0, 0.04)
Q_ISSUE = [2.598, -0.241, 1.486, -1.63, 1.552, 0.049, -2.145]  # issue 9, item 1: joints 1, 3, 5-7 far from q_ref

JOINT_GRID = """[configuration]
mode = "joint"
joints = { panda_joint2 = { min = -0.5, max = 0.0, count = 2 }, panda_joint4 = { min = -2.0, max = -1.4, count = 2 } }
[material]
files = ["foam.toml"]
[build]
interior = "none"
"""
POSITION_GRID = """[configuration]
x = { min = 0.44, max = 0.48, count = 2 }
y = { min = -0.02, max = 0.02, count = 2 }
z = { min = 0.24, max = 0.28, count = 2 }
posture_tolerance = 0.03
[material]
files = ["foam.toml"]
[build]
interior = "none"
"""


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    from impact.tables.build import build_table
    from impact.tables.grid import load_grid

    folder = tmp_path_factory.mktemp("posture")
    write_material(folder / "foam.toml", MaterialDocument(FOAM))
    out = {}
    for name, text in (("joint", JOINT_GRID), ("position", POSITION_GRID)):
        (folder / f"{name}.toml").write_text(text)
        build_table(load_grid(folder / f"{name}.toml"), folder / f"{name}.table", workers=1, progress=False)
        out[name] = folder / f"{name}.table"
    return out


@pytest.fixture(scope="module")
def planner(robot) -> Planner:
    return Planner(robot, PlanOptions(secondary="none"))


def test_joint_table_refuses_the_issue_configuration_whose_unchecked_lookup_is_too_high(built, planner, cli):
    t = Table.open(built["joint"])
    point = [-0.241, -1.63, 0.0]  # panda_joint2, panda_joint4, material foam
    exact = planner.solve(np.array(Q_ISSUE), FOAM).v_max
    # the hole: the joints that are not axes taken at q_ref give more than the optimum at the real posture
    assert t.lookup_one(point).value > exact + 0.01
    checked = t.lookup_checked_one(point, Q_ISSUE)
    assert checked.status == Status.POSTURE_MISMATCH and checked.value == 0.0
    r = cli("tables", "lookup", str(built["joint"]), "--q", ",".join(map(str, Q_ISSUE)), "--material", "foam",
            "--json")
    assert r.exit_code == 0, r.stderr
    answer = json.loads(r.stdout)
    assert answer["status"] == "posture_mismatch" and not answer["ok"] and answer["v_safe"] == 0.0
    assert answer["posture_checked"] and "tolerance" in answer["reason"]
    # at q_ref in the other joints, well inside the recorded tolerance: ok and below the optimum there
    q = np.array(READY_POSE, dtype=float)
    q[1], q[3] = -0.241, -1.63
    q[[0, 2, 4, 5, 6]] += 0.015  # default tolerance 0.02 rad
    r = cli("tables", "lookup", str(built["joint"]), "--q", ",".join(map(str, q)), "--material", "foam", "--json")
    answer = json.loads(r.stdout)
    assert answer["ok"] and 0.0 < answer["v_safe"] <= planner.solve(q, FOAM).v_max + 1e-6


def test_the_build_records_the_tolerance_and_the_joints_it_checks(built):
    joint = Table.open(built["joint"]).metadata["posture"]
    assert joint["certified_radius_rad"] == 0.02 and joint["tolerance_rad"] == pytest.approx(0.02 - 1e-6)
    assert joint["free_joint_names"] == [f"panda_joint{i}" for i in range(1, 8)]  # all checked
    t = Table.open(built["joint"])
    q_ref = np.array(READY_POSE, dtype=np.float32)
    for j in (0, 2, 4, 5, 6):  # the fixed joints' node posture is q_ref everywhere
        assert np.all(t.channel(f"q_node_{j}") == q_ref[j])
    # the axis joints' node posture is the node coordinate (so the measured angle must match the query)
    assert np.all(t.channel("q_node_1")[:, :, 0] == np.float32([[-0.5, -0.5], [0.0, 0.0]]))
    assert np.all(t.channel("q_node_3")[:, :, 0] == np.float32([[-2.0, -1.4], [-2.0, -1.4]]))
    assert np.all(t.channel("posture_tolerance") == np.float32(joint["tolerance_rad"]))
    q = np.array(READY_POSE, dtype=float)
    q[1], q[3] = -0.241, -1.63
    assert t.lookup_checked_one([-0.241, -1.63, 0], q).ok
    assert t.lookup_checked_one([-0.1, -1.63, 0], q).status == Status.POSTURE_MISMATCH  # coordinate != angle


def test_position_table_interpolation_error_is_the_cell_centre_ik_against_the_node_mean(built, robot):
    # interior = "none": the build measures the interpolation error by IK at the cell centre
    from impact.sim.experiment import NodePosture

    t = Table.open(built["position"])
    info = t.metadata["posture"]
    posture = NodePosture.of_table(t)
    normal = np.array(t.metadata["normal"])
    nodes = [posture.configuration(robot, np.array([x, y, z]), normal)
             for x in (0.44, 0.48) for y in (-0.02, 0.02) for z in (0.24, 0.28)]
    centre = posture.configuration(robot, np.array([0.46, 0.0, 0.26]), normal)
    error = float(np.max(np.abs(centre - np.mean(nodes, axis=0))))
    assert info["interpolation_error_rad"] == pytest.approx(error, abs=1e-9)
    assert info["tolerance_rad"] == pytest.approx(0.03 - error - 1e-6, abs=1e-12) and info["tolerance_rad"] > 0.01
    stored = np.stack([t.channel(f"q_node_{j}")[..., 0].reshape(-1) for j in range(7)], axis=1)
    assert np.max(np.abs(stored - np.array(nodes))) < 1e-6  # the node postures, in C order (float32)


def test_first_order_box_minimum_is_the_corner_minimum_of_a_linear_function():
    rng = np.random.default_rng(3)
    q0, g, r = rng.uniform(-1, 1, 7), rng.normal(0, 0.4, 7), 0.05
    f = lambda q: 0.7 + g @ (q - q0)  # noqa: E731
    samples = perturbed_postures(q0, range(7), r, np.full(7, -5.0), np.full(7, 5.0))
    assert len(samples) == 15
    corners = min(f(q0 + r * np.array(s)) for s in np.ndindex(*(2,) * 7) for s in [np.array(s) * 2 - 1])
    values = [f(q) for q in samples[1:]]
    assert first_order_box_minimum(f(q0), values, allowance=1.0) == pytest.approx(corners, abs=1e-12)
    assert first_order_box_minimum(f(q0), values) == pytest.approx(max(0.0, 0.7 + 2 * (corners - 0.7)), abs=1e-12)
    # clipped at a joint limit: the box ends there
    clipped = perturbed_postures(q0, [0], r, q0 - 0.01, q0 + 1.0)
    assert clipped[2][0] == pytest.approx(q0[0] - 0.01)
    assert first_order_box_minimum(0.4, [0.5, 0.0]) == 0.0  # a failed perturbed solve counts as 0


def test_a_table_without_posture_data_refuses_posture_checked_lookups(tmp_path, cli):
    axes = [Axis.regular("x", "m", 0.4, 0.5, 2), Axis.regular("y", "m", -0.1, 0.1, 2),
            Axis.regular("z", "m", 0.2, 0.3, 2), Axis.discrete("material", ["foam"])]
    v = np.full((2, 2, 2, 1), 0.5, dtype=np.float32)
    data = encode_table(axes, {"v_safe": v, "v_max": v, "status": np.zeros((2, 2, 2, 1), np.uint8)}, {})
    (tmp_path / "old.table").write_bytes(data)
    t = Table.from_bytes(data)
    assert not t.posture_checked and t.posture_joints == ()
    assert t.lookup_one([0.45, 0.0, 0.25, 0]).ok
    assert t.lookup_checked_one([0.45, 0.0, 0.25, 0], READY_POSE).status == Status.POSTURE_UNAVAILABLE
    assert t.lookup_checked_one([0.9, 0.0, 0.25, 0], READY_POSE).status == Status.OUT_OF_RANGE  # coordinates first
    r = cli("tables", "lookup", str(tmp_path / "old.table"), "--position", "0.45,0,0.25", "--material", "foam",
            "--q", ",".join(map(str, READY_POSE)), "--json")
    answer = json.loads(r.stdout)
    assert answer["status"] == "posture_unavailable" and answer["v_safe"] == 0.0 and "rebuild" in answer["reason"]


def test_vectorised_checked_lookup_equals_the_scalar_one_bit_for_bit():
    import importlib.util
    from pathlib import Path

    from impact.errors import TableError

    path = Path(__file__).resolve().parents[1] / "runtime" / "tests" / "write_vectors.py"
    spec = importlib.util.spec_from_file_location("write_vectors", path)
    vectors = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(vectors)
    measured_postures, posture, queries = vectors.measured_postures, vectors.posture, vectors.queries

    rng = np.random.default_rng(11)
    axes, channels, margin = posture(rng)
    t = Table.from_bytes(encode_table(axes, channels, {}, margin=margin))
    pts = queries(axes, rng, 600)
    q = measured_postures(t, pts, rng)
    vector = t.lookup_checked(pts, q)
    statuses = set()
    for i in range(len(pts)):
        one = t.lookup_checked_one(pts[i], q[i])
        assert (np.float32(one.value).view(np.uint32), int(one.status)) == \
            (vector.value[i].view(np.uint32), int(vector.status[i])), i
        statuses.add(one.status)
    assert {Status.OK, Status.POSTURE_MISMATCH, Status.NOT_FINITE, Status.UNREACHABLE} <= statuses
    with pytest.raises(TableError, match="joints 0..6"):
        t.lookup_checked_one(pts[0], q[0][:6])


def test_position_table_speed_limit_checks_the_measured_posture(built, robot, planner, cli):
    from impact.sim.closed_loop import PlannerSpeedLimit, TableSpeedLimit
    from impact.sim.experiment import NodePosture

    t = Table.open(built["position"])
    p = np.array([0.455, 0.005, 0.262])
    q_node = NodePosture.of_table(t).configuration(robot, p, np.array([0.0, 0.0, -1.0]))
    zero = np.zeros(7)
    plain = TableSpeedLimit(t, FOAM)
    at_node = plain(q_node, zero, p)
    assert at_node.ok and at_node.value == t.lookup_one([*p, 0]).value > 0
    elbow = q_node.copy()
    elbow[2] += 0.2  # another null-space/elbow posture: outside the 0.03 rad tolerance
    refused = plain(elbow, zero, p)
    assert not refused.ok and refused.value == 0.0 and refused.status == "POSTURE_MISMATCH"
    exact = planner.solve(elbow, FOAM).v_max
    fallback = TableSpeedLimit(t, FOAM, fallback=PlannerSpeedLimit(planner, FOAM, np.array([0.0, 0.0, -1.0])),
                               cap_with_table=False)
    answer = fallback(elbow, zero, p)
    assert answer.ok and answer.value == pytest.approx(exact, abs=1e-12)  # the planner at the measured posture
    assert fallback.fallbacks == 1 and "POSTURE_MISMATCH" in answer.status
    capped = TableSpeedLimit(t, FOAM, fallback=PlannerSpeedLimit(planner, FOAM, np.array([0.0, 0.0, -1.0])))
    answer = capped(elbow, zero, p)  # the table's value caps it (a cap only: never above the planner)
    assert answer.ok and answer.value == pytest.approx(min(exact, float(at_node.value)), abs=1e-12)
    # the CLI takes the measured q beside the position
    r = cli("tables", "lookup", str(built["position"]), "--position", ",".join(map(str, p)), "--material", "foam",
            "--q", ",".join(map(str, elbow)), "--json")
    assert json.loads(r.stdout)["status"] == "posture_mismatch"
    r = cli("tables", "lookup", str(built["position"]), "--position", ",".join(map(str, p)), "--material", "foam",
            "--q", ",".join(map(str, q_node)), "--json")
    answer = json.loads(r.stdout)
    assert answer["ok"] and answer["v_safe"] == pytest.approx(float(at_node.value), abs=1e-7)


def test_grid_spec_posture_tolerance_is_validated():
    from impact.errors import TableError
    from impact.tables.grid import GridSpec, parse_grid

    base = {"configuration": {"x": {"min": 0.4, "max": 0.5, "count": 2}, "y": {"min": 0.0, "max": 0.1, "count": 2},
                              "z": {"min": 0.2, "max": 0.3, "count": 2}},
            "material": {"stiffness": {"min": 500.0, "max": 900.0, "count": 2}, "damping": 10.0,
                         "max_penetration": 0.02}}
    assert parse_grid(base).posture_tolerance == 0.02
    for bad in (-0.01, 0.6, float("nan"), True):
        with pytest.raises(TableError, match="configuration.posture_tolerance"):
            parse_grid({**base, "configuration": {**base["configuration"], "posture_tolerance": bad}})
    old = json.loads(parse_grid(base).to_json())
    del old["posture_tolerance"]  # a spec stored by a build before posture certification: nothing certified
    assert GridSpec.from_json(json.dumps(old)).posture_tolerance == 0.0
