"""Physics simulation: the arm (Pinocchio) against a unilateral Kelvin-Voigt block.

- :mod:`impact.sim.contact`: the material block (``f = max(0, k z + d zd)``).
- :mod:`impact.sim.plant`: :class:`Plant`, a controller-agnostic 1 kHz arm simulator.
- :mod:`impact.sim.controllers`: impedance controllers with gravity compensation.
- :mod:`impact.sim.sensors`: noisy, biased, multi-rate sensing.
- :mod:`impact.sim.learning`: the paper's learning procedure, as a simulated log.
- :mod:`impact.sim.impact_experiment`: the Fig. 4 experiment as one call (:class:`ImpactSetup` ->
  :class:`ImpactResult`), built from :mod:`~impact.sim.closed_loop` (the 1 kHz controller),
  :mod:`~impact.sim.speed_limits` (table / planner / fixed safe speed), :mod:`~impact.sim.experiment`
  (placing the robot, :func:`run_impact`), :mod:`~impact.sim.baseline`, :mod:`~impact.sim.recording`;
  :mod:`impact.sim.campaign` repeats it.
"""
from impact.sim.contact import ContactState, KelvinVoigtBlock
from impact.sim.plant import Plant, StepResult, ToolState

__all__ = ["ContactState", "KelvinVoigtBlock", "Plant", "StepResult", "ToolState"]
# Heavier pieces are imported from their modules: impact.sim.controllers (CartesianImpedance,
# ImpedanceGains, GravityCompensation), impact.sim.sensors (SensorConfig, Sensors, TrueTrajectory),
# impact.sim.pairs (ContactPair, PAIRS, contact_pair), impact.sim.learning (ProcedureConfig,
# simulate_learning, SimulatedLog, GroundTruth).
