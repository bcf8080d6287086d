"""The two procedures on the robot, as tasks for :func:`impact.franka.loop.run`.

Learning (paper Sec. VI): move above the object, touch it slowly, a slow sinusoidal penetration, then
impacts at the given speeds (0.15-0.35 m/s), each from a run-up above the surface, held briefly and
retracted. Impact (paper Fig. 4): approach along n at the table's safe speed looked up every cycle
(posture-checked), detect the contact at the force threshold, regulate the force to f_des, retreat.
All times are the robot's (s from the run's first state).
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from impact.franka.control import ToolState
from impact.franka.loop import Reference

Lookup = Callable[[np.ndarray, np.ndarray], tuple[float, bool, str]]  # (position, q) -> (speed m/s, ok, status)
PostureAt = Callable[[np.ndarray, np.ndarray], np.ndarray]  # (position, q) -> the table's posture there, rad


def min_jerk(p0: np.ndarray, p1: np.ndarray, T: float, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity and acceleration of the minimum-jerk move p0 -> p1 over T s at time t."""
    s = min(max(t / T, 0.0), 1.0)
    d = p1 - p0
    pos = 10 * s**3 - 15 * s**4 + 6 * s**5
    vel = (30 * s**2 - 60 * s**3 + 30 * s**4) / T if 0 < s < 1 else 0.0
    acc = (60 * s - 180 * s**2 + 120 * s**3) / T**2 if 0 < s < 1 else 0.0
    return p0 + d * pos, d * vel, d * acc


def move_time(distance: float, speed: float) -> float:
    """Duration of a minimum-jerk move whose peak speed is ``speed`` (peak = 1.875 * mean)."""
    return max(0.5, 1.875 * distance / speed)


@dataclass(frozen=True)
class LearnConfig:
    surface: tuple[float, float, float]  # m, a point of the undeformed surface below the tool
    normal: tuple[float, float, float] = (0.0, 0.0, -1.0)  # into the material
    above: float = 0.05  # m above the surface where the procedure starts and each impact runs up
    travel_speed: float = 0.1  # m/s, peak speed of the free moves
    touch_speed: float = 0.02  # m/s, slow approach to find the surface
    threshold: float = 2.0  # N along n: contact
    sinusoid_depth: float = 0.012  # m, reference depth of the slow penetration
    sinusoid_period: float = 2.0  # s
    sinusoid_cycles: int = 2
    impact_speeds: tuple[float, ...] = (0.15, 0.25, 0.35)  # m/s
    impact_acceleration: float = 2.0  # m/s^2 of the run-up
    hold_depth: float = 0.01  # m, reference depth after an impact's contact
    hold_s: float = 0.3
    speed_scale: float = 1.0


class LearnTask:
    """State machine of the learning procedure."""

    def __init__(self, cfg: LearnConfig, start: ToolState) -> None:
        self.cfg = cfg
        self.n = np.asarray(cfg.normal, float) / np.linalg.norm(cfg.normal)
        self.surface = np.asarray(cfg.surface, float)
        self.R_d = start.rotation.copy()
        self.above_point = self.surface - self.n * cfg.above
        self.speeds = [v * cfg.speed_scale for v in cfg.impact_speeds]
        self.phase = "move"
        self.t_phase = 0.0
        self.p_from = start.position.copy()
        self.T = move_time(float(np.linalg.norm(self.above_point - self.p_from)), cfg.travel_speed)
        self.x_d = start.position.copy()
        self.contact_point = self.surface.copy()
        self.impact = 0
        self.v = 0.0
        self.contacts: list[dict[str, float]] = []
        self._t_last = 0.0

    def _goto(self, phase: str, t: float, p_to: np.ndarray, speed: float | None = None) -> None:
        self.phase, self.t_phase, self.p_from = phase, t, self.x_d.copy()
        self.p_to = p_to
        self.T = move_time(float(np.linalg.norm(p_to - self.p_from)), speed or self.cfg.travel_speed)

    def reference(self, t: float, tool: ToolState, force: np.ndarray, q: np.ndarray) -> Reference | None:
        cfg, n, zero = self.cfg, self.n, np.zeros(3)
        dt = max(t - self._t_last, 0.0)
        self._t_last = t
        fn = float(n @ force)
        tau = t - self.t_phase
        if self.phase == "move":  # start -> above the object
            x, v, a = min_jerk(self.p_from, self.above_point, self.T, tau)
            self.x_d = x
            if tau >= self.T + 0.2:
                self.phase, self.t_phase = "touch", t
            return Reference(x, v, a)
        if self.phase == "touch":  # slowly down until the force threshold
            self.x_d = self.x_d + n * cfg.touch_speed * dt
            if fn > cfg.threshold:
                self.contact_point = tool.position.copy()
                self.phase, self.t_phase = "sinusoid", t
                self.x_d = tool.position.copy()
            return Reference(self.x_d.copy(), n * cfg.touch_speed, zero)
        if self.phase == "sinusoid":  # slow penetration, (1 - cos) profile
            w = 2 * math.pi / cfg.sinusoid_period
            depth = cfg.sinusoid_depth * 0.5 * (1 - math.cos(w * tau))
            vel = cfg.sinusoid_depth * 0.5 * w * math.sin(w * tau)
            acc = cfg.sinusoid_depth * 0.5 * w * w * math.cos(w * tau)
            self.x_d = self.contact_point + n * depth
            if tau >= cfg.sinusoid_cycles * cfg.sinusoid_period:
                self._goto("rise", t, self.above_point)
            return Reference(self.x_d.copy(), n * vel, n * acc)
        if self.phase == "rise":
            x, v, a = min_jerk(self.p_from, self.p_to, self.T, tau)
            self.x_d = x
            if tau >= self.T + 0.2:
                if self.impact >= len(self.speeds):
                    return None
                self.phase, self.t_phase, self.v = "runup", t, 0.0
            return Reference(x, v, a)
        if self.phase == "runup":  # accelerate along n to the impact speed, keep it until contact
            target = self.speeds[self.impact]
            a_n = cfg.impact_acceleration if self.v < target else 0.0
            self.v = min(target, self.v + cfg.impact_acceleration * dt)
            self.x_d = self.x_d + n * self.v * dt
            if fn > cfg.threshold:
                self.contacts.append({"commanded": target, "measured": float(n @ tool.velocity), "time": t})
                self.phase, self.t_phase = "hold", t
                self.x_d = tool.position + n * cfg.hold_depth
                return Reference(self.x_d.copy(), zero, zero)
            return Reference(self.x_d.copy(), n * self.v, n * a_n)
        if self.phase == "hold":
            if tau >= cfg.hold_s:
                self.impact += 1
                self._goto("rise", t, self.above_point)
            return Reference(self.x_d.copy(), zero, zero)
        raise AssertionError(self.phase)


@dataclass(frozen=True)
class ImpactConfig:
    normal: tuple[float, float, float]
    contact: tuple[float, float, float]  # m, where the tool is to touch (the table's query point at contact)
    force: float  # f_des, N
    threshold: float = 2.0  # N
    speed_scale: float = 1.0  # <= 1
    speed_factor: float = 0.95  # the approach aims at this share of the looked-up speed (braking is torque-rate
    # limited and kept below the acceleration limits, where the table's optimum assumes them reached at once)
    acceleration: float = 1.5  # m/s^2, largest acceleration of the approach reference
    jerk: float = 30.0  # m/s^3
    admittance: float = 0.01  # m/s per N of force error
    hold_s: float = 0.5
    brake_ramp_speed: float = 0.05  # m/s along n below which the braking acceleration ramps to zero
    retreat: float = 0.05  # m
    retreat_s: float = 0.8


class ImpactTask:
    """Approach at the looked-up speed, touch, regulate the force, retreat."""

    def __init__(self, cfg: ImpactConfig, start: ToolState, lookup: Lookup, posture: PostureAt | None = None,
                 braking: tuple[float, np.ndarray] | None = None) -> None:
        """``lookup(position, q) -> (speed m/s, ok, status)`` is the table's posture-checked lookup;
        ``posture(position, q) -> q_target`` the table's posture there (held in the null space)."""
        self.cfg = cfg
        self.posture = posture
        # braking = (a m/s^2, qdd rad/s^2): the deceleration along n at the contact and its joint accelerations
        self.braking = braking
        self.q_null: np.ndarray | None = None
        self.n = np.asarray(cfg.normal, float) / np.linalg.norm(cfg.normal)
        self.R_d = start.rotation.copy()
        self.lookup = lookup
        self.phase = "approach"
        self.x_d = start.position.copy()
        self.v = 0.0
        self.a = 0.0
        self._t_last = 0.0
        self.t_phase = 0.0
        self.contact_time: float | None = None
        self.pre_impact_speed: float | None = None
        self.table_speed_at_contact: float | None = None
        self.contact_position: np.ndarray | None = None
        self.stop_reason: str | None = None
        self.looked_up: list[float] = []

    def reference(self, t: float, tool: ToolState, force: np.ndarray, q: np.ndarray) -> Reference | None:
        cfg, n, zero = self.cfg, self.n, np.zeros(3)
        dt = max(t - self._t_last, 0.0)
        self._t_last = t
        fn = float(n @ force)
        if self.phase == "approach":
            if fn > cfg.threshold:
                self.contact_time = t
                self.pre_impact_speed = float(n @ tool.velocity)
                self.contact_position = tool.position.copy()
                self.table_speed_at_contact = self.looked_up[-1] / cfg.speed_scale if self.looked_up else 0.0
                self.x_d = tool.position.copy()
                self.v = float(n @ tool.velocity)
                if self.braking is not None and self.braking[0] > 0:  # decelerate at the robot's own limit;
                    self.phase, self.t_phase = "brake", t  # the material's force adds to it
                    return Reference(self.x_d.copy(), zero, zero, qdd=self.braking[1])
                self.phase, self.t_phase = "force", t
                return self.reference_force(dt, fn, tool)
            speed, ok, status = self.lookup(tool.position, q)
            if not ok:
                self.stop_reason = f"the table gives no safe speed at {np.round(tool.position, 4).tolist()} m ({status})"
                return None
            self.looked_up.append(speed)
            v_n, allowed = float(n @ tool.velocity), speed * cfg.speed_scale
            if v_n > allowed:  # the arm is faster than the table allows here: brake now, end once stopped
                self.stop_reason = (f"approach at {v_n:.3f} m/s along n, above the table's {allowed:.3f} m/s at "
                                    f"{np.round(tool.position, 4).tolist()} m: the speed was not kept; braked")
                self.phase, self.t_phase = "abort", t
                return self._braking(tool) if self.braking is not None and self.braking[0] > 0 else None
            if self.posture is not None:
                self.q_null = self.posture(tool.position, q)
            target = speed * cfg.speed_scale * cfg.speed_factor
            # jerk- and acceleration-limited tracking of the looked-up speed
            a_want = np.clip((target - self.v) / max(dt, 1e-3), -cfg.acceleration, cfg.acceleration)
            self.a = float(np.clip(a_want, self.a - cfg.jerk * dt, self.a + cfg.jerk * dt))
            if self.v + self.a * dt > target:
                self.a = (target - self.v) / max(dt, 1e-3)
            self.v = max(0.0, self.v + self.a * dt)
            self.x_d = self.x_d + n * self.v * dt
            return Reference(self.x_d.copy(), n * self.v, n * self.a, q_null=self.q_null)
        if self.phase == "brake":
            if float(n @ tool.velocity) <= 0.0:  # stopped in the material: regulate the force
                self.phase, self.t_phase = "force", t
                self.x_d = tool.position.copy()
                self.R_d = tool.rotation.copy()  # the orientation was free while braking: hold where it is
                return self.reference_force(dt, fn, tool)
            return self._braking(tool)
        if self.phase == "abort":  # too fast on the approach: brake, and end the run once stopped along n
            return None if float(n @ tool.velocity) <= 0.0 else self._braking(tool)
        if self.phase == "force":
            if t - self.t_phase >= cfg.hold_s:
                self.phase, self.t_phase = "retreat", t
                self.p_from = tool.position.copy()
                self.x_d = self.p_from.copy()
            return self.reference_force(dt, fn, tool)
        if self.phase == "retreat":
            x, v, a = min_jerk(self.p_from, self.p_from - n * cfg.retreat, cfg.retreat_s, t - self.t_phase)
            self.x_d = x
            if t - self.t_phase >= cfg.retreat_s + 0.2:
                return None
            return Reference(x, v, a, q_null=self.q_null)
        raise AssertionError(self.phase)

    def _braking(self, tool: ToolState) -> Reference:
        """Full braking with the planned joint accelerations until the speed along n is low, then
        proportionally less: the command reaches the plain bias torque at rest, within the torque rate (no
        kick when the force regulation takes over)."""
        assert self.braking is not None  # the brake phases start only with a braking plan
        self.x_d = tool.position.copy()
        ramp = min(1.0, float(self.n @ tool.velocity) / self.cfg.brake_ramp_speed)
        zero = np.zeros(3)
        return Reference(self.x_d.copy(), zero, zero, qdd=self.braking[1] * ramp)

    def reference_force(self, dt: float, fn: float, tool: ToolState) -> Reference:
        """Admittance along n: the reference moves at a speed proportional to the force error, and the
        feedforward asks for f_des."""
        cfg, n = self.cfg, self.n
        v_cmd = float(np.clip(cfg.admittance * (cfg.force - fn), -0.05, 0.05))
        self.x_d = self.x_d + n * v_cmd * dt
        return Reference(self.x_d.copy(), n * v_cmd, np.zeros(3), n * cfg.force, q_null=self.q_null)


class MoveTask:
    """A joint-space minimum-jerk move to ``q_goal`` (peak joint speed ``speed`` rad/s), then a short settle."""

    def __init__(self, start: ToolState, q_start: np.ndarray, q_goal: np.ndarray, speed: float = 0.4,
                 settle_s: float = 0.5) -> None:
        self.R_d = start.rotation.copy()
        self.q0 = np.asarray(q_start, float)
        self.q1 = np.asarray(q_goal, float)
        self.T = move_time(float(np.abs(self.q1 - self.q0).max()), speed)
        self.settle_s = settle_s

    def reference(self, t: float, tool: ToolState, force: np.ndarray, q: np.ndarray) -> Reference | None:
        if t > self.T + self.settle_s:
            return None
        q_d, dq_d, _ = min_jerk(self.q0, self.q1, self.T, t)
        zero = np.zeros(3)
        return Reference(tool.position.copy(), zero, zero, q_joint=(q_d, dq_d))
