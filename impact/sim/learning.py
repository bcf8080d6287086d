"""The paper's learning procedure (Sec. VI), physically simulated, as a log.

The tool is placed above a Kelvin-Voigt block (inverse kinematics, approach
axis along ``n``). A high-gain Cartesian impedance controller then tracks a
reference ``s(t)`` along ``n`` (``s`` = reference depth below the surface, m):

1. settle above the surface (free-motion samples, e.g. for a force-bias estimate);
2. a sinusoidal penetration ``s = s_max (1 - cos(2 pi t / T)) / 2``;
3. five impacts: from ``impact_height`` above the surface the reference
   accelerates to the pre-impact velocity (0.15 .. 0.35 m/s), cruises through the
   surface down to ``s_max``, holds, and retracts.

``repetitions`` repeats steps 2-3; ``duration_s`` instead repeats them until the
run lasts that long (for long benchmark logs) and cuts it there.

The reference depth ``s_max`` is chosen so that the quasi-static contact force
is ``target_force`` whatever the material: ``K_p s_max = (K_p + k) f / k`` ...
i.e. the impedance spring ``K_p`` and the material ``k`` in series.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from impact.errors import InputError
from impact.robot.model import RobotModel
from impact.sim.contact import KelvinVoigtBlock
from impact.sim.controllers import CartesianImpedance, ImpedanceGains
from impact.sim.pairs import FOAM, ContactPair
from impact.sim.plant import Plant
from impact.sim.sensors import (
    FrankaStateStream,
    JointStream,
    PoseStream,
    SensorConfig,
    Sensors,
    TrueTrajectory,
    WrenchStream,
)

PHASES = {0: "free", 1: "sinusoid", 2: "impact 1", 3: "impact 2", 4: "impact 3", 5: "impact 4", 6: "impact 5"}
DEFAULT_SURFACE = (0.45, 0.0, 0.20)
PAPER_IMPACT_VELOCITIES = (0.15, 0.2, 0.25, 0.3, 0.35)


@dataclass(frozen=True)
class ProcedureConfig:
    """Timing and geometry of the learning procedure (SI units)."""

    surface: tuple[float, float, float] = DEFAULT_SURFACE  # a point of the undeformed surface, m, base frame
    normal: tuple[float, float, float] = (0.0, 0.0, -1.0)  # into the material
    start_height: float = 0.03  # m above the surface at rest
    settle_s: float = 0.3
    approach_s: float = 0.25
    target_force: float = 20.0  # N, quasi-static force at the deepest reference
    sinusoid_period_s: float = 0.6
    sinusoid_cycles: int = 2
    impact_velocities: tuple[float, ...] = PAPER_IMPACT_VELOCITIES  # m/s
    impact_height: float = 0.05  # m above the surface where each impact run-up starts
    impact_acceleration: float = 4.0  # m/s^2 of the reference during the run-up
    hold_s: float = 0.15
    retract_s: float = 0.25
    rest_s: float = 0.05
    repetitions: int = 1
    duration_s: float | None = None  # if set: repeat until this long, then cut
    dt: float = 1e-3  # simulation and control period, s
    gains: ImpedanceGains = field(default_factory=ImpedanceGains)

    def __post_init__(self) -> None:
        if self.repetitions < 1:
            raise InputError(f"repetitions = {self.repetitions} must be at least 1")
        if self.duration_s is not None and (not np.isfinite(self.duration_s) or self.duration_s <= 0):
            raise InputError(f"duration {self.duration_s} s must be positive")
        if any(v <= 0 for v in self.impact_velocities):
            raise InputError(f"pre-impact velocities {self.impact_velocities} m/s must be positive")
        if len(self.impact_velocities) > 5:
            raise InputError("at most five impacts per repetition (phases 2..6)")
        top = max(self.impact_velocities, default=0.1)
        if top * top / (2 * self.impact_acceleration) >= self.impact_height:
            raise InputError(
                f"the run-up of {self.impact_height} m is too short to reach {top} m/s at "
                f"{self.impact_acceleration} m/s^2; raise impact_height or impact_acceleration"
            )


@dataclass(frozen=True)
class GroundTruth:
    """What the log should let one recover, and how it was made."""

    pair: str
    stiffness: float  # k, N/m
    damping: float  # d, N s/m
    max_penetration: float  # suggested z_max, m
    normal: tuple[float, float, float]
    surface: tuple[float, float, float]
    tool_frame: str
    sensors: SensorConfig
    seed: int
    dt: float
    duration_s: float
    commanded_impact_velocities: tuple[float, ...]
    pre_impact_velocities: tuple[float, ...]  # zd at each contact onset of an impact, m/s (ground truth)
    peak_penetration: float  # m
    peak_force: float  # N
    contact_samples: int  # simulation steps with f > 0
    saturation_count: tuple[int, ...]  # steps with the torque clipped, per joint

    def as_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["sensors"] = asdict(self.sensors)
        return out


@dataclass(frozen=True)
class SimulatedLog:
    """Everything a log writer needs, plus the ground truth."""

    joints: JointStream
    wrench: WrenchStream
    pose: PoseStream
    franka: FrankaStateStream
    truth: GroundTruth
    trajectory: TrueTrajectory


# -- reference along n ----------------------------------------------------
def _min_jerk(s0: float, s1: float, T: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    tau = np.arange(int(round(T / dt))) * dt / T
    shape = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    rate = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T
    return s0 + (s1 - s0) * shape, (s1 - s0) * rate


def _hold(s: float, T: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    k = int(round(T / dt))
    return np.full(k, s), np.zeros(k)


def _sinusoid(depth: float, period: float, cycles: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(int(round(period * cycles / dt))) * dt
    w = 2 * np.pi / period
    return depth * (1 - np.cos(w * t)) / 2, depth * w * np.sin(w * t) / 2


def _impact_run(v: float, s_start: float, s_end: float, accel: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Accelerate from rest at ``s_start`` to ``v``, cruise to ``s_end``, stop there."""
    t_acc = v / accel
    d_acc = 0.5 * accel * t_acc**2
    t_total = t_acc + (s_end - s_start - d_acc) / v
    t = np.arange(int(np.ceil(t_total / dt))) * dt
    s = np.where(t < t_acc, s_start + 0.5 * accel * t**2, s_start + d_acc + v * (t - t_acc))
    sd = np.where(t < t_acc, accel * t, v)
    return np.minimum(s, s_end), sd


def reference_profile(cfg: ProcedureConfig, depth: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Reference depth ``s`` (m), its rate (m/s) and the phase label of every step."""
    dt = cfg.dt
    parts: list[tuple[tuple[np.ndarray, np.ndarray], int]] = [
        (_hold(-cfg.start_height, cfg.settle_s, dt), 0),
    ]

    def block() -> list[tuple[tuple[np.ndarray, np.ndarray], int]]:
        out = [
            (_min_jerk(-cfg.start_height, 0.0, cfg.approach_s, dt), 0),
            (_sinusoid(depth, cfg.sinusoid_period_s, cfg.sinusoid_cycles, dt), 1),
            (_min_jerk(0.0, -cfg.impact_height, cfg.retract_s, dt), 0),
        ]
        for i, v in enumerate(cfg.impact_velocities):
            out += [
                (_impact_run(v, -cfg.impact_height, depth, cfg.impact_acceleration, dt), 2 + i),
                (_hold(depth, cfg.hold_s, dt), 2 + i),
                (_min_jerk(depth, -cfg.impact_height, cfg.retract_s, dt), 0),
                (_hold(-cfg.impact_height, cfg.rest_s, dt), 0),
            ]
        out.append((_min_jerk(-cfg.impact_height, -cfg.start_height, cfg.approach_s, dt), 0))
        return out

    one = block()
    per_block = sum(len(p[0][0]) for p in one) * dt
    if cfg.duration_s is None:
        repeats = cfg.repetitions
    else:
        repeats = max(1, int(np.ceil((cfg.duration_s - cfg.settle_s) / per_block)))
    for _ in range(repeats):
        parts += one
    s = np.concatenate([p[0][0] for p in parts])
    sd = np.concatenate([p[0][1] for p in parts])
    phase = np.concatenate([np.full(len(p[0][0]), p[1], dtype=np.int8) for p in parts])
    if cfg.duration_s is not None:
        keep = int(round(cfg.duration_s / dt))
        s, sd, phase = s[:keep], sd[:keep], phase[:keep]
    return s, sd, phase


def reference_depth(pair: ContactPair, cfg: ProcedureConfig) -> float:
    """Deepest reference ``s_max`` giving ``target_force`` at rest: springs K_p and k in series."""
    kp, k = cfg.gains.translational_stiffness, pair.stiffness
    return cfg.target_force * (kp + k) / (kp * k)


# -- the run --------------------------------------------------------------
def simulate_learning(
    robot: RobotModel,
    pair: ContactPair = FOAM,
    procedure: ProcedureConfig = ProcedureConfig(),
    sensors: SensorConfig = SensorConfig(),
    progress: Callable[[int, int], None] | None = None,
) -> SimulatedLog:
    """Run the learning procedure against ``pair`` and measure it with ``sensors``."""
    n = np.asarray(procedure.normal, dtype=float)
    n = n / np.linalg.norm(n)
    surface = np.asarray(procedure.surface, dtype=float)
    block = KelvinVoigtBlock(pair.stiffness, pair.damping, surface=surface, normal=n)
    q0 = robot.inverse_kinematics(surface - procedure.start_height * n, n)
    rotation_ref = robot.forward_kinematics(q0).rotation.copy()
    controller = CartesianImpedance(robot, rotation_ref, q0, procedure.gains)
    plant = Plant(robot, block, q0, dt=procedure.dt)

    depth = reference_depth(pair, procedure)
    s, sd, phase = reference_profile(procedure, depth)
    steps = len(s)
    nq = robot.nq
    T = np.arange(steps) * procedure.dt
    Q, QD, TAU = np.empty((steps, nq)), np.empty((steps, nq)), np.empty((steps, nq))
    FORCE, POS = np.empty((steps, 3)), np.empty((steps, 3))
    Z, ZD, F = np.empty(steps), np.empty(steps), np.empty(steps)
    report_every = max(1, steps // 200)
    for i in range(steps):
        p_ref = surface + s[i] * n
        tau = controller.torque(plant._q, plant._qd, p_ref, sd[i] * n)
        r = plant.step(tau)
        Q[i], QD[i], TAU[i] = r.q, r.qd, r.tau_applied
        FORCE[i], POS[i] = r.contact.force, r.tool.position
        Z[i], ZD[i], F[i] = r.contact.z, r.contact.zd, r.contact.f
        if progress is not None and (i % report_every == 0 or i == steps - 1):
            progress(i + 1, steps)
    traj = TrueTrajectory(T, Q, QD, TAU, FORCE, Z, ZD, F, POS, phase)
    meas = Sensors(robot, sensors).measure(traj, sim_rate_hz=1.0 / procedure.dt)

    onsets = np.flatnonzero((Z[1:] > 0) & (Z[:-1] <= 0)) + 1
    pre_impact = tuple(float(ZD[i]) for i in onsets if phase[i] >= 2)
    truth = GroundTruth(
        pair=pair.name, stiffness=pair.stiffness, damping=pair.damping, max_penetration=pair.max_penetration,
        normal=(float(n[0]), float(n[1]), float(n[2])),
        surface=(float(surface[0]), float(surface[1]), float(surface[2])),
        tool_frame=robot.tool_frame, sensors=sensors, seed=sensors.seed, dt=procedure.dt,
        duration_s=steps * procedure.dt,
        commanded_impact_velocities=tuple(float(v) for v in procedure.impact_velocities),
        pre_impact_velocities=pre_impact, peak_penetration=float(Z.max()), peak_force=float(F.max()),
        contact_samples=int(np.count_nonzero(F > 0)), saturation_count=tuple(int(c) for c in plant.saturation_count),
    )
    return SimulatedLog(meas.joints, meas.wrench, meas.pose, meas.franka, truth, traj)
