"""The paper's Fig. 4 experiment in simulation: approach from 0.46 m, impact, regulate the force.

:func:`planned_approach` places the robot: the contact pose is the robot model's
inverse kinematics at the contact point (approach axis along ``n``, redundancy
toward the reference posture, exactly as a table's nodes are placed:
:class:`NodePosture`, read from the table's grid spec), and the start pose is
found by following the controller's own self-motion-free path (``dq/ds = -J+``,
``qd0 = 0``) back up by ``height`` metres. The controller then retraces that
path (its posture reference, :class:`~impact.sim.closed_loop.PosturePath`) and
arrives at the contact in the node's configuration, moving along ``J+``: the
state the table (or the planner) assumed. :func:`posture_gap` and
:func:`self_motion` measure how close it came.

:func:`run_impact` closes the loop at 1 kHz: noisy sensors (encoder and
velocity noise, a force sensor at its own rate, zero-order held) feed the
:class:`~impact.sim.closed_loop.ImpactController`; its torque drives the
:class:`~impact.sim.plant.Plant` (Pinocchio forward dynamics with the
Kelvin-Voigt block, torques clipped at the limits and counted); the
:class:`~impact.sim.limits_monitor.LimitsMonitor` watches every cycle.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from impact.errors import ImpactError, InputError, ModelError
from impact.robot.model import READY_POSE, RobotModel, unit
from impact.sim.closed_loop import Command, ImpactController, Phase, PosturePath
from impact.sim.contact import KelvinVoigtBlock
from impact.sim.limits_monitor import LimitReport, LimitsMonitor
from impact.sim.planned import table_plan_options as table_plan_options  # importable from here, as before
from impact.sim.plant import Plant
from impact.sim.sensors import CycleSensors, SensorConfig
from impact.sim.speed_limits import SpeedLimit
from impact.tables import Table

PAPER_START_HEIGHT = 0.46  # m above the contact (paper, Sec. VI)


@dataclass(frozen=True)
class NodePosture:
    """How a table places its nodes: IK toward ``q_ref`` with these options (``configuration.*`` of its spec)."""

    q_ref: tuple[float, ...] = tuple(float(v) for v in READY_POSE)
    tolerance: float = 1e-6  # m and rad
    posture_gain: float = 0.5  # null-space step toward q_ref per IK iteration

    @staticmethod
    def of_table(table: Table) -> "NodePosture":
        """The node placement recorded in a table's metadata (its grid spec)."""
        spec = table.metadata.get("spec", {})
        if spec.get("mode", "position") != "position":
            raise InputError(f"{table.source} is a joint-space table (mode {spec.get('mode')!r}); the closed-loop "
                             "experiment looks tables up by tool position")
        return NodePosture(tuple(float(v) for v in spec.get("q_ref", READY_POSE)),
                           float(spec.get("ik_tolerance", 1e-6)), float(spec.get("ik_posture_gain", 0.5)))

    def configuration(self, robot: RobotModel, position: np.ndarray, normal: np.ndarray) -> np.ndarray:
        """The node configuration at ``position`` (m): exactly the call the table build makes."""
        return robot.inverse_kinematics(np.asarray(position, dtype=float), unit(normal), q_ref=np.array(self.q_ref),
                                        tol=self.tolerance, posture_gain=self.posture_gain)


def posture_gap(robot: RobotModel, q: np.ndarray, normal: np.ndarray, posture: NodePosture) -> dict[str, Any]:
    """How far ``q`` is from the table's node configuration at the same tool position.

    ``joint_distance_rad`` is the Euclidean joint-space distance, ``joint_max_rad`` the largest
    single joint's; ``effective_mass_kg`` of both (the mass the planner assumed and the true one).
    """
    p = robot.tool_position(q)
    try:
        q_node = posture.configuration(robot, p, normal)
    except ImpactError as exc:
        return {"position_m": p.tolist(), "error": str(exc)}
    d = np.asarray(q, dtype=float) - q_node
    return {"position_m": p.tolist(), "joint_distance_rad": float(np.linalg.norm(d)),
            "joint_max_rad": float(np.max(np.abs(d))),
            "effective_mass_kg": float(robot.effective_mass(q, normal)),
            "node_effective_mass_kg": float(robot.effective_mass(q_node, normal))}


def self_motion(robot: RobotModel, q: np.ndarray, qd: np.ndarray, normal: np.ndarray) -> float:
    """``|N qd|`` (rad/s): the joint velocity outside the task direction, ``N = I - J+ J`` (spec)."""
    J = robot.contact_jacobian(q, normal)
    qd = np.asarray(qd, dtype=float)
    return float(np.linalg.norm(qd - J * (float(J @ qd) / float(J @ J))))


def approach_path(robot: RobotModel, contact_position: np.ndarray, normal: np.ndarray,
                  height: float = PAPER_START_HEIGHT, q_ref: np.ndarray | None = None,
                  step: float = 1e-3, posture: NodePosture | None = None) -> np.ndarray:
    """Configurations from the contact pose (row 0) up to the start ``height`` m above (last row).

    The contact pose is the robot model's IK at ``contact_position`` (approach axis
    along ``n``, redundancy toward ``q_ref``), placed exactly as a table's node when
    ``posture`` (:meth:`NodePosture.of_table`) is given. The
    path is the one the controller follows with ``qd0 = 0``:
    ``dq/dz = J+ = J^T / (J J^T)`` per metre along ``n``, integrated backwards
    (midpoint rule, ``step`` m); one row per ``step``.
    """
    n = unit(normal)
    if not height >= 0:
        raise InputError(f"start height {height} m must be zero or positive")
    if posture is None:
        posture = NodePosture() if q_ref is None else NodePosture(tuple(float(v) for v in q_ref))
    q = posture.configuration(robot, contact_position, n)
    steps = max(1, int(math.ceil(height / step)))
    h = height / steps

    def direction(qq: np.ndarray) -> np.ndarray:
        J = robot.contact_jacobian(qq, n)
        return J / float(J @ J)

    path = [q.copy()]
    for _ in range(steps):
        mid = q - 0.5 * h * direction(q)
        q = q - h * direction(mid)
        path.append(q.copy())
    return np.array(path)


def approach_start(robot: RobotModel, contact_position: np.ndarray, normal: np.ndarray,
                   height: float = PAPER_START_HEIGHT, q_ref: np.ndarray | None = None,
                   step: float = 1e-3, posture: NodePosture | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(q_start, q_contact)``: the contact pose by IK and the start ``height`` m back along the path."""
    path = approach_path(robot, contact_position, normal, height, q_ref, step, posture)
    q = path[-1]
    try:
        robot.check_configuration(q)
    except ModelError as exc:
        raise ModelError(f"the start {height} m above {np.round(contact_position, 3).tolist()} leaves the joint "
                         f"limits ({exc}); choose a lower start or another contact point") from None
    return q, path[0]


def planned_approach(robot: RobotModel, contact_position: np.ndarray, normal: np.ndarray,
                     height: float = PAPER_START_HEIGHT, posture: NodePosture | None = None, step: float = 1e-3
                     ) -> tuple[np.ndarray, np.ndarray, PosturePath]:
    """``(q_start, q_contact, path)``: :func:`approach_start` and the path as a controller posture reference."""
    path = approach_path(robot, contact_position, normal, height, step=step, posture=posture)
    try:
        robot.check_configuration(path[-1])
    except ModelError as exc:
        raise ModelError(f"the start {height} m above {np.round(contact_position, 3).tolist()} leaves the joint "
                         f"limits ({exc}); choose a lower start or another contact point") from None
    steps = len(path) - 1
    return path[-1], path[0], PosturePath(path, np.asarray(contact_position, dtype=float), unit(normal),
                                          height / steps if steps else step)


def corridor_problem(robot: RobotModel, speed_limit: SpeedLimit, path: np.ndarray, every: int = 10,
                     min_speed: float = 0.05) -> str | None:
    """Why the speed limit would stop the robot somewhere on ``path`` (None when it covers it all).

    A table answers 0 (or a status) outside its grid or next to unreachable nodes;
    the controller then holds still, so the table must cover the whole approach
    with at least ``min_speed`` m/s (slower would crawl for seconds).
    """
    zero = np.zeros(robot.nq)
    for k in range(len(path) - 1, -1, -max(1, every)):
        p = robot.tool_position(path[k])
        answer = speed_limit(path[k], zero, p)
        if not answer.ok or answer.value < min_speed:
            why = answer.status if not answer.ok else f"a safe speed of {answer.value:.3f} m/s"
            return (f"the speed limit gives {why} at tool position {np.round(p, 3).tolist()} m on the approach "
                    f"path; the robot would stop there. Build the table over the whole approach corridor "
                    f"(the path drifts in x/y as it descends) or start lower (--height)")
    return None


@dataclass
class ImpactRun:
    """A recorded run: one row per control cycle (state at the start of the cycle)."""

    dt: float
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray  # physical joint acceleration (plant), rad/s^2
    qdd_cmd: np.ndarray  # commanded joint acceleration qdd*, rad/s^2
    tau_request: np.ndarray
    tau_sent: np.ndarray
    tau_applied: np.ndarray
    saturated: np.ndarray  # (N, n) bool
    f_true: np.ndarray  # N
    f_meas: np.ndarray  # N
    z: np.ndarray  # true penetration, m
    zd: np.ndarray  # true tool speed along n, m/s
    position: np.ndarray  # (N, 3) m
    force: np.ndarray  # (N, 3) force of the material on the tool, N
    v_limit: np.ndarray  # looked-up safe speed, m/s (nan in contact)
    v_ref: np.ndarray
    f_ref: np.ndarray
    phase: np.ndarray  # int (Phase)
    effective_mass: np.ndarray  # kg
    rate_limited: np.ndarray  # (N,) bool
    limits: LimitReport
    max_penetration: float  # z_max of the planned material, m
    surface: np.ndarray  # point of the undeformed surface, m
    normal: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)

    # -- the experiment's numbers --------------------------------------------
    @property
    def touch_index(self) -> int | None:
        """First cycle whose start state is inside the material (``z > 0``), or None."""
        return _first(self.z > 0.0)

    @property
    def detection_index(self) -> int | None:
        """First cycle in the contact phase (the measured force exceeded the threshold), or None."""
        return _first(self.phase == Phase.CONTACT)

    @property
    def contact_time(self) -> float | None:
        """Time of contact detection, s from the start."""
        return _value_at(self.t, self.detection_index)

    @property
    def touch_time(self) -> float | None:
        """Time the tool first entered the material (ground truth), s."""
        return _value_at(self.t, self.touch_index)

    @property
    def pre_impact_velocity(self) -> float | None:
        """Tool speed along ``n`` when it reached the surface (no contact force had acted yet), m/s."""
        return _value_at(self.zd, self.touch_index)

    @property
    def v_limit_at_contact(self) -> float | None:
        """The last safe speed looked up before the contact was detected, m/s."""
        i = self.detection_index
        if i is None:
            return None
        valid = np.flatnonzero(np.isfinite(self.v_limit[:i]))
        return float(self.v_limit[valid[-1]]) if valid.size else None

    def steady_force_time(self, band: float = 0.05, floor: float = 1.0) -> float | None:
        """First time after which the force stays within ``band`` of its final reference (or ``floor`` N)."""
        i = self.detection_index
        if i is None:
            return None
        target = float(self.f_ref[-1])
        tol = max(band * target, floor)
        outside = np.flatnonzero(np.abs(self.f_true[i:] - target) > tol)
        if outside.size == 0:
            return float(self.t[i])
        last = i + int(outside[-1])
        if last >= len(self.t) - 1:
            return None  # not settled by the end of the run
        return float(self.t[last + 1])

    def summary(self) -> dict[str, Any]:
        i = self.detection_index
        return {
            "contact_time_s": self.contact_time,
            "touch_time_s": self.touch_time,
            "pre_impact_velocity_m_s": self.pre_impact_velocity,
            "v_limit_at_contact_m_s": self.v_limit_at_contact,
            "steady_force_time_s": self.steady_force_time(),
            "final_force_n": float(np.mean(self.f_true[-50:])) if len(self.t) else None,
            "force_reference_n": float(self.f_ref[-1]) if i is not None else None,
            "max_penetration_m": float(np.max(self.z, initial=0.0)),
            "allowed_penetration_m": self.max_penetration,
            "effective_mass_range_kg": [float(np.min(self.effective_mass)), float(np.max(self.effective_mass))],
            "rate_limited_cycles": int(np.sum(self.rate_limited)),
            "duration_s": float(self.t[-1] + self.dt) if len(self.t) else 0.0,
            "limits": self.limits.to_dict(),
            "violated": self.limits.violated,
            **self.meta,
        }


def _first(mask: np.ndarray) -> int | None:
    """The first index where ``mask`` holds, or None."""
    idx = np.flatnonzero(mask)
    return int(idx[0]) if idx.size else None


def _value_at(values: np.ndarray, i: int | None) -> float | None:
    """``values[i]`` as a float, None for no index."""
    return None if i is None else float(values[i])


def run_impact(robot: RobotModel, q_start: np.ndarray, block: KelvinVoigtBlock, controller: ImpactController,
               max_penetration: float, duration: float = 3.0, settle_after_contact: float | None = 1.2,
               sensing: SensorConfig = SensorConfig(), dt: float = 1e-3,
               strict_acceleration: bool = False) -> ImpactRun:
    """Simulate one impact experiment; stop ``settle_after_contact`` s after detection (or at ``duration``)."""
    if not duration > 0:
        raise InputError(f"duration {duration} s must be positive")
    plant = Plant(robot, block, q_start, dt=dt)
    controller.reset(plant.q)
    sensors = CycleSensors(sensing, dt)
    monitor = LimitsMonitor(robot.limits, dt, max_penetration, strict_acceleration=strict_acceleration)
    steps = int(round(duration / dt))
    n = robot.nq
    rec = {k: np.empty((steps, n)) for k in ("q", "qd", "qdd", "qdd_cmd", "tau_request", "tau_sent", "tau_applied")}
    sat = np.zeros((steps, n), dtype=bool)
    scal = {k: np.empty(steps) for k in ("t", "f_true", "f_meas", "z", "zd", "v_limit", "v_ref", "f_ref",
                                         "effective_mass")}
    phase = np.zeros(steps, dtype=np.int8)
    rate = np.zeros(steps, dtype=bool)
    pos, force = np.empty((steps, 3)), np.empty((steps, 3))
    stop_at = steps
    k = 0
    for k in range(steps):
        contact = plant.contact()
        q_m, qd_m, f_m = sensors.measure(plant.q, plant.qd, contact.f)
        cmd: Command = controller.command(q_m, qd_m, f_m)
        res = plant.step(cmd.tau_sent)
        monitor.update(res.q, res.qd, cmd.qdd_cmd, cmd.tau_sent, res.contact.z, qdd_physical=res.qdd)
        for key, value in (("q", res.q), ("qd", res.qd), ("qdd", res.qdd), ("qdd_cmd", cmd.qdd_cmd),
                           ("tau_request", cmd.tau_request),
                           ("tau_sent", cmd.tau_sent), ("tau_applied", res.tau_applied)):
            rec[key][k] = value
        sat[k] = res.saturated
        scal["t"][k], scal["f_true"][k], scal["f_meas"][k] = res.t, res.contact.f, f_m
        scal["z"][k], scal["zd"][k] = res.contact.z, res.contact.zd
        scal["v_limit"][k], scal["v_ref"][k], scal["f_ref"][k] = cmd.v_limit, cmd.v_ref, cmd.f_ref
        scal["effective_mass"][k] = cmd.effective_mass
        phase[k], rate[k] = int(cmd.phase), cmd.rate_limited
        pos[k], force[k] = res.tool.position, res.contact.force
        if cmd.phase == Phase.CONTACT and stop_at == steps and settle_after_contact is not None:
            stop_at = k + int(round(settle_after_contact / dt))
        if k + 1 >= stop_at:
            break
    m = k + 1
    return ImpactRun(
        dt=dt, t=scal["t"][:m], q=rec["q"][:m], qd=rec["qd"][:m], qdd=rec["qdd"][:m], qdd_cmd=rec["qdd_cmd"][:m],
        tau_request=rec["tau_request"][:m], tau_sent=rec["tau_sent"][:m], tau_applied=rec["tau_applied"][:m],
        saturated=sat[:m], f_true=scal["f_true"][:m], f_meas=scal["f_meas"][:m], z=scal["z"][:m],
        zd=scal["zd"][:m], position=pos[:m], force=force[:m], v_limit=scal["v_limit"][:m],
        v_ref=scal["v_ref"][:m], f_ref=scal["f_ref"][:m], phase=phase[:m],
        effective_mass=scal["effective_mass"][:m], rate_limited=rate[:m], limits=monitor.report(),
        max_penetration=max_penetration, surface=block.surface.copy(), normal=block.normal.copy(),
        meta={"true_stiffness": block.stiffness, "true_damping": block.damping, "material": controller.planned.name},
    )
