"""Sensors: noise statistics, bias, rates, clocks, frames, signs, seeds."""
from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from impact.errors import InputError
from impact.robot import READY_POSE
from impact.sim.sensors import SensorConfig, Sensors, TrueTrajectory

N_SAMPLES = 20000


def _still_trajectory(robot, force=(1.0, -2.0, 15.0)) -> TrueTrajectory:
    """The arm at rest at READY_POSE pressed by a constant force, 20 s at 1 kHz."""
    n = N_SAMPLES
    q = np.tile(READY_POSE, (n, 1))
    F = np.tile(np.asarray(force, float), (n, 1))
    pos = np.tile(robot.tool_position(READY_POSE), (n, 1))
    return TrueTrajectory(time=np.arange(n) * 1e-3, q=q, qd=np.zeros((n, 7)), tau=np.tile(robot.gravity(READY_POSE), (n, 1)),
                      force=F, z=np.full(n, 0.01), zd=np.zeros(n), f=np.full(n, 15.0), position=pos,
                      phase=np.zeros(n, dtype=np.int8))


@pytest.fixture(scope="module")
def measured(robot):
    cfg = SensorConfig(encoder_noise_rad=1e-4, velocity_noise_rad_s=3e-3, joint_torque_noise_nm=0.07,
                       external_torque_noise_nm=0.12, force_noise_n=0.4, moment_noise_nm=0.02,
                       force_bias_n=(0.5, -0.3, 1.2), clock_offset_s=0.0125, force_rate_hz=500.0, seed=11)
    traj = _still_trajectory(robot)
    return cfg, traj, Sensors(robot, cfg).measure(traj)


def _std_ok(samples: np.ndarray, sigma: float) -> None:
    # Sample standard deviation of many samples: within 3 % (>> 5 standard errors for n >= 10^4).
    assert np.std(samples) == pytest.approx(sigma, rel=0.03)
    assert abs(np.mean(samples)) < 5 * sigma / np.sqrt(samples.size)


def test_noise_levels_match_the_configuration(robot, measured):
    cfg, traj, m = measured
    _std_ok(m.joints.position - traj.q, cfg.encoder_noise_rad)
    _std_ok(m.joints.velocity - traj.qd, cfg.velocity_noise_rad_s)
    _std_ok(m.joints.effort - traj.tau, cfg.joint_torque_noise_nm)
    J = robot.translational_jacobian(READY_POSE)
    tau_ext_true = J.T @ traj.force[0]  # J_p^T F_ext, independent of the sensor code
    _std_ok(m.joints.external_torque - tau_ext_true, cfg.external_torque_noise_nm)
    F_true = traj.force[:: 2]
    _std_ok(m.wrench.force - F_true - np.asarray(cfg.force_bias_n), cfg.force_noise_n)
    _std_ok(m.wrench.torque, cfg.moment_noise_nm)


def test_force_bias_is_constant_and_recoverable(measured):
    cfg, traj, m = measured
    err = m.wrench.force - traj.force[::2]
    se = cfg.force_noise_n / np.sqrt(len(err))
    assert np.allclose(err.mean(axis=0), cfg.force_bias_n, atol=5 * se)


def test_rates_and_clock_offset(measured):
    cfg, traj, m = measured
    assert len(m.joints.time) == N_SAMPLES and len(m.wrench.time) == N_SAMPLES // 2
    assert np.allclose(np.diff(m.wrench.time), 2e-3) and np.allclose(np.diff(m.joints.time), 1e-3)
    assert len(m.pose.time) == N_SAMPLES  # pose rate 1 kHz by default
    # Log times: epoch + robot time; the force stream's stamps are clock_offset ahead.
    assert np.array_equal(m.joints.log_time_ns - cfg.epoch_ns, np.round(m.joints.time * 1e9).astype(np.int64))
    assert np.array_equal(m.joints.stamp_ns, m.joints.log_time_ns)
    assert np.all(m.wrench.stamp_ns - m.wrench.log_time_ns == 12_500_000)
    assert np.all(m.franka.stamp_ns - m.franka.log_time_ns == 12_500_000)


def test_pose_and_franka_state_follow_the_measured_angles(robot, measured):
    cfg, traj, m = measured
    for i in (0, 777, N_SAMPLES - 1):
        T = robot.forward_kinematics(m.joints.position[i])
        assert np.allclose(m.pose.position[i], T.translation, atol=1e-12)
        quat = pin.Quaternion(m.pose.quaternion[i, 3], *m.pose.quaternion[i, :3])  # w, x, y, z
        assert np.allclose(quat.toRotationMatrix(), T.rotation, atol=1e-12)
        O_T_EE = m.franka.O_T_EE[i].reshape(4, 4, order="F")  # column-major, as franka_ros
        assert np.allclose(O_T_EE, T.homogeneous, atol=1e-12)
        # Franka sign: the robot's wrench on the environment, -F_ext (+ bias + noise).
        assert np.allclose(m.franka.O_F_ext_hat_K[i, :3], -traj.force[i] + cfg.force_bias_n, atol=6 * cfg.force_noise_n)
        assert np.allclose(m.franka.K_F_ext_hat_K[i, :3], T.rotation.T @ m.franka.O_F_ext_hat_K[i, :3], atol=1e-12)
    # O_T_EE = O_T_F F_T_EE with the flange panda_link8.
    F_T_EE = m.franka.F_T_EE.reshape(4, 4, order="F")
    pin.framesForwardKinematics(robot.model, robot.data, m.joints.position[5])
    O_T_F = robot.data.oMf[robot.model.getFrameId("panda_link8")].homogeneous
    assert np.allclose(O_T_F @ F_T_EE, m.franka.O_T_EE[5].reshape(4, 4, order="F"), atol=1e-12)
    assert 0.05 < np.linalg.norm(F_T_EE[:3, 3]) < 0.2  # the hand: about 0.1 m from the flange
    tau_hat = m.franka.tau_ext_hat_filtered
    _std_ok(tau_hat + robot.translational_jacobian(READY_POSE).T @ traj.force[0], cfg.external_torque_noise_nm)


def test_wrench_in_the_tool_frame_is_rotated(robot):
    traj = _still_trajectory(robot)
    cfg = SensorConfig(force_noise_n=0.0, wrench_frame=robot.tool_frame, force_bias_n=(0.0, 0.0, 0.7))
    m = Sensors(robot, cfg).measure(traj)
    R = robot.forward_kinematics(READY_POSE).rotation
    assert np.allclose(m.wrench.force[0], R.T @ traj.force[0] + [0.0, 0.0, 0.7], atol=1e-12)
    assert m.wrench.frame_id == "panda_hand_tcp"
    with pytest.raises(InputError):
        Sensors(robot, SensorConfig(wrench_frame="panda_link3"))


def test_same_seed_same_data_other_seed_other_data(robot):
    traj = _still_trajectory(robot)
    a = Sensors(robot, SensorConfig(seed=5)).measure(traj)
    b = Sensors(robot, SensorConfig(seed=5)).measure(traj)
    c = Sensors(robot, SensorConfig(seed=6)).measure(traj)
    for x, y in ((a.joints.position, b.joints.position), (a.wrench.force, b.wrench.force),
                 (a.franka.O_F_ext_hat_K, b.franka.O_F_ext_hat_K)):
        assert np.array_equal(x, y)
    assert not np.array_equal(a.joints.position, c.joints.position)


@pytest.mark.parametrize("kw", [dict(force_rate_hz=300.0), dict(joint_rate_hz=0.0), dict(force_noise_n=-1.0),
                                dict(force_bias_n=(1.0, 2.0)), dict(clock_offset_s=np.inf)])
def test_bad_sensor_settings_are_refused(robot, kw):
    with pytest.raises(InputError):
        Sensors(robot, SensorConfig(**kw)).measure(_still_trajectory(robot))
