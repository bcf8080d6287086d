"""Which of the three methods a log allows, and one kinematics strategy per method.

- ``pose``: a tool pose and a wrench topic; no robot model (any robot);
- ``joints``: joint states through the robot model (``p = FK(q)``, ``pdot = J_p qd``),
  force from a wrench topic or FrankaState's ``O_F_ext_hat_K``;
- ``torques``: joint states and external joint torques only, ``F = pinv(J_p^T) tau_ext``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from impact.errors import LogError
from impact.identify.frames import Reading
from impact.identify.kinds import FrameKind, Method
from impact.identify.blocked import largest_finite_abs
from impact.identify.kinematics import tool_motion
from impact.identify.streams import JointStream, LogData, PoseStream, Stream
from impact.identify.timebase import gap_breaks
from impact.robot import RobotModel


def map_joints(joints: JointStream, joint_map: dict[str, str], model_names: tuple[str, ...]) -> JointStream:
    """The joint stream with names renamed by ``joint_map`` and columns in the model's order."""
    names = [joint_map.get(n, n) for n in joints.names]
    unknown_map = [k for k in joint_map if k not in joints.names]
    if unknown_map:
        raise LogError(f"--joint-map renames {', '.join(unknown_map)}, which {joints.topic} does not hold; "
                       f"its joints: {', '.join(joints.names)}")
    twice = sorted({n for n in model_names if names.count(n) > 1})
    if twice:
        raise LogError(f"{joints.topic}: more than one joint is named {', '.join(twice)} (after --joint-map): "
                       f"its joints {', '.join(joints.names)} read as {', '.join(names)}; map each model joint once")
    missing = [n for n in model_names if n not in names]
    if missing:
        raise LogError(
            f"joint names do not match the robot model: {joints.topic} has {', '.join(names)}, "
            f"the model needs {', '.join(model_names)} (missing: {', '.join(missing)}). "
            "Rename them with --joint-map old=new,... or load the robot that recorded the log with --urdf"
        )
    cols = np.array([names.index(n) for n in model_names])
    identity = len(names) == len(model_names) and bool(np.all(cols == np.arange(len(cols))))

    def pick(a: np.ndarray | None) -> np.ndarray | None:
        if a is None or identity:
            return a  # no copy when the log already has the model's joints in its order
        return a[:, cols]

    return JointStream(joints.topic, joints.msgtype, joints.stamp_ns, joints.log_ns, joints.frame_id,
                       joints.has_header, names=tuple(model_names), position=pick(joints.position),  # type: ignore[arg-type]  # position is never None in a JointStream
                       velocity=pick(joints.velocity), effort=pick(joints.effort),
                       external_torque=pick(joints.external_torque))


def check_units(stream: Stream) -> None:
    """Positions that look like millimetres (or degrees) are an error."""
    largest = largest_finite_abs  # by blocks of rows: no temporary as large as the stream

    if isinstance(stream, PoseStream):
        top = largest(stream.position)
        if top > 5.0:
            raise LogError(
                f"{stream.topic}: tool positions reach {top:.4g} m; they look like millimetres. "
                "Positions must be in metres"
            )
    if isinstance(stream, JointStream):
        top = largest(stream.position)
        if top > 2 * np.pi + 0.1:
            raise LogError(
                f"{stream.topic}: joint positions reach {top:.4g}; they look like millimetres "
                "or degrees. Joint positions must be in radians"
            )


def _given_method(log: LogData, method: Method) -> tuple[Method, list[str]]:
    joints, wrench, pose = log.joints, log.wrench, log.pose
    need = {Method.POSE: (pose, wrench), Method.JOINTS: (joints, wrench), Method.TORQUES: (joints,)}[method]
    if any(x is None for x in need) or (method is Method.TORQUES and joints.external_torque is None):  # type: ignore[union-attr]  # joints checked in need
        raise LogError(f"--method {method}: the log lacks the streams it needs; topics there: "
                       f"{log.describe_available()}")
    return method, [f"method {method} (given)"]


def choose_method(log: LogData, method: Method | None, joint_map: dict[str, str],
                  model_names: tuple[str, ...] | None) -> tuple[Method, list[str]]:
    """The method (``method``, or chosen from the log's streams when None), and why."""
    notes: list[str] = []
    joints, wrench, pose = log.joints, log.wrench, log.pose
    if joints is None and pose is None:
        raise LogError(
            "no robot topics with kinematics: identify needs joint states (sensor_msgs/JointState or FrankaState) "
            f"or a tool pose (PoseStamped/TransformStamped); topics there: {log.describe_available()}"
        )
    if method is not None:
        return _given_method(log, method)
    names_ok = False
    if joints is not None and model_names is not None:
        mapped = [joint_map.get(n, n) for n in joints.names]
        names_ok = all(n in mapped for n in model_names)
        if joint_map and not names_ok:
            map_joints(joints, joint_map, model_names)  # a map given for these joints that fails: its error
    if joints is not None and names_ok and wrench is not None:
        return Method.JOINTS, ["method joints: tool motion from the joint states and the robot model (J qd), "
                               f"force from {wrench.topic}"]
    if pose is not None and wrench is not None:
        if joints is not None and not names_ok:
            notes.append(f"the joints of {joints.topic} do not match the robot model; using the tool pose instead")
        return Method.POSE, [*notes, f"method pose: tool motion from {pose.topic}, force from {wrench.topic} "
                                     "(no robot model)"]
    if joints is not None and names_ok and joints.external_torque is not None:
        return Method.TORQUES, ["method torques: force from the external joint torques, F = pinv(J_p^T) tau_ext"]
    if joints is not None and not names_ok:
        map_joints(joints, joint_map, model_names or ())  # raises the precise name error
    raise LogError(
        "no force signal: identify needs a geometry_msgs/WrenchStamped topic, a FrankaState, or external joint "
        f"torques; topics there: {log.describe_available()}"
    )


def window_pieces(windows: list[tuple[int, int]], t_rows: np.ndarray) -> np.ndarray:
    """Split points of the window samples: window ends and time gaps (no derivative across either)."""
    lengths = [b - a for a, b in windows]
    splits = set(np.cumsum(lengths)[:-1].tolist())
    window_ends = set(splits)
    splits |= set(gap_breaks(t_rows).tolist())
    out: list[int] = []
    for s in sorted(x for x in splits if 0 < x < len(t_rows)):
        # a gap that would leave fewer than 3 samples on a side does not split (window ends always do)
        if s in window_ends or (s - (out[-1] if out else 0) >= 3 and len(t_rows) - s >= 3):
            out.append(s)
    return np.array(out, dtype=int)


def _savgol_velocity(p: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Velocity of positions sampled at times ``t`` (Savitzky-Golay when uniform)."""
    if len(t) < 2:
        return np.zeros_like(p)
    if len(t) < 5:
        return np.asarray(np.gradient(p, t, axis=0))
    dt = np.diff(t)
    if np.ptp(dt) < 0.05 * np.median(dt):
        from scipy.signal import savgol_filter  # lazy: scipy.signal takes ~1 s to import; only the pose method needs it

        return np.asarray(savgol_filter(p, 5, 2, deriv=1, delta=float(np.median(dt)), axis=0))
    return np.asarray(np.gradient(p, t, axis=0))


def differentiate(pos: np.ndarray, t: np.ndarray, splits: np.ndarray) -> np.ndarray:
    """Velocity of positions, piece by piece (never across a window end or a gap)."""
    return np.concatenate([_savgol_velocity(p, tt) for p, tt in zip(np.split(pos, splits), np.split(t, splits))])


@dataclass(frozen=True)
class ToolMotion:
    """The tool at some samples: position (m) and velocity (m/s) in the base frame, and the rotation
    from the wrench's frame to the base frame (None: the wrench is in the base frame)."""

    position: np.ndarray
    velocity: np.ndarray
    rotation: np.ndarray | None


class Kinematics(Protocol):
    def motion(self, rows: np.ndarray, t_rows: np.ndarray, windows: list[tuple[int, int]], notes: list[str],
               frame: Reading | None = None) -> ToolMotion:
        """The tool's motion at ``rows`` of the stream (``t_rows``: their times, s; ``windows``: the pieces
        ``rows`` is made of; ``frame``: how the wrench is read, None for the base frame)."""
        ...


@dataclass(frozen=True)
class JointKinematics:
    """Methods joints and torques: forward kinematics of the joint states through the robot model."""

    robot: RobotModel
    joints: JointStream

    def motion(self, rows: np.ndarray, t_rows: np.ndarray, windows: list[tuple[int, int]], notes: list[str],
               frame: Reading | None = None) -> ToolMotion:
        rot_frame = None
        if frame is not None and frame.kind is FrameKind.MODEL_FRAME:
            rot_frame = self.robot.model.getFrameId(frame.frame_name)
        pos, vel, rot = tool_motion(self.robot, self.joints.position, self.joints.velocity, rot_frame, rows=rows)
        if vel is None:
            notes.append(f"{self.joints.topic} has no velocities: tool velocity from differentiated positions")
            vel = differentiate(pos, t_rows, window_pieces(windows, t_rows))
        return ToolMotion(pos, vel, rot)

    def positions(self, rows: np.ndarray) -> np.ndarray:
        """The tool's positions (len(rows), 3) m at ``rows`` (base frame), without velocities."""
        return tool_motion(self.robot, self.joints.position, None, rows=rows)[0]

    def along(self, rows: np.ndarray, n: np.ndarray, block: int = 1 << 14) -> tuple[np.ndarray, np.ndarray]:
        """``(position @ n, velocity @ n)`` at ``rows`` (logged velocities), one block of rows at a time: the
        same values as :meth:`motion`'s arrays projected, without them (each sample's motion its own)."""
        zn, vn = np.empty(len(rows)), np.empty(len(rows))
        for i in range(0, len(rows), block):
            pos, vel, _ = tool_motion(self.robot, self.joints.position, self.joints.velocity, rows=rows[i:i + block])
            assert vel is not None  # the caller checks the stream has velocities
            zn[i:i + block] = pos @ n
            vn[i:i + block] = vel @ n
        return zn, vn


@dataclass(frozen=True)
class PoseKinematics:
    """Method pose: the logged tool pose, velocity differentiated from its positions."""

    pose: PoseStream

    def motion(self, rows: np.ndarray, t_rows: np.ndarray, windows: list[tuple[int, int]], notes: list[str],
               frame: Reading | None = None) -> ToolMotion:
        pos = self.pose.position[rows]
        vel = differentiate(pos, t_rows, window_pieces(windows, t_rows))
        notes.append(f"tool velocity differentiated from the positions of {self.pose.topic}")
        rot = None
        if frame is not None and frame.kind is FrameKind.POSE:
            from scipy.spatial.transform import Rotation  # lazy: ~0.1-0.25 s to import; only pose frames need it

            rot = Rotation.from_quat(self.pose.orientation[rows]).as_matrix()  # type: ignore[index]  # checked by frame_choice
        return ToolMotion(pos, vel, rot)


def kinematics_for(method: Method, robot: RobotModel | None, stream: Stream) -> Kinematics:
    """The kinematics strategy of ``method`` over ``stream``."""
    if method.uses_joints:
        assert isinstance(stream, JointStream) and robot is not None
        return JointKinematics(robot, stream)
    assert isinstance(stream, PoseStream)
    return PoseKinematics(stream)
