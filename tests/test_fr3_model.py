"""The FR3 model (impact/data/fr3.urdf via impact.robot.presets) against the published MJCF figures.

The MJCF is parsed here with xml.etree and its chain composed with this file's own quaternion
arithmetic: an independent computation of the flange pose, the link masses and centres of mass,
and the gravity torques (from the masses and centres of mass alone).
"""
from __future__ import annotations

import math
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from impact.errors import ImpactError, InputError, ModelError
from impact.robot.limits import FR3_LIMITS
from impact.robot.presets import (
    FR3_FLANGE_FRAME,
    FRANKA_HAND_F_T_EE,
    check_fr3,
    choose_robot,
    fr3_urdf_path,
    parse_f_t_ee,
    resolve_robot,
)

MJCF = Path(__file__).resolve().parents[2] / "shared" / "models" / "franka_fr3_v2" / "fr3v2_bodies.xml"


def _quat_matrix(w: float, x: float, y: float, z: float) -> np.ndarray:
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def _rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def _floats(e, key: str, default: str) -> list[float]:
    return [float(v) for v in e.get(key, default).split()]


class MjcfChain:
    """The serial chain of fr3v2_bodies.xml: per body its offset, rotation, joint and inertial."""

    def __init__(self, path: Path) -> None:
        root = ET.parse(path).getroot()
        body = root.find("worldbody/body/body")  # fr3v2_link0
        self.bodies = []
        while body is not None:
            joint = body.find("joint")
            inertial = body.find("inertial")
            self.bodies.append({
                "name": body.get("name"),
                "pos": np.array(_floats(body, "pos", "0 0 0")),
                "R": _quat_matrix(*_floats(body, "quat", "1 0 0 0")),
                "joint": None if joint is None else {"range": _floats(joint, "range", "0 0"),
                                                     "axis": np.array(_floats(joint, "axis", "0 0 1"))},
                "mass": None if inertial is None else float(inertial.get("mass")),
                "com": None if inertial is None else np.array(_floats(inertial, "pos", "0 0 0")),
            })
            body = body.find("body")
        defaults = root.find("default/default/joint")
        self.armature = float(defaults.get("armature"))

    def poses(self, q: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """World rotation and position of every body frame (after its joint's rotation)."""
        R, p, k, out = np.eye(3), np.zeros(3), 0, []
        for b in self.bodies:
            p = p + R @ b["pos"]
            R = R @ b["R"]
            if b["joint"] is not None:
                assert np.allclose(b["joint"]["axis"], [0, 0, 1])
                R = R @ _rot_z(q[k])
                k += 1
            out.append((R, p))
        return out

    def gravity_torques(self, q: np.ndarray, g: float = 9.81) -> np.ndarray:
        """tau_i = sum_j>=i axis_i . (r_ij x m_j g) with r_ij from joint i to body j's centre of mass."""
        poses = self.poses(q)
        joints = [(i, poses[i]) for i, b in enumerate(self.bodies) if b["joint"] is not None]
        tau = np.zeros(len(joints))
        for k, (i, (Ri, pi)) in enumerate(joints):
            axis = Ri[:, 2]
            for j in range(i, len(self.bodies)):
                b = self.bodies[j]
                if b["mass"] is None:
                    continue
                Rj, pj = poses[j]
                c = pj + Rj @ b["com"]
                tau[k] += axis @ np.cross(c - pi, np.array([0, 0, -b["mass"] * g]))
        return -tau  # the torque that holds the arm against gravity


@pytest.fixture(scope="module")
def chain() -> MjcfChain:
    if not MJCF.is_file():
        pytest.skip(f"{MJCF} (shared/) is absent")
    return MjcfChain(MJCF)


@pytest.fixture(scope="module")
def fr3():
    return resolve_robot("fr3")


def _random_q(rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(FR3_LIMITS.q_min, FR3_LIMITS.q_max)


def test_flange_pose_matches_the_mjcf_chain(chain, fr3):
    import pinocchio as pin

    fid = fr3.model.getFrameId(FR3_FLANGE_FRAME)
    rng = np.random.default_rng(11)
    worst = 0.0
    for q in [np.zeros(7)] + [_random_q(rng) for _ in range(50)]:
        R_ref, p_ref = chain.poses(q)[-1]  # link8, the flange
        pin.framesForwardKinematics(fr3.model, fr3.data, q)
        pose = fr3.data.oMf[fid]
        worst = max(worst, float(np.abs(pose.translation - p_ref).max()), float(np.abs(pose.rotation - R_ref).max()))
    assert worst < 1e-9
    # the flange sits 0.107 m along link7's z
    assert chain.bodies[-1]["name"] == "fr3v2_link8" and np.allclose(chain.bodies[-1]["pos"], [0, 0, 0.107])


def test_masses_centres_and_armature_match_the_mjcf(chain, fr3):
    moving = [b for b in chain.bodies if b["joint"] is not None]
    masses = [fr3.model.inertias[i].mass for i in range(1, 8)]
    assert masses == pytest.approx([b["mass"] for b in moving], rel=1e-12)
    for i, b in enumerate(moving, start=1):
        assert np.allclose(fr3.model.inertias[i].lever, b["com"], atol=1e-12)
    assert np.allclose(fr3.model.armature, chain.armature)


def test_gravity_torques_match_an_independent_sum(chain, fr3):
    rng = np.random.default_rng(3)
    g = float(np.linalg.norm(fr3.model.gravity.linear))
    for q in [np.zeros(7)] + [_random_q(rng) for _ in range(20)]:
        assert np.allclose(fr3.gravity(q), chain.gravity_torques(q, g), atol=1e-6)
    # and the figures are not trivially small: joint 2 holds the outstretched arm with tens of N m
    assert abs(chain.gravity_torques(np.array([0, 1.5, 0, -0.2, 0, 1.6, 0]), g)[1]) > 20.0


def test_published_limits_inside_the_mechanical_ranges(chain):
    ranges = np.array([b["joint"]["range"] for b in chain.bodies if b["joint"] is not None])
    # Franka's published control limits lie inside (or on) the model's mechanical ranges, within 0.16 rad
    assert np.all(FR3_LIMITS.q_min >= ranges[:, 0]) and np.all(FR3_LIMITS.q_max <= ranges[:, 1])
    assert np.all(FR3_LIMITS.q_min - ranges[:, 0] < 0.16) and np.all(ranges[:, 1] - FR3_LIMITS.q_max < 0.16)


def test_tool_frame_is_flange_times_f_t_ee(fr3):
    rng = np.random.default_rng(5)
    q = _random_q(rng)
    flange = resolve_robot("fr3", tool_frame=FR3_FLANGE_FRAME).forward_kinematics(q).homogeneous
    assert fr3.tool_frame == "fr3_ee"
    assert np.allclose(fr3.forward_kinematics(q).homogeneous, flange @ FRANKA_HAND_F_T_EE, atol=1e-12)
    T = parse_f_t_ee("0.01,-0.02,0.15,0.1,0.2,-0.3")
    tooled = resolve_robot("fr3", f_t_ee=T)
    assert np.allclose(tooled.forward_kinematics(q).homogeneous, flange @ T, atol=1e-12)
    # libfranka's column-major 16 numbers give the same transform
    assert np.allclose(parse_f_t_ee(",".join(repr(float(v)) for v in T.T.reshape(-1))), T)


def test_f_t_ee_roll_pitch_yaw_is_scipys_extrinsic_xyz():
    """The 6-number --f-t-ee: rotation as scipy's Rotation.from_euler("xyz") (an independent implementation)."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(11)
    for _ in range(200):
        xyz, rpy = rng.uniform(-0.2, 0.2, 3), rng.uniform(-3.2, 3.2, 3)
        T = parse_f_t_ee(",".join(repr(float(v)) for v in (*xyz, *rpy)))
        assert np.allclose(T[:3, :3], Rotation.from_euler("xyz", rpy).as_matrix(), rtol=0.0, atol=2e-15)
        assert np.array_equal(T[:3, 3], xyz) and np.array_equal(T[3], [0.0, 0.0, 0.0, 1.0])


def test_damaged_model_file_is_refused_at_load(tmp_path):
    text = fr3_urdf_path().read_text()
    bad = tmp_path / "fr3.urdf"
    bad.write_text(text.replace('<mass value="2.2375"/>', '<mass value="2.3375"/>'))
    with pytest.raises(ModelError, match="masses"):
        check_fr3(bad)
    shifted = tmp_path / "fr3_shift.urdf"
    shifted.write_text(text.replace('xyz="0 0 0.107"', 'xyz="0 0 0.117"'))
    with pytest.raises(ModelError, match="flange"):
        check_fr3(shifted)
    check_fr3(fr3_urdf_path())  # the shipped file passes


def test_panda_stays_the_default_and_choices_are_checked():
    panda = resolve_robot()
    assert panda.tool_frame == "panda_hand_tcp" and panda.limits.name == "panda"
    assert choose_robot("fr3").limits.joint_names == tuple(f"fr3_joint{i}" for i in range(1, 8))
    assert np.array_equal(choose_robot("fr3").limits.qd_max, FR3_LIMITS.qd_max)
    with pytest.raises(InputError, match="unknown robot"):
        choose_robot("ur5")
    with pytest.raises(InputError):
        choose_robot("fr3", urdf=shutil.which("python3"))
    with pytest.raises(InputError, match="f-t-ee"):
        parse_f_t_ee("1,2")


def test_cli_plan_with_robot_fr3(capsys):
    """`--robot fr3` works where --urdf/--limits do: plan at the FR3's ready pose."""
    import json

    from impact.cli.app import main

    q = "0,-0.785,0,-2.356,0,1.571,0.785"
    args = ["plan", "--q", q, "--stiffness", "1000", "--damping", "20", "--max-penetration", "0.05", "--json"]
    with pytest.raises(SystemExit) as exc:
        main(args + ["--robot", "fr3"])
    assert exc.value.code in (0, None)
    fr3_plan = json.loads(capsys.readouterr().out)
    expected = resolve_robot("fr3").effective_mass(np.array([float(v) for v in q.split(",")]), [0, 0, -1])
    assert fr3_plan["effective_mass"] == pytest.approx(expected, rel=1e-9)
    with pytest.raises(SystemExit):
        main(args)
    panda_plan = json.loads(capsys.readouterr().out)
    assert panda_plan["effective_mass"] != pytest.approx(fr3_plan["effective_mass"], rel=1e-3)


def test_errors_are_impact_errors():
    with pytest.raises(ImpactError):
        resolve_robot("fr3", limits="nonexistent")


GRID_FR3 = """
[robot]
robot = "fr3"
f_t_ee = [0.0, 0.0, 0.1]
[configuration]
mode = "position"
x = { min = 0.40, max = 0.50, count = 2 }
y = { min = -0.05, max = 0.05, count = 2 }
z = { min = 0.25, max = 0.35, count = 2 }
[material]
stiffness = { min = 900.0, max = 1100.0, count = 2 }
damping = 20.0
max_penetration = 0.03
[build]
interior = "none"
"""


def test_grid_spec_robot_fr3_builds_an_fr3_table(tmp_path, cli):
    """`[robot] robot = "fr3"` in a grid spec: the table's nodes carry the FR3 model's effective mass with the
    tool F_T_EE, computed here independently at the build's IK configuration of a node."""
    import tomllib

    from impact.tables.grid import parse_grid
    from impact.tables.reader import Table

    spec = parse_grid(tomllib.loads(GRID_FR3))
    assert (spec.robot, spec.tool_frame, spec.limits) == ("fr3", "fr3_ee", "fr3")
    assert np.allclose(np.array(spec.f_t_ee).reshape(4, 4).T, parse_f_t_ee("0,0,0.1"))
    legacy = parse_grid(tomllib.loads(GRID_FR3.replace('robot = "fr3"\nf_t_ee = [0.0, 0.0, 0.1]\n', "")))
    assert (legacy.robot, legacy.tool_frame, legacy.f_t_ee) == ("panda", "panda_hand_tcp", None)
    (tmp_path / "g.toml").write_text(GRID_FR3)
    r = cli("tables", "build", str(tmp_path / "g.toml"), "-o", str(tmp_path / "t.table"))
    assert r.exit_code == 0, r.stderr
    table = Table.open(tmp_path / "t.table")
    robot = resolve_robot("fr3", f_t_ee=parse_f_t_ee("0,0,0.1"))
    node = np.array([0.40, -0.05, 0.25])
    q = robot.inverse_kinematics(node, np.array(spec.normal), q_ref=np.array(spec.q_ref), tol=spec.ik_tolerance,
                                 posture_gain=spec.ik_posture_gain)
    assert np.allclose(robot.tool_position(q), node, atol=1e-5)
    got = table.lookup_one([0.40, -0.05, 0.25, 900.0], channel="effective_mass")
    assert got.ok and got.value == pytest.approx(robot.effective_mass(q, spec.normal), rel=1e-5)
    panda = resolve_robot().effective_mass(resolve_robot().inverse_kinematics(node, np.array(spec.normal)),
                                           spec.normal)
    assert abs(got.value - panda) > 0.05  # and it is not the Panda's


GRID_FR3_JOINT = """
[robot]
robot = "fr3"
[configuration]
mode = "joint"
q_ref = [0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398]
joints = { fr3_joint2 = { min = -0.9, max = -0.7, count = 2 }, fr3_joint4 = { min = -2.4, max = -2.2, count = 2 } }
[material]
stiffness = { min = 1000.0, max = 1200.0, count = 2 }
damping = 20.0
max_penetration = 0.03
[build]
interior = "none"
"""


def test_fr3_joint_table_uses_the_fr3_joint_names(tmp_path, cli):
    """A joint-mode FR3 grid names fr3_joint axes; the table records the FR3's joint names, and a node's
    value equals the FR3 planner at that node (posture certificate included) or is below it."""
    from impact.material import Material
    from impact.plan import PlanOptions, Planner
    from impact.tables.reader import Table

    (tmp_path / "g.toml").write_text(GRID_FR3_JOINT)
    r = cli("tables", "build", str(tmp_path / "g.toml"), "-o", str(tmp_path / "t.table"))
    assert r.exit_code == 0, r.stderr
    table = Table.open(tmp_path / "t.table")
    assert table.metadata["joint_names"] == [f"fr3_joint{i}" for i in range(1, 8)]
    assert [a.name for a in table.axes][:2] == ["fr3_joint2", "fr3_joint4"]
    q = np.array([0.0, -0.9, 0.0, -2.4, 0.0, 1.570796, 0.785398])
    robot = resolve_robot("fr3")
    optimum = Planner(robot, PlanOptions()).solve(q, Material("m", 1000.0, 20.0, 0.03), np.array([0.0, 0.0, -1.0])).v_max
    got = table.lookup_checked_one([-0.9, -2.4, 1000.0], q)
    assert got.ok and 0.0 < got.value <= optimum
