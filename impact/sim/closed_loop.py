"""The 1 kHz impact controller: approach at the safe speed, detect the contact, regulate the force.

One control cycle (:meth:`ImpactController.command`), from measured ``q``,
``qd`` and contact force ``f``:

1. Model terms along the normal ``n``: ``J = n^T J_p``, ``M``, ``h``,
   ``Jdot qd`` and the effective mass ``m = (J M^-1 J^T)^-1``; the
   pseudo-inverse ``J+ = J^T / (J J^T)`` and the null-space velocity
   ``N qd = qd - J+ J qd``.
2. Approach (before contact): the largest safe pre-impact velocity
   ``v_limit`` is looked up *every cycle* (a :class:`~impact.sim.speed_limits.SpeedLimit`: the runtime
   table reader's posture-checked lookup with the measured ``q``, falling back
   to the planner at that posture where the table refuses it; the planner; or
   a fixed cap). A jerk- and acceleration-limited
   reference ``(v_ref, a_ref)`` climbs to ``min(v_limit, speed_cap)`` and drops
   at once when the limit falls below it. Primary task along ``n``:
   ``zdd* = a_ref + K_v (v_ref - zd)``.
3. Contact (after ``f`` first exceeds the threshold, 2 N): an admittance law
   ``M_a zdd* = f_ref - f - D_a zd`` drives the force to ``f_ref``, with
   ``M_a = m`` and ``D_a`` chosen for critical damping on the planned
   stiffness; ``f_ref = min(f_des, k z_soft)`` and it yields (a stiff virtual
   spring) once the estimated penetration passes ``z_soft`` (a fraction of the
   allowed ``z_max``), so that a softer material than planned does not push the
   tool beyond ``z_max`` while it looks for its force.
4. Secondary task: the self-motion reference ``qd0 = qdd0 = 0`` (paper,
   eqs. 7-8), held exactly: ``d/dt (N qd) = -K_0 N qd``, i.e.
   ``N qdd = -Ndot qd - K_0 N qd``, and since ``N J+ = 0`` this is
   ``N qdd = N Jdot^T zd / (J J^T) - K_0 N qd``. Joint acceleration
   ``qdd* = J+ (zdd* - Jdot qd) + N Jdot^T zd / (J J^T) - K_0 N qd``. The
   ``Ndot qd`` feed-forward (which the spec's ``Ndot qd ~ 0`` drops) keeps the
   arm on the self-motion-free path ``dq/dz = J+`` that the start pose was
   integrated along, so it arrives in the table node's configuration.
   With a planned :class:`PosturePath` the self-motion is also pulled onto
   it, ``+ N K_p (q_path(z) - q)``: noise and model error otherwise let the
   posture wander along the self-motion (2-5 cm of drift over 0.46 m).
5. Limits inside the controller (like a QP controller's constraints): ``zdd*``
   is clipped to the interval where every joint's ``qdd*`` and
   ``tau = M qdd* + h + J^T f`` stay inside a margin of their limits.
6. Torque: ``tau = M qdd* + h + J^T f`` (task-space inverse dynamics with the
   measured force), then the libfranka-style rate limiter (at most
   ``tau_rate_max dt`` change per cycle); the plant clips what still exceeds
   ``tau_max`` and counts it.

All units SI. ``n`` points into the material; ``zd = J qd`` is the tool speed
along it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from impact.errors import InputError
from impact.material import Material
from impact.robot.model import ContactTerms, RobotModel, unit

from impact.sim.speed_limits import (  # noqa: F401 - the speed limits, importable from here as before
    FixedSpeedLimit,
    PlannerSpeedLimit,
    SpeedLimit,
    SpeedLimitAnswer,
    TableSpeedLimit,
    posture_fallback,
    table_point,
)


class Phase(IntEnum):
    """What the controller is doing."""

    APPROACH = 0
    CONTACT = 1


# -- the controller -----------------------------------------------------------
@dataclass(frozen=True)
class ControllerConfig:
    """Gains and settings of :class:`ImpactController` (SI units)."""

    f_des: float = 60.0  # desired final contact force, N
    contact_threshold: float = 2.0  # contact detected when the measured force exceeds it, N
    speed_cap: float = math.inf  # never approach faster than this, m/s (the baseline's fixed speed)
    velocity_gain: float = 40.0  # K_v of the velocity task, 1/s
    null_gain: float = 10.0  # K_0 of the self-motion damping, 1/s
    accel_fraction: float = 0.8  # approach acceleration: this fraction of the joint-limit-consistent maximum
    jerk_fraction: float = 0.5  # approach jerk: this fraction of the torque-rate-consistent maximum
    limit_margin: float = 1.0  # contact: zdd* kept where qdd* and tau stay within this fraction of the limits
    speed_factor: float = 0.95  # approach at this fraction of the looked-up safe speed (torque-rate margin)
    accel_margin_time: float = 0.03  # while accelerating at a, aim a times this (s) below the limit
    damping_ratio: float = 1.0  # admittance damping ratio on the planned stiffness
    penetration_soft: float = 0.8  # fraction of z_max where the force reference starts to yield
    yield_stiffness_factor: float = 3.0  # virtual spring beyond z_soft, in units of the planned k
    rate_limit: bool = True  # libfranka-style torque-rate limiter on the command
    null_feedforward: bool = True  # add N Jdot^T zd / (J J^T) so N qd stays 0 (the path dq/dz = J+ exactly)
    posture_gain: float = 100.0  # K_p of the self-motion pull onto the planned path's posture, 1/s^2

    def __post_init__(self) -> None:
        if self.f_des < 0 or not math.isfinite(self.f_des):
            raise InputError(f"desired force f_des = {self.f_des} N must be zero or positive")
        if self.contact_threshold <= 0:
            raise InputError(f"contact threshold {self.contact_threshold} N must be positive")
        if not self.speed_cap > 0:
            raise InputError(f"speed cap {self.speed_cap} m/s must be positive")
        for name in ("accel_fraction", "jerk_fraction", "limit_margin", "penetration_soft", "speed_factor"):
            value = getattr(self, name)
            if not 0.0 < value <= 1.0:
                raise InputError(f"{name} = {value} must be in (0, 1]")


@dataclass(frozen=True)
class Command:
    """One cycle's output and the internal signals worth logging."""

    tau_request: np.ndarray  # (n,) torque the control law asks for, N m
    tau_sent: np.ndarray  # (n,) after the rate limiter (sent to the joints), N m
    rate_limited: bool  # the rate limiter changed the command
    phase: Phase
    v_limit: float  # safe pre-impact velocity looked up this cycle, m/s (nan in contact)
    v_ref: float  # velocity reference, m/s
    zdd_cmd: float  # task acceleration after the limit clip, m/s^2
    qdd_cmd: np.ndarray  # (n,) commanded joint acceleration qdd*, rad/s^2
    f_ref: float  # force reference, N (nan before contact)
    z_est: float  # estimated penetration (FK since contact detection), m
    effective_mass: float  # kg
    zd: float  # measured tool speed along n, m/s
    limit_status: str  # the speed limit's status ("ok" or why it is zero)


def contact_jacobian_rate(robot: RobotModel, q: np.ndarray, qd: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """``Jdot = n^T dJ_p/dt`` (1 x n, flat) at ``(q, qd)``: Pinocchio's frame Jacobian time variation."""
    pin.computeJointJacobiansTimeVariation(robot.model, robot.data, np.asarray(q, float), np.asarray(qd, float))
    pin.updateFramePlacements(robot.model, robot.data)
    dJ = pin.getFrameJacobianTimeVariation(robot.model, robot.data, robot.tool_id, pin.LOCAL_WORLD_ALIGNED)
    jdot: np.ndarray = normal @ dJ[:3]
    return jdot


def interval_of_rows(a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[float, float]:
    """Scalar ``x`` with ``lo <= a x + b <= hi`` for every row (may return an empty interval lo > hi)."""
    x_lo, x_hi = -math.inf, math.inf
    for ai, bi, l, h in zip(a, b, lo, hi):
        if abs(ai) < 1e-12:
            continue
        u, w = (l - bi) / ai, (h - bi) / ai
        if ai < 0:
            u, w = w, u
        x_lo, x_hi = max(x_lo, u), min(x_hi, w)
    return x_lo, x_hi


@dataclass(frozen=True)
class PosturePath:
    """The planned approach in joint space: row ``k`` is the configuration ``k * step`` m before the contact.

    Built by :func:`impact.sim.experiment.approach_path` (the path ``dq/dz = J+`` up from the
    table node's configuration at the contact point). :meth:`at` gives the path's posture at
    the tool's current distance to the contact along ``n`` (clamped to the path's ends).
    """

    q: np.ndarray  # (K, n) rad
    contact_position: np.ndarray  # (3,) m
    normal: np.ndarray  # (3,)
    step: float  # m between rows

    def at(self, position: np.ndarray) -> np.ndarray:
        s = float(self.normal @ (self.contact_position - position)) / self.step  # rows still to go
        s = min(max(s, 0.0), float(len(self.q) - 1))
        k = min(int(s), len(self.q) - 2)
        w = s - k
        q: np.ndarray = (1.0 - w) * self.q[k] + w * self.q[k + 1]
        return q


class ImpactController:
    """Task-space velocity control along ``n`` until contact, then admittance force control."""

    def __init__(self, robot: RobotModel, normal: np.ndarray, speed_limit: SpeedLimit, planned: Material,
                 config: ControllerConfig = ControllerConfig(), dt: float = 1e-3,
                 posture_path: PosturePath | None = None) -> None:
        self.robot = robot
        self.posture_path = posture_path
        self.normal = unit(normal)
        self.speed_limit = speed_limit
        self.planned = planned
        self.config = config
        self.dt = float(dt)
        lim = robot.limits
        self._qdd_max = np.asarray(lim.qdd_max, dtype=float)
        self._tau_max = np.asarray(lim.tau_max, dtype=float)
        self._jerk_max = np.asarray(lim.jerk_max, dtype=float)
        self._rate_step = float(lim.tau_rate_max) * self.dt
        self.phase = Phase.APPROACH
        self.v_ref = 0.0
        self.a_ref = 0.0
        self.contact_position: np.ndarray | None = None
        self.tau_prev: np.ndarray | None = None
        self.rate_limited_cycles = 0
        self._zd_prev = 0.0
        self._zdd_est = 0.0

    def reset(self, q: np.ndarray) -> None:
        """Start a run at rest at ``q``: the robot holds its pose with gravity compensation."""
        self.phase = Phase.APPROACH
        self.v_ref = self.a_ref = 0.0
        self.contact_position = None
        self.tau_prev = self.robot.gravity(q)
        self.rate_limited_cycles = 0
        self._zd_prev = 0.0
        self._zdd_est = 0.0

    # -- pieces -------------------------------------------------------------
    def _reference(self, target: float, a_max: float, j_max: float) -> None:
        """Jerk-limited climb of ``(v_ref, a_ref)`` to ``target``; an immediate drop when it falls."""
        dt = self.dt
        if self.v_ref >= target:  # follow the falling limit at once; its slope (low-passed, 20 ms) fed forward
            slope = max((target - self.v_ref) / dt, -a_max)
            self.a_ref = min(self.a_ref + min(dt / 0.02, 1.0) * (slope - self.a_ref), 0.0)
            self.v_ref = target
            return
        gap = target - self.v_ref
        a_des = min(a_max, math.sqrt(2.0 * j_max * gap))  # a^2 / (2 j) still to gain while easing off
        self.a_ref += float(np.clip(a_des - self.a_ref, -j_max * dt, j_max * dt))
        self.v_ref = min(self.v_ref + self.a_ref * dt, target)

    def _force_reference(self, z_est: float) -> float:
        """``f_ref``: ``f_des`` capped at ``k z_soft``, yielding beyond ``z_soft``."""
        c, m = self.config, self.planned
        z_soft = c.penetration_soft * m.max_penetration
        f_ref = min(c.f_des, m.stiffness * z_soft)
        if z_est > z_soft:
            f_ref -= c.yield_stiffness_factor * m.stiffness * (z_est - z_soft)
        return max(f_ref, 0.0)

    # -- one cycle ----------------------------------------------------------
    def command(self, q: np.ndarray, qd: np.ndarray, f_meas: float) -> Command:
        """The torque for this cycle from the measured ``q`` (rad), ``qd`` (rad/s) and force ``f`` (N)."""
        if self.tau_prev is None:
            self.reset(q)
        c = self.config
        terms = self.robot.contact_terms(q, self.normal, qd)
        J, M = terms.J, terms.M
        J_pinv = J / float(J @ J)
        zd = float(J @ qd)
        if self.phase == Phase.APPROACH and f_meas > c.contact_threshold:
            self.phase = Phase.CONTACT
            self.contact_position = terms.position.copy()
        # qdd* = J+ (zdd* - Jdot qd) + qdd_null, so each row is (J+)_i zdd* + b_i
        b_qdd = self._null_acceleration(q, qd, terms, J_pinv, zd) - J_pinv * terms.jdot_qd
        MJ = M @ J_pinv
        if self.phase == Phase.APPROACH:
            task = self._approach(q, qd, terms, J_pinv, MJ, b_qdd, zd)
        else:
            task = self._contact(terms, J_pinv, MJ, b_qdd, zd, f_meas)
        zdd = task.zdd
        tau_request = MJ * zdd + task.b_tau
        tau_sent, limited = self._rate_limit(tau_request)
        return Command(tau_request=tau_request, tau_sent=tau_sent, rate_limited=limited, phase=self.phase,
                       v_limit=task.v_limit, v_ref=self.v_ref, zdd_cmd=zdd, qdd_cmd=J_pinv * zdd + b_qdd,
                       f_ref=task.f_ref, z_est=task.z_est, effective_mass=terms.effective_mass, zd=zd,
                       limit_status=task.status)

    def _null_acceleration(self, q: np.ndarray, qd: np.ndarray, terms: ContactTerms, J_pinv: np.ndarray,
                           zd: float) -> np.ndarray:
        """Step 4: ``N qdd = qdd0 - K_0 N qd`` (``qdd0 = 0``, eq. 8), plus on the approach the feed-forward and pull.

        Approach only: stay on the planned path. In contact ``N qdd = -K_0 N qd``, the planner's
        model (``qdd0 = 0``): a posture pull there would take joint acceleration and torque from the braking.
        """
        c, J = self.config, terms.J
        qdd_null = -c.null_gain * (qd - J_pinv * zd)
        if self.phase != Phase.APPROACH:
            return qdd_null
        if c.null_feedforward and zd != 0.0:  # - N Ndot qd = N Jdot^T zd / (J J^T): keeps d/dt (N qd) = 0
            w = contact_jacobian_rate(self.robot, q, qd, self.normal) * (zd / float(J @ J))
            qdd_null = qdd_null + (w - J_pinv * float(J @ w))
        if self.posture_path is not None and c.posture_gain > 0.0:  # pull the self-motion onto the path
            e = c.posture_gain * (self.posture_path.at(terms.position) - q)
            qdd_null = qdd_null + (e - J_pinv * float(J @ e))
        return qdd_null

    def _zdd_interval(self, J_pinv: np.ndarray, MJ: np.ndarray, b_qdd: np.ndarray, b_tau: np.ndarray,
                      frac: float) -> tuple[float, float]:
        """Step 5: the ``zdd*`` that keep every joint's ``qdd*`` and torque within ``frac`` of its limits."""
        return interval_of_rows(np.concatenate([J_pinv, MJ]), np.concatenate([b_qdd, b_tau]),
                                -frac * np.concatenate([self._qdd_max, self._tau_max]),
                                frac * np.concatenate([self._qdd_max, self._tau_max]))

    def _approach(self, q: np.ndarray, qd: np.ndarray, terms: ContactTerms, J_pinv: np.ndarray, MJ: np.ndarray,
                  b_qdd: np.ndarray, zd: float) -> _Task:
        """Step 2: the velocity task toward the safe speed looked up at this posture."""
        c = self.config
        answer = self.speed_limit(q, qd, terms.position)
        v_limit = answer.value if answer.ok else 0.0
        b_tau = terms.M @ b_qdd + terms.h
        a_lo, a_hi = self._zdd_interval(J_pinv, MJ, b_qdd, b_tau, c.accel_fraction)
        a_max = max(0.0, min(a_hi, -a_lo))
        j_max = c.jerk_fraction * min(self._rate_step / self.dt / float(np.max(np.abs(MJ))),
                                      float(np.min(self._jerk_max / np.maximum(np.abs(J_pinv), 1e-9))))
        # an impact while accelerating needs a longer torque swing to brake (1 N m/ms rate limit): aim
        # below the limit by the (low-passed, 50 ms: velocity noise) measured acceleration times accel_margin_time
        self._zdd_est += min(self.dt / 0.05, 1.0) * ((zd - self._zd_prev) / self.dt - self._zdd_est)
        self._zd_prev = zd
        target = c.speed_factor * v_limit - c.accel_margin_time * max(self._zdd_est, 0.0)
        self._reference(max(0.0, min(target, c.speed_cap)), a_max, j_max)
        zdd = self.a_ref + c.velocity_gain * (self.v_ref - zd)
        zdd = float(np.clip(zdd, a_lo, a_hi)) if a_lo <= a_hi else 0.0
        return _Task(zdd, b_tau, v_limit, math.nan, 0.0, answer.status)

    def _contact(self, terms: ContactTerms, J_pinv: np.ndarray, MJ: np.ndarray, b_qdd: np.ndarray, zd: float,
                 f_meas: float) -> _Task:
        """Step 3: the admittance law toward the force reference, clipped to the limits (step 5)."""
        c, m = self.config, terms.effective_mass
        assert self.contact_position is not None  # set when the contact was detected
        z_est = float(self.normal @ (terms.position - self.contact_position))
        f_ref = self._force_reference(z_est)
        D_a = max(0.0, 2.0 * c.damping_ratio * math.sqrt(self.planned.stiffness * m) - self.planned.damping)
        zdd = (f_ref - f_meas - D_a * zd) / m  # admittance, M_a = m
        f_ff = max(f_meas, 0.0)
        b_tau = terms.M @ b_qdd + terms.h + terms.J * f_ff
        lo, hi = self._zdd_interval(J_pinv, MJ, b_qdd, b_tau, c.limit_margin)
        if lo <= hi:
            zdd = float(np.clip(zdd, lo, hi))
        else:  # no zdd keeps every row: take the one nearest to both ends (least violation)
            zdd = 0.5 * (lo + hi)
        self.v_ref = 0.0
        return _Task(zdd, b_tau, math.nan, f_ref, z_est, "ok")

    def _rate_limit(self, tau_request: np.ndarray) -> tuple[np.ndarray, bool]:
        """Step 6: the libfranka-style rate limiter (at most ``tau_rate_max dt`` per cycle); whether it acted."""
        assert self.tau_prev is not None  # set by reset()
        if self.config.rate_limit:
            step = np.clip(tau_request - self.tau_prev, -self._rate_step, self._rate_step)
            tau_sent = self.tau_prev + step
            limited = bool(np.any(np.abs(tau_sent - tau_request) > 1e-12))
        else:
            tau_sent, limited = tau_request.copy(), False
        self.rate_limited_cycles += int(limited)
        self.tau_prev = tau_sent
        return tau_sent, limited


class _Task(NamedTuple):
    """The task-space part of one cycle: ``zdd*`` and what the log shows beside it."""

    zdd: float  # m/s^2, after the limit clip
    b_tau: np.ndarray  # (n,) torque at zdd* = 0, N m
    v_limit: float  # m/s (nan in contact)
    f_ref: float  # N (nan before contact)
    z_est: float  # m
    status: str
