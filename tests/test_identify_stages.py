"""The stages of identify_log on their own, against closed forms and the robot model (pinocchio)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from impact.identify.align import AlignedStreams
from impact.identify.contacts import WINDOW_MARGIN_S, detect_contacts
from impact.identify.frames import Reading
from impact.identify.kinds import FrameKind, Method
from impact.identify.methods import PoseKinematics, choose_method, kinematics_for
from impact.identify.options import IdentifyOptions
from impact.identify.streams import JointStream, PoseStream

SAMPLES = Path(__file__).resolve().parent.parent / "sample_logs"


def _stamps(t: np.ndarray) -> np.ndarray:
    return np.round(t * 1e9).astype(np.int64)


def test_pose_kinematics_against_the_closed_form() -> None:
    """Velocity differentiated per window (none across the jump between windows) and the rotation
    of the logged orientation, against p'(t) and R_z(a(t)) written out."""
    t = np.arange(1000) / 1000.0
    p = np.stack([0.4 + 0.02 * np.sin(2 * np.pi * t), 0.01 * t**2, 0.3 - 0.03 * np.cos(3 * t)], axis=1)
    v = np.stack([0.04 * np.pi * np.cos(2 * np.pi * t), 0.02 * t, 0.09 * np.sin(3 * t)], axis=1)
    a = 0.5 * t
    quat = np.stack([0 * a, 0 * a, np.sin(a / 2), np.cos(a / 2)], axis=1)
    pose = PoseStream("/pose", "geometry_msgs/msg/PoseStamped", _stamps(t), _stamps(t), "base", position=p,
                      orientation=quat, child_frame_id="tool")
    windows = [(100, 400), (600, 900)]
    rows = np.concatenate([np.arange(x, y) for x, y in windows])
    notes: list[str] = []
    tool = Reading(FrameKind.POSE, "the tool frame", True, "")
    m = kinematics_for(Method.POSE, None, pose).motion(rows, t[rows], windows, notes, tool)
    assert np.array_equal(m.position, p[rows])
    assert np.max(np.abs(m.velocity - v[rows])) < 2e-5  # m/s, quadratic Savitzky-Golay at 1 kHz
    rz = np.zeros((len(rows), 3, 3))
    c, s = np.cos(a[rows]), np.sin(a[rows])
    rz[:, 0, 0], rz[:, 0, 1], rz[:, 1, 0], rz[:, 1, 1], rz[:, 2, 2] = c, -s, s, c, 1.0
    assert m.rotation is not None and np.allclose(m.rotation, rz, atol=1e-12)
    assert notes == ["tool velocity differentiated from the positions of /pose"]
    base = PoseKinematics(pose).motion(rows, t[rows], windows, [], Reading(FrameKind.BASE, "the base frame", True, ""))
    assert base.rotation is None and np.array_equal(base.velocity, m.velocity)


def test_joint_kinematics_against_pinocchio(robot) -> None:
    """Position, rotation of a model frame and J_p qd against the robot model one sample at a time."""
    rng = np.random.default_rng(3)
    q0 = np.array([0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398])
    q = q0 + rng.normal(0, 0.1, (40, 7))
    qd = rng.normal(0, 0.3, (40, 7))
    t = np.arange(40) / 1000.0
    joints = JointStream("/joint_states", "sensor_msgs/msg/JointState", _stamps(t), _stamps(t),
                         names=tuple(robot.joint_names), position=q, velocity=qd)
    frame = Reading(FrameKind.MODEL_FRAME, "tool", True, "", robot.tool_frame)
    rows = np.arange(5, 35)
    plain = kinematics_for(Method.JOINTS, robot, joints).motion(rows, t[rows], [(5, 35)], [], frame)
    for i, r in enumerate(rows):
        pose = robot.forward_kinematics(q[r])
        assert np.allclose(plain.position[i], pose.translation, atol=1e-12)
        assert plain.rotation is not None and np.allclose(plain.rotation[i], pose.rotation, atol=1e-12)
        assert np.allclose(plain.velocity[i], robot.tool_jacobian(q[r])[:3] @ qd[r], atol=1e-12)
    assert kinematics_for(Method.TORQUES, robot, joints).motion(rows, t[rows], [(5, 35)], []).rotation is None


def test_detect_contacts_finds_the_constructed_contacts() -> None:
    """Two half-sine presses of 10 N on a biased, noisy force: bias, noise, where the force crosses
    the threshold, and the windows grown by WINDOW_MARGIN_S, against the construction."""
    rng = np.random.default_rng(7)
    rate = 500.0
    t = np.arange(int(4 * rate)) / rate
    bias = np.array([0.3, -0.2, 0.5])
    force = bias + rng.normal(0, 0.05, (len(t), 3))
    presses = [(1.0, 1.4), (2.5, 3.0)]
    for a, b in presses:
        inside = (t >= a) & (t <= b)
        force[inside, 2] += 10.0 * np.sin(np.pi * (t[inside] - a) / (b - a))
    kin = PoseStream("/pose", "geometry_msgs/msg/PoseStamped", _stamps(t), _stamps(t), position=np.zeros((len(t), 3)))
    aligned = AlignedStreams(kin, None, t, 1 / rate, "", [], np.arange(len(t)), force, t)
    c = detect_contacts(aligned, IdentifyOptions(threshold=2.0))
    assert np.allclose(c.bias.force, bias, atol=0.02)
    assert c.noise_n == pytest.approx(0.05, rel=0.2)
    assert len(c.rough) == 2
    for (start, stop), (a, b) in zip(c.rough, presses):
        # 10 sin(pi u) = 2 N at u = asin(0.2) / pi of the press
        u = np.arcsin(0.2) / np.pi * (b - a)
        assert abs(t[start] - (a + u)) <= 3 / rate and abs(t[stop - 1] - (b - u)) <= 3 / rate
    margin = round(WINDOW_MARGIN_S * rate)
    assert c.windows == [(s - margin, e + margin) for s, e in c.rough]
    assert np.array_equal(c.window_rows(), np.concatenate([np.arange(s, e) for s, e in c.windows]))
    assert np.array_equal(c.window_force, (force - c.bias.force)[c.window_rows()])
    assert c.rough_local == [(int(np.flatnonzero(c.window_rows() == s)[0]), int(np.flatnonzero(c.window_rows() == e - 1)[0]) + 1)
                             for s, e in c.rough]


def test_choose_method_gives_the_enum(robot) -> None:
    from impact.identify.readers import TopicRequest, read_log

    log = read_log([SAMPLES / "foam_rosbag2_mcap"], TopicRequest(None, None, None, None))
    names = tuple(robot.joint_names)
    assert choose_method(log, None, {}, names)[0] is Method.JOINTS
    assert choose_method(log, None, {}, None)[0] is Method.POSE  # no robot model: the tool pose
    method, why = choose_method(log, Method.TORQUES, {}, names)
    assert method is Method.TORQUES and why == ["method torques (given)"] and f"{method}" == "torques"
