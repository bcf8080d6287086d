"""A closed-loop run recorded: as a log in the sample logs' formats, and the controller's signals as a table.

:func:`run_log` measures the run's ground truth with the shared sensor model
(:class:`~impact.sim.sensors.Sensors`), so a simulated impact reads back like a
recorded one (``impact identify``, docs/log-formats.md).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from impact.logs.writers import WriteSummary, write_log
from impact.robot.model import RobotModel
from impact.sim.experiment import ImpactRun
from impact.sim.learning import GroundTruth, SimulatedLog
from impact.sim.sensors import SensorConfig, Sensors, TrueTrajectory

SIGNAL_COLUMNS = ("time_s", "phase", "zd_m_s", "v_limit_m_s", "v_ref_m_s", "f_true_n", "f_meas_n", "f_ref_n",
                  "z_m", "effective_mass_kg")


def _vec3(v: np.ndarray) -> tuple[float, float, float]:
    return float(v[0]), float(v[1]), float(v[2])


def run_log(run: ImpactRun, robot: RobotModel, seed: int = 0) -> SimulatedLog:
    """The run as a :class:`~impact.sim.learning.SimulatedLog` (streams measured by the shared sensor model)."""
    traj = TrueTrajectory(time=run.t, q=run.q, qd=run.qd, tau=run.tau_applied, force=run.force, z=run.z,
                          zd=run.zd, f=run.f_true, position=run.position, phase=run.phase.astype(np.int64))
    config = SensorConfig(seed=seed)
    measured = Sensors(robot, config).measure(traj, 1.0 / run.dt)
    pre = run.pre_impact_velocity
    truth = GroundTruth(
        pair=str(run.meta.get("material", "closed-loop")), stiffness=float(run.meta.get("true_stiffness", 0.0)),
        damping=float(run.meta.get("true_damping", 0.0)), max_penetration=run.max_penetration,
        normal=_vec3(run.normal), surface=_vec3(run.surface),
        tool_frame=robot.tool_frame, sensors=config, seed=seed, dt=run.dt, duration_s=float(len(run.t) * run.dt),
        commanded_impact_velocities=() if run.v_limit_at_contact is None else (run.v_limit_at_contact,),
        pre_impact_velocities=() if pre is None else (pre,), peak_penetration=float(np.max(run.z, initial=0.0)),
        peak_force=float(np.max(run.f_true, initial=0.0)), contact_samples=int(np.sum(run.f_true > 0.0)),
        saturation_count=tuple(int(v) for v in run.limits.saturation_count),
    )
    return SimulatedLog(measured.joints, measured.wrench, measured.pose, measured.franka, truth, traj)


def write_run_log(run: ImpactRun, robot: RobotModel, path: Path | str, fmt: str, force: bool = False,
                  seed: int = 0) -> WriteSummary:
    """Write the run in one of the sample logs' formats (see ``impact.logs.writers.FORMATS``)."""
    return write_log(run_log(run, robot, seed), path, fmt, force)


def signals_table(run: ImpactRun) -> pd.DataFrame:
    """The controller's signals, one row per cycle (pandas DataFrame; columns :data:`SIGNAL_COLUMNS`)."""
    return pd.DataFrame({"time_s": run.t, "phase": run.phase, "zd_m_s": run.zd, "v_limit_m_s": run.v_limit,
                         "v_ref_m_s": run.v_ref, "f_true_n": run.f_true, "f_meas_n": run.f_meas,
                         "f_ref_n": run.f_ref, "z_m": run.z, "effective_mass_kg": run.effective_mass})
