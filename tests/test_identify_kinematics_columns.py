"""The column form of identify's forward kinematics (``column_motion`` in impact.identify.kinematics) against
Pinocchio one sample at a time and against the stacked 3x3 products it replaced: positions,
J_p qd and tool rotations of the Panda and FR3 models (and a Panda whose joint axes point the
other way or off the coordinate axes), at random postures and at the postures of sample logs."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from impact.identify.kinematics import BatchKinematics, tool_motion, tool_motion_pinocchio, tool_motion_stacked
from impact.identify.readers import read_log
from impact.robot import RobotModel
from impact.robot.model import READY_POSE, panda_urdf_path
from impact.robot.presets import resolve_robot

SAMPLES = Path(__file__).resolve().parent.parent / "sample_logs"
POS_TOL = 1e-12  # m
VEL_TOL = 1e-12  # m/s
ROT_TOL = 1e-12


@pytest.fixture(scope="module")
def fr3() -> RobotModel:
    return resolve_robot("fr3")


@pytest.fixture(scope="module")
def odd_axes(tmp_path_factory: pytest.TempPathFactory) -> RobotModel:
    """The Panda with joint 2 turning about -z and joint 4 about an axis off x, y and z."""
    text = panda_urdf_path().read_text()
    axes = iter(['<axis xyz="0 0 1"/>', '<axis xyz="0 0 -1"/>', '<axis xyz="0 0 1"/>', '<axis xyz="0.6 0 0.8"/>'])
    text = re.sub(r'<axis xyz="0 0 1"/>', lambda m: next(axes, m.group(0)), text)
    path = tmp_path_factory.mktemp("urdf") / "panda_odd_axes.urdf"
    path.write_text(text)
    robot = RobotModel(urdf=path)
    assert robot.model.joints[4].shortname() == "JointModelRevoluteUnaligned"
    return robot


def _random_postures(robot: RobotModel, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    return rng.uniform(lo, hi, (n, robot.nq)), rng.normal(0.0, 1.0, (n, robot.nq))


def _logged_postures() -> tuple[np.ndarray, np.ndarray]:
    """Joint positions and velocities of two sample logs (a Panda's), every 7th sample."""
    qs, qds = [], []
    for name in ("foam_rosbag2_mcap", "suction_franka_state.bag"):
        joints = read_log([SAMPLES / name]).joints
        assert joints is not None and joints.velocity is not None
        qs.append(joints.position[::7])
        qds.append(joints.velocity[::7])
    return np.concatenate(qs), np.concatenate(qds)


def _agree_with_pinocchio(robot: RobotModel, q: np.ndarray, qd: np.ndarray) -> None:
    p, v, R = tool_motion(robot, q, qd, robot.tool_id, chunk=97)  # several chunks, the last one short
    p0, v0, R0 = tool_motion_pinocchio(robot, q, qd, robot.tool_id)
    assert v is not None and v0 is not None and R is not None and R0 is not None
    assert np.max(np.abs(p - p0)) < POS_TOL
    assert np.max(np.abs(v - v0)) < VEL_TOL
    assert np.max(np.abs(R - R0)) < ROT_TOL
    ps, vs, Rs = tool_motion_stacked(robot, q, qd, robot.tool_id)
    assert vs is not None and Rs is not None
    assert np.max(np.abs(p - ps)) < POS_TOL and np.max(np.abs(v - vs)) < VEL_TOL and np.max(np.abs(R - Rs)) < ROT_TOL


@pytest.mark.parametrize("which", ["panda", "fr3", "odd_axes"])
def test_columns_agree_with_pinocchio_at_random_postures(which: str, robot: RobotModel, fr3: RobotModel,
                                                         odd_axes: RobotModel) -> None:
    model = {"panda": robot, "fr3": fr3, "odd_axes": odd_axes}[which]
    BatchKinematics(model)  # a revolute chain: the column form is the one used
    q, qd = _random_postures(model, 400, seed=len(which))
    _agree_with_pinocchio(model, q, qd)


def test_columns_agree_with_pinocchio_at_logged_postures(robot: RobotModel, fr3: RobotModel) -> None:
    q, qd = _logged_postures()
    assert len(q) > 500
    _agree_with_pinocchio(robot, q, qd)
    _agree_with_pinocchio(fr3, q, qd)  # the same joint values through the FR3's chain


def test_rows_none_velocity_and_no_rotation(robot: RobotModel) -> None:
    """At chosen rows, without velocities and without a rotation frame: the same as the full call's rows."""
    q, qd = _random_postures(robot, 300, seed=5)
    rows = np.array([7, 3, 250, 3, 199, 0])
    p, v, R = tool_motion(robot, q, qd, rows=rows, chunk=4)
    p_all, v_all, _ = tool_motion(robot, q, qd)
    assert R is None and v is not None and v_all is not None
    assert np.array_equal(p, p_all[rows]) and np.array_equal(v, v_all[rows])  # each sample its own
    p_only, none_v, _ = tool_motion(robot, q, None)
    assert none_v is None and np.array_equal(p_only, p_all)
    p0, _, _ = tool_motion_pinocchio(robot, q[:20], None)
    assert np.max(np.abs(p_only[:20] - p0)) < POS_TOL


def test_ready_pose_velocity_is_the_jacobian_times_qd(robot: RobotModel) -> None:
    qd = np.eye(7)  # one joint turning at a time: J_p's columns
    q = np.tile(READY_POSE, (7, 1))
    _, v, _ = tool_motion(robot, q, qd)
    assert v is not None
    assert np.max(np.abs(v.T - robot.translational_jacobian(READY_POSE))) < VEL_TOL
