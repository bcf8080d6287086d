"""The violation counter: how close a run came to every hardware limit.

For each joint ``i`` and each sample ``k`` of a run, the monitor forms the
ratios

- ``|qd_i| / qd_max_i``          joint velocity,
- ``|qdd_i| / qdd_max_i``        commanded joint acceleration (the controller's ``qdd*``;
  Franka's acceleration limits bound commanded motion), and separately the
  physical acceleration of the arm (``qdd_physical``, reported; counted as a
  violation only with ``strict_acceleration``: a damped material's force steps
  from 0 to ``d v`` at the first instant of contact, and no torque-rate-limited
  controller can cancel the transient it causes),
- ``|tau_i| / tau_max_i``        commanded joint torque (before the plant clips it),
- ``|dtau_i/dt| / tau_rate_max`` rate of the torque sent to the joints,
  ``(tau_k - tau_{k-1}) / dt``,

and ``z / z_max`` for the penetration into the material. It keeps the largest
value of each over the run. A run *violates* a limit when a ratio exceeds 1
(by more than ``tolerance``, for round-off); joint positions outside
``[q_min, q_max]`` and torque saturations (samples where the plant had to clip
the command) are counted as violations too.

The monitor is incremental (``update`` once per control cycle, no history
kept) so that the 1 kHz loop and long campaigns stay cheap; ``from_arrays``
gives the same answer from a recorded run.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from impact.robot.limits import JointLimits

QUANTITIES = ("qd", "qdd", "tau", "tau_rate", "penetration")


@dataclass(frozen=True)
class LimitReport:
    """The largest ratio to each limit over one run (or over many, see :func:`combine`)."""

    qd: np.ndarray  # (n,) max |qd_i| / qd_max_i
    qdd: np.ndarray  # (n,) max |qdd_i| / qdd_max_i, commanded acceleration
    tau: np.ndarray  # (n,) max |tau_i| / tau_max_i (commanded)
    tau_rate: np.ndarray  # (n,) max |dtau_i/dt| / tau_rate_max
    penetration: float  # max z / z_max (0 when z_max is not given or never in contact)
    position_violations: np.ndarray  # (n,) samples with q_i outside [q_min_i, q_max_i]
    saturation_count: np.ndarray  # (n,) samples where |tau_i| > tau_max_i (the plant clipped)
    samples: int
    tolerance: float = 1e-9
    qdd_physical: np.ndarray | None = None  # (n,) max |qdd_i| / qdd_max_i of the arm's true acceleration
    strict_acceleration: bool = False  # count qdd_physical > 1 as a violation too

    def largest(self) -> dict[str, float]:
        """The largest ratio of each quantity over the joints: ``{"qd": ..., ..., "penetration": ...}``."""
        out = {name: float(np.max(getattr(self, name))) if self.samples else 0.0 for name in QUANTITIES[:4]}
        out["penetration"] = float(self.penetration)
        if self.qdd_physical is not None:
            out["qdd_physical"] = float(np.max(self.qdd_physical)) if self.samples else 0.0
        return out

    def binding_joint(self, quantity: str) -> int:
        """Index (0-based) of the joint with the largest ratio for ``quantity``."""
        return int(np.argmax(getattr(self, quantity)))

    @property
    def violations(self) -> list[str]:
        """Names of the limits exceeded, e.g. ``["tau (joint 2: 1.04)", "penetration (1.10)"]``."""
        found: list[str] = []
        for name in QUANTITIES[:4]:
            ratios = getattr(self, name)
            for i in np.flatnonzero(ratios > 1.0 + self.tolerance):
                found.append(f"{name} (joint {i + 1}: {ratios[i]:.3f})")
        if self.strict_acceleration and self.qdd_physical is not None:
            for i in np.flatnonzero(self.qdd_physical > 1.0 + self.tolerance):
                found.append(f"qdd_physical (joint {i + 1}: {self.qdd_physical[i]:.3f})")
        if self.penetration > 1.0 + self.tolerance:
            found.append(f"penetration ({self.penetration:.3f})")
        for i in np.flatnonzero(self.position_violations):
            found.append(f"position (joint {i + 1}: {int(self.position_violations[i])} samples)")
        for i in np.flatnonzero(self.saturation_count):
            if not any(v.startswith(f"tau (joint {i + 1}:") for v in found):
                found.append(f"torque saturation (joint {i + 1}: {int(self.saturation_count[i])} samples)")
        return found

    @property
    def violated(self) -> bool:
        """True when any limit was exceeded during the run."""
        return bool(self.violations)

    def to_dict(self) -> dict[str, object]:
        return {
            "largest": self.largest(),
            "qd": self.qd.tolist(),
            "qdd": self.qdd.tolist(),
            "tau": self.tau.tolist(),
            "tau_rate": self.tau_rate.tolist(),
            "qdd_physical": None if self.qdd_physical is None else self.qdd_physical.tolist(),
            "strict_acceleration": self.strict_acceleration,
            "penetration": float(self.penetration),
            "position_violations": self.position_violations.tolist(),
            "saturation_count": self.saturation_count.tolist(),
            "samples": self.samples,
            "violated": self.violated,
            "violations": self.violations,
        }


@dataclass
class LimitsMonitor:
    """Running maxima of the limit ratios over one run; one ``update`` per control cycle."""

    limits: JointLimits
    dt: float  # control period, s (for the torque rate)
    max_penetration: float | None = None  # z_max of the material, m
    tolerance: float = 1e-9
    strict_acceleration: bool = False  # count the physical acceleration's ratio as a violation too
    _qd: np.ndarray = field(init=False, repr=False)
    _qdd: np.ndarray = field(init=False, repr=False)
    _tau: np.ndarray = field(init=False, repr=False)
    _rate: np.ndarray = field(init=False, repr=False)
    _pen: float = field(init=False, repr=False, default=0.0)
    _pos: np.ndarray = field(init=False, repr=False)
    _sat: np.ndarray = field(init=False, repr=False)
    _last_tau: np.ndarray | None = field(init=False, repr=False, default=None)
    _samples: int = field(init=False, repr=False, default=0)

    def __post_init__(self) -> None:
        n = self.limits.n
        self._qd, self._qdd, self._tau, self._rate = (np.zeros(n) for _ in range(4))
        self._qdd_phys: np.ndarray | None = None
        self._pos = np.zeros(n, dtype=np.int64)
        self._sat = np.zeros(n, dtype=np.int64)
        self._inv_qd = 1.0 / np.asarray(self.limits.qd_max, dtype=float)
        self._inv_qdd = 1.0 / np.asarray(self.limits.qdd_max, dtype=float)
        self._inv_tau = 1.0 / np.asarray(self.limits.tau_max, dtype=float)
        self._inv_rate = 1.0 / (float(self.limits.tau_rate_max) * self.dt)

    def update(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, tau: np.ndarray, z: float = 0.0,
               tau_sent: np.ndarray | None = None, qdd_physical: np.ndarray | None = None) -> None:
        """Add one sample.

        ``qdd`` is the commanded joint acceleration (rad/s^2); ``qdd_physical``
        (optional) the arm's true acceleration in the same cycle.
        ``tau`` is the torque the controller asked for (its ratio to ``tau_max``
        above 1 means the plant clipped it: a saturation); ``tau_sent`` the torque
        actually sent to the joints, whose rate is checked (default: ``tau``).
        ``z`` is the true penetration, m (negative or zero outside the material).
        """
        tau = np.asarray(tau, dtype=float)
        sent = tau if tau_sent is None else np.asarray(tau_sent, dtype=float)
        np.maximum(self._qd, np.abs(qd) * self._inv_qd, out=self._qd)
        np.maximum(self._qdd, np.abs(qdd) * self._inv_qdd, out=self._qdd)
        if qdd_physical is not None:
            ratio_p = np.abs(qdd_physical) * self._inv_qdd
            self._qdd_phys = ratio_p if self._qdd_phys is None else np.maximum(self._qdd_phys, ratio_p)
        ratio = np.abs(tau) * self._inv_tau
        np.maximum(self._tau, ratio, out=self._tau)
        self._sat += ratio > 1.0 + self.tolerance
        if self._last_tau is not None:
            np.maximum(self._rate, np.abs(sent - self._last_tau) * self._inv_rate, out=self._rate)
        self._last_tau = sent.copy()
        q = np.asarray(q, dtype=float)
        self._pos += (q < self.limits.q_min) | (q > self.limits.q_max)
        if self.max_penetration is not None and z > 0.0:
            ratio_z = z / self.max_penetration if self.max_penetration > 0 else np.inf
            self._pen = max(self._pen, float(ratio_z))
        self._samples += 1

    def report(self) -> LimitReport:
        """The largest ratios so far."""
        return LimitReport(
            qd=self._qd.copy(), qdd=self._qdd.copy(), tau=self._tau.copy(), tau_rate=self._rate.copy(),
            penetration=self._pen, position_violations=self._pos.copy(), saturation_count=self._sat.copy(),
            samples=self._samples, tolerance=self.tolerance,
            qdd_physical=None if self._qdd_phys is None else self._qdd_phys.copy(),
            strict_acceleration=self.strict_acceleration,
        )

    @classmethod
    def from_arrays(cls, limits: JointLimits, dt: float, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                    tau: np.ndarray, z: np.ndarray | None = None, max_penetration: float | None = None,
                    tau_sent: np.ndarray | None = None, qdd_physical: np.ndarray | None = None,
                    strict_acceleration: bool = False) -> LimitReport:
        """The report of a recorded run: arrays of shape (samples, n) and ``z`` of shape (samples,)."""
        monitor = cls(limits, dt, max_penetration, strict_acceleration=strict_acceleration)
        z = np.zeros(len(q)) if z is None else np.asarray(z, dtype=float)
        for k in range(len(q)):
            monitor.update(q[k], qd[k], qdd[k], tau[k], float(z[k]), None if tau_sent is None else tau_sent[k],
                           None if qdd_physical is None else qdd_physical[k])
        return monitor.report()


def combine(reports: list[LimitReport]) -> LimitReport:
    """Element-wise maxima (and sums of the counters) over many runs."""
    if not reports:
        raise ValueError("combine() needs at least one report")
    return LimitReport(
        qd=np.max([r.qd for r in reports], axis=0),
        qdd=np.max([r.qdd for r in reports], axis=0),
        tau=np.max([r.tau for r in reports], axis=0),
        tau_rate=np.max([r.tau_rate for r in reports], axis=0),
        penetration=max(r.penetration for r in reports),
        position_violations=np.sum([r.position_violations for r in reports], axis=0),
        saturation_count=np.sum([r.saturation_count for r in reports], axis=0),
        samples=sum(r.samples for r in reports),
        tolerance=reports[0].tolerance,
        qdd_physical=_max_or_none([r.qdd_physical for r in reports]),
        strict_acceleration=reports[0].strict_acceleration,
    )


def _max_or_none(arrays: list[np.ndarray | None]) -> np.ndarray | None:
    """The element-wise maximum of the arrays; None when any is missing."""
    present = [a for a in arrays if a is not None]
    return np.max(present, axis=0) if len(present) == len(arrays) else None
