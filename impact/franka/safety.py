"""Hard software limits of a robot run, checked every cycle before a command is sent."""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from impact.errors import InputError


WORKSPACE_REACH = 1.5  # m: a box corner farther from the base than this is no workspace limit


@dataclass(frozen=True)
class SafetyLimits:
    """Every run stops (robot stopped, log kept) the first cycle one of these is exceeded."""

    box_min: tuple[float, float, float]  # m, base frame: the tool point must stay inside the box
    box_max: tuple[float, float, float]
    max_speed: float  # m/s, tool point
    max_force: float  # N, norm of O_F_ext_hat_K's force
    max_penetration: float  # m below the surface along n
    max_duration: float  # s of robot time

    def __post_init__(self) -> None:
        lo, hi = np.asarray(self.box_min, float), np.asarray(self.box_max, float)
        if lo.shape != (3,) or hi.shape != (3,) or not np.all(lo < hi):
            raise InputError(f"workspace box {lo.tolist()} .. {hi.tolist()} m: every min must be "
                             "below its max")
        if not (np.all(np.abs(lo) <= WORKSPACE_REACH) and np.all(np.abs(hi) <= WORKSPACE_REACH)):
            raise InputError(f"workspace box {lo.tolist()} .. {hi.tolist()} m reaches past "
                             f"{WORKSPACE_REACH} m from the base, where it limits nothing (the FR3 reaches 0.855 m); "
                             "give a box around the task")
        for name in ("max_speed", "max_force", "max_penetration", "max_duration"):
            v = float(getattr(self, name))
            if not np.isfinite(v) or v <= 0:
                raise InputError(f"safety limit {name} = {v} must be positive and finite")


def check_impact_speeds(speeds: Sequence[float], deceleration: float, max_penetration: float) -> None:
    """InputError unless every impact speed (m/s) can be stopped inside the penetration limit (m): the distance
    ``v^2 / (2 a)`` at the robot's largest deceleration ``a`` along n (m/s^2) at most ``max_penetration``.
    The material's force, which only helps, is left out. Past it the limit cannot hold: the monitor stops the
    run when the tool crosses it, and the arm still travels its braking distance beyond."""
    fastest = max(speeds)
    if deceleration <= 0.0:
        raise InputError("the robot cannot decelerate along n at the surface (its braking LP has no solution): "
                         "choose another surface point or normal")
    distance = fastest ** 2 / (2.0 * deceleration)
    if distance > max_penetration:
        allowed = (2.0 * deceleration * max_penetration) ** 0.5
        raise InputError(
            f"an impact at {fastest:g} m/s needs {distance * 1e3:.1f} mm to stop at the robot's largest deceleration "
            f"along n there ({deceleration:.2f} m/s^2), more than the penetration limit {max_penetration * 1e3:g} mm: "
            f"the limit could not hold. Give impact speeds up to {allowed:.3f} m/s (--speeds, --speed-scale) or a "
            "larger --max-penetration if the material allows it")


class SafetyMonitor:
    """Checks one cycle's measurements; :meth:`check` returns the reason to stop, or None."""

    def __init__(self, limits: SafetyLimits, surface: np.ndarray, normal: np.ndarray) -> None:
        self.limits = limits
        self.lo = np.asarray(limits.box_min, float)
        self.hi = np.asarray(limits.box_max, float)
        self.surface = np.asarray(surface, float)
        self.normal = np.asarray(normal, float)
        self.largest = {"speed": 0.0, "force": 0.0, "penetration": 0.0}

    def check(self, t: float, position: np.ndarray, velocity: np.ndarray, force: np.ndarray) -> str | None:
        lim = self.limits
        speed = float(np.linalg.norm(velocity))
        f = float(np.linalg.norm(force))
        z = float(self.normal @ (position - self.surface))
        big = self.largest
        big["speed"] = max(big["speed"], speed)
        big["force"] = max(big["force"], f)
        big["penetration"] = max(big["penetration"], z)
        if np.any(position < self.lo) or np.any(position > self.hi):
            return (f"tool at {np.round(position, 4).tolist()} m left the workspace box "
                    f"{self.lo.tolist()} .. {self.hi.tolist()} m")
        if speed > lim.max_speed:
            return f"tool speed {speed:.3f} m/s above the limit {lim.max_speed} m/s"
        if f > lim.max_force:
            return f"contact force {f:.1f} N above the limit {lim.max_force} N"
        if z > lim.max_penetration:
            return f"penetration {z * 1000:.1f} mm beyond the limit {lim.max_penetration * 1000:.1f} mm"
        if t > lim.max_duration:
            return f"run longer than its limit {lim.max_duration} s"
        return None
