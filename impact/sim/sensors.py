"""Realistic sensing of a simulated run: noise, bias, own rates, clock offsets.

The simulation produces a ground-truth :class:`TrueTrajectory` at its own rate
(1 kHz). :class:`Sensors` turns it into the streams a real set-up records:

- joints (``joint_rate_hz``): encoder angles ``q + N(0, encoder_noise)``,
  reported velocities ``qd + N(0, velocity_noise)``, measured joint torques
  ``tau_J = tau_applied + N(0, joint_torque_noise)`` and external joint torques
  ``tau_ext = J_p(q)^T F_ext + N(0, external_torque_noise)``, where
  ``F_ext = -f n`` is the force of the material on the tool;
- force sensor (``force_rate_hz``, e.g. 500 Hz beside 1 kHz joints): the wrench
  of the material on the tool, ``[F_ext; 0] + bias + noise``, expressed in
  ``wrench_frame`` (the base frame ``panda_link0`` or the tool frame); the
  bias is constant in that frame; the moment is about the tool point;
- tool pose (``pose_rate_hz``): forward kinematics of the *measured* angles;
- a Franka-like state at the joint rate (``O_F_ext_hat_K`` etc., see
  :class:`FrankaStateStream` for its sign convention).

Time: ``time`` is the robot clock (s since the start of the run). A stream's
log (receive) time is ``epoch + time``; header stamps equal the log time
except for the force-carrying stream (wrench, Franka state), whose stamps are
``clock_offset_s`` ahead: its sensor runs on another clock. ``force_latency_s``
delays the wrench stream as a whole (header stamps *and* log times later by
that much than the instant measured: a sensor filter, a driver that stamps on
receipt), so that no stamp reveals it.

All randomness comes from one ``numpy.random.Generator`` seeded by ``seed``,
drawn in a fixed order, so one seed gives the same data every time.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from impact.errors import InputError
from impact.robot.model import RobotModel

BASE_FRAME = "panda_link0"
FLANGE_FRAME = "panda_link8"
DEFAULT_EPOCH_NS = 1_700_000_000_000_000_000  # 2023-11-14T22:13:20Z: log times look like real ROS times


@dataclass(frozen=True)
class TrueTrajectory:
    """Ground truth of a run at the simulation rate (one row per control period).

    Not the planner's :class:`impact.plan.result.Trajectory`, though both are time series of ``z``, ``zd``
    and ``f``: that one is the MPC's *plan* of the penetration alone (the contact direction, ``h + 1``
    states on the planning step, with the inputs that produce them, from the contact instant); this one
    is what the simulated arm *did* over a whole run (every joint, the torques, the 3-D force and the
    tool position at 1 kHz), the input of :class:`Sensors`. Neither holds the other's fields.
    """

    time: np.ndarray  # (N,) s
    q: np.ndarray  # (N, n) rad
    qd: np.ndarray  # (N, n) rad/s
    tau: np.ndarray  # (N, n) applied (clipped) joint torque, N m
    force: np.ndarray  # (N, 3) force of the material on the tool, N, base frame (= -f n)
    z: np.ndarray  # (N,) penetration, m
    zd: np.ndarray  # (N,) penetration rate, m/s
    f: np.ndarray  # (N,) normal force magnitude, N
    position: np.ndarray  # (N, 3) tool position, m, base frame
    phase: np.ndarray  # (N,) int: 0 free motion, 1 sinusoid, 2..6 impacts 1..5 (see learning.PHASES)

    def __len__(self) -> int:
        return int(self.time.shape[0])


@dataclass(frozen=True)
class SensorConfig:
    """Rates, noise levels (standard deviations), bias and clocks of the sensors."""

    joint_rate_hz: float = 1000.0
    force_rate_hz: float = 500.0
    pose_rate_hz: float = 1000.0
    encoder_noise_rad: float = 2e-5
    velocity_noise_rad_s: float = 2e-3
    joint_torque_noise_nm: float = 0.05
    external_torque_noise_nm: float = 0.1
    force_noise_n: float = 0.3  # per axis
    moment_noise_nm: float = 0.01  # per axis
    force_bias_n: tuple[float, float, float] = (0.0, 0.0, 0.0)  # constant, in the wrench frame
    clock_offset_s: float = 0.0  # force stream header stamps minus log time
    force_latency_s: float = 0.0  # wrench stamps and log times both this late (s, >= 0): invisible in the stamps
    wrench_frame: str = BASE_FRAME  # "panda_link0" (base) or the robot's tool frame
    epoch_ns: int = DEFAULT_EPOCH_NS
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("joint_rate_hz", "force_rate_hz", "pose_rate_hz"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise InputError(f"{name.replace('_hz', '')} = {value} Hz must be positive")
        for name in ("encoder_noise_rad", "velocity_noise_rad_s", "joint_torque_noise_nm",
                     "external_torque_noise_nm", "force_noise_n", "moment_noise_nm"):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0:
                raise InputError(f"noise level {name} = {value} must be zero or positive")
        if len(self.force_bias_n) != 3 or not np.all(np.isfinite(self.force_bias_n)):
            raise InputError(f"force bias {self.force_bias_n} must be three finite numbers (N)")
        if not np.isfinite(self.clock_offset_s):
            raise InputError(f"clock offset {self.clock_offset_s} s is not finite")
        if not np.isfinite(self.force_latency_s) or not 0.0 <= self.force_latency_s <= 1.0:
            raise InputError(f"force latency {self.force_latency_s} s must be between 0 and 1 s")

    @staticmethod
    def for_run(noisy: bool, seed: int = 0) -> "SensorConfig":
        """The default sensors with ``seed`` when ``noisy``, else :meth:`ideal` ones."""
        return SensorConfig(seed=seed) if noisy else SensorConfig.ideal()

    @staticmethod
    def ideal(seed: int = 0) -> "SensorConfig":
        """Noise-free sensors, the force sensor at the 1 kHz control rate."""
        return SensorConfig(force_rate_hz=1000.0, encoder_noise_rad=0.0, velocity_noise_rad_s=0.0,
                            joint_torque_noise_nm=0.0, external_torque_noise_nm=0.0, force_noise_n=0.0,
                            moment_noise_nm=0.0, seed=seed)


@dataclass(frozen=True)
class JointStream:
    """``sensor_msgs/JointState``-like samples (plus the external torques)."""

    time: np.ndarray  # (N,) s, robot clock
    stamp_ns: np.ndarray  # (N,) int64 header stamps
    log_time_ns: np.ndarray  # (N,) int64 receive times
    names: tuple[str, ...]
    position: np.ndarray  # (N, n) rad (encoders)
    velocity: np.ndarray  # (N, n) rad/s (as reported)
    effort: np.ndarray  # (N, n) measured joint torque tau_J, N m
    external_torque: np.ndarray  # (N, n) tau_ext = J_p^T F_ext + noise, N m (material on robot)


@dataclass(frozen=True)
class WrenchStream:
    """``geometry_msgs/WrenchStamped``-like samples: the material's wrench on the tool."""

    time: np.ndarray
    stamp_ns: np.ndarray
    log_time_ns: np.ndarray
    force: np.ndarray  # (N, 3) N, in frame_id, bias and noise included
    torque: np.ndarray  # (N, 3) N m, about the tool point, in frame_id
    frame_id: str


@dataclass(frozen=True)
class PoseStream:
    """``geometry_msgs/PoseStamped``-like samples of the tool frame in the base frame."""

    time: np.ndarray
    stamp_ns: np.ndarray
    log_time_ns: np.ndarray
    position: np.ndarray  # (N, 3) m
    quaternion: np.ndarray  # (N, 4) x, y, z, w
    frame_id: str = BASE_FRAME


@dataclass(frozen=True)
class FrankaStateStream:
    """Fields of ``franka_msgs/FrankaState`` at the joint rate.

    Franka's convention (libfranka issue #26): ``O_F_ext_hat_K`` and
    ``tau_ext_hat_filtered`` describe the wrench the *robot exerts on the
    environment*, i.e. ``-F_ext``; so ``O_F_ext_hat_K[:3] = +f n + bias + noise``
    and ``tau_ext_hat_filtered = -J_p^T F_ext + noise``. ``K_F_ext_hat_K`` is the
    same wrench in the tool (stiffness) frame K; ``O_T_EE`` is the tool pose from
    the measured angles, a column-major 4x4 matrix.
    """

    time: np.ndarray  # FrankaState.time: s since the robot started
    stamp_ns: np.ndarray  # header stamps: log time + clock offset
    log_time_ns: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    tau_J: np.ndarray
    tau_ext_hat_filtered: np.ndarray
    O_F_ext_hat_K: np.ndarray  # (N, 6)
    K_F_ext_hat_K: np.ndarray  # (N, 6)
    O_T_EE: np.ndarray  # (N, 16) column-major
    F_T_EE: np.ndarray = field(default_factory=lambda: np.eye(4).reshape(16))  # (16,) flange -> tool, column-major


@dataclass(frozen=True)
class Measurements:
    joints: JointStream
    wrench: WrenchStream
    pose: PoseStream
    franka: FrankaStateStream


def decimation(sim_rate_hz: float, rate_hz: float, what: str) -> int:
    """Integer ratio between the simulation rate and a sensor rate."""
    ratio = sim_rate_hz / rate_hz
    step = int(round(ratio))
    if step < 1 or abs(ratio - step) > 1e-9 * ratio:
        raise InputError(
            f"the {what} rate {rate_hz} Hz must divide the simulation rate {sim_rate_hz} Hz "
            f"(e.g. {sim_rate_hz:g}, {sim_rate_hz / 2:g}, {sim_rate_hz / 4:g} Hz)"
        )
    return step


class CycleSensors:
    """What the controller measures each cycle of a closed-loop run: the noise of :class:`SensorConfig`, causally.

    One noise model (the levels, the rate and the seed of a :class:`SensorConfig`), two samplers: this one
    draws, cycle by cycle and before the state is known further, what the controller reads (encoder angles
    and velocities with their noise; the normal force with ``force_noise_n``, one axis of the force sensor,
    held between the force sensor's samples); :class:`Sensors` draws every recorded stream of a finished run
    at once. They are not merged because their draws differ in order and in what is drawn (a log also has
    torques, the full wrench, a pose and a Franka state), and each one's seeded numbers are part of outputs
    (the experiment's JSON, the sample logs) that stay the same.
    """

    def __init__(self, sensing: SensorConfig, dt: float) -> None:
        self.s = sensing
        self.rng = np.random.default_rng(sensing.seed)
        self.every = max(1, int(round(1.0 / (sensing.force_rate_hz * dt))))
        self.k = 0
        self.f_held = 0.0

    def measure(self, q: np.ndarray, qd: np.ndarray, f: float) -> tuple[np.ndarray, np.ndarray, float]:
        """Measured ``(q, qd, f)`` of this cycle from the true ones (rad, rad/s, N)."""
        s, rng = self.s, self.rng
        q_m = q + rng.normal(0.0, s.encoder_noise_rad, q.shape) if s.encoder_noise_rad else q
        qd_m = qd + rng.normal(0.0, s.velocity_noise_rad_s, qd.shape) if s.velocity_noise_rad_s else qd
        if self.k % self.every == 0:
            self.f_held = f + (rng.normal(0.0, s.force_noise_n) if s.force_noise_n else 0.0)
        self.k += 1
        return q_m, qd_m, self.f_held


class Sensors:
    """Measures a ground-truth :class:`TrueTrajectory` as configured: every stream a log records, at once.

    The closed loop's controller reads the same noise model cycle by cycle through :class:`CycleSensors`
    (why they are two samplers: there).
    """

    def __init__(self, robot: RobotModel, config: SensorConfig = SensorConfig()) -> None:
        self.robot = robot
        self.config = config
        if config.wrench_frame not in (BASE_FRAME, robot.tool_frame):
            raise InputError(
                f"wrench frame {config.wrench_frame!r} is neither the base frame {BASE_FRAME!r} "
                f"nor the tool frame {robot.tool_frame!r}"
            )
        self._data = robot.model.createData()

    def _kinematics(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Tool positions (N,3), rotations (N,3,3) and translational Jacobians (N,3,n)."""
        model, data, tool = self.robot.model, self._data, self.robot.tool_id
        pos = np.empty((len(q), 3))
        rot = np.empty((len(q), 3, 3))
        jac = np.empty((len(q), 3, model.nv))
        for i, qi in enumerate(q):
            J = pin.computeFrameJacobian(model, data, qi, tool, pin.LOCAL_WORLD_ALIGNED)
            oMf = data.oMf[tool]
            pos[i], rot[i], jac[i] = oMf.translation, oMf.rotation, J[:3]
        return pos, rot, jac

    def _flange_to_tool(self) -> np.ndarray:
        """``F_T_EE``: the tool frame in the flange frame ``panda_link8`` (identity without one), column-major."""
        model = self.robot.model
        if not model.existFrame(FLANGE_FRAME):
            return np.eye(4).reshape(16)
        pin.framesForwardKinematics(model, self._data, pin.neutral(model))
        fMt = self._data.oMf[model.getFrameId(FLANGE_FRAME)].actInv(self._data.oMf[self.robot.tool_id])
        f_t_ee: np.ndarray = fMt.homogeneous.reshape(16, order="F")
        return f_t_ee

    def _times(self, time: np.ndarray, offset_s: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        log_ns = self.config.epoch_ns + np.round(time * 1e9).astype(np.int64)
        stamp_ns = log_ns + int(round(offset_s * 1e9))
        return stamp_ns, log_ns

    def measure(self, traj: TrueTrajectory, sim_rate_hz: float = 1000.0) -> Measurements:
        cfg, n = self.config, self.robot.nq
        rng = np.random.default_rng(cfg.seed)
        bias = np.asarray(cfg.force_bias_n, dtype=float)
        # -- joints --
        jsel = np.arange(0, len(traj), decimation(sim_rate_hz, cfg.joint_rate_hz, "joint"))
        tj = traj.time[jsel]
        q_meas = traj.q[jsel] + rng.normal(0.0, cfg.encoder_noise_rad, (len(jsel), n))
        qd_meas = traj.qd[jsel] + rng.normal(0.0, cfg.velocity_noise_rad_s, (len(jsel), n))
        tau_j = traj.tau[jsel] + rng.normal(0.0, cfg.joint_torque_noise_nm, (len(jsel), n))
        _, _, jac_true = self._kinematics(traj.q[jsel])
        tau_ext_true = np.einsum("kij,ki->kj", jac_true, traj.force[jsel])  # J_p^T F_ext
        tau_ext = tau_ext_true + rng.normal(0.0, cfg.external_torque_noise_nm, (len(jsel), n))
        stamp, log = self._times(tj)
        joints = JointStream(tj, stamp, log, tuple(self.robot.joint_names), q_meas, qd_meas, tau_j, tau_ext)
        # -- force sensor --
        fsel = np.arange(0, len(traj), decimation(sim_rate_hz, cfg.force_rate_hz, "force"))
        F = traj.force[fsel]
        if cfg.wrench_frame != BASE_FRAME:
            _, rot_f, _ = self._kinematics(traj.q[fsel])
            F = np.einsum("kji,kj->ki", rot_f, F)  # R^T F: base -> tool frame
        force = F + bias + rng.normal(0.0, cfg.force_noise_n, (len(fsel), 3))
        torque = rng.normal(0.0, cfg.moment_noise_nm, (len(fsel), 3))
        stamp, log = self._times(traj.time[fsel] + cfg.force_latency_s, cfg.clock_offset_s)
        wrench = WrenchStream(traj.time[fsel] + cfg.force_latency_s, stamp, log, force, torque, cfg.wrench_frame)
        # -- tool pose from the measured angles --
        psel_step = decimation(cfg.joint_rate_hz, cfg.pose_rate_hz, "pose (relative to the joint rate)")
        psel = np.arange(0, len(jsel), psel_step)
        pos_m, rot_m, _ = self._kinematics(q_meas)
        quat = np.array([pin.Quaternion(R).coeffs() for R in rot_m])  # x, y, z, w
        stamp, log = self._times(tj[psel])
        pose = PoseStream(tj[psel], stamp, log, pos_m[psel], quat[psel])
        # -- Franka state at the joint rate (robot-on-environment sign) --
        o_wrench = np.zeros((len(jsel), 6))
        o_wrench[:, :3] = -traj.force[jsel] + bias + rng.normal(0.0, cfg.force_noise_n, (len(jsel), 3))
        o_wrench[:, 3:] = rng.normal(0.0, cfg.moment_noise_nm, (len(jsel), 3))
        k_wrench = np.concatenate([np.einsum("kji,kj->ki", rot_m, o_wrench[:, :3]),
                                   np.einsum("kji,kj->ki", rot_m, o_wrench[:, 3:])], axis=1)
        tau_hat = -tau_ext_true + rng.normal(0.0, cfg.external_torque_noise_nm, (len(jsel), n))
        T = np.zeros((len(jsel), 4, 4))
        T[:, :3, :3], T[:, :3, 3], T[:, 3, 3] = rot_m, pos_m, 1.0
        o_t_ee = T.transpose(0, 2, 1).reshape(len(jsel), 16)  # column-major flattening
        stamp, log = self._times(tj, cfg.clock_offset_s)
        franka = FrankaStateStream(tj, stamp, log, q_meas, qd_meas, tau_j, tau_hat, o_wrench, k_wrench, o_t_ee,
                                   self._flange_to_tool())
        return Measurements(joints, wrench, pose, franka)
