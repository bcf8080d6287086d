"""impact.sim.impact_experiment (the Fig. 4 experiment as a library call) against independent computations."""
from __future__ import annotations

import json
from dataclasses import asdict

import numpy as np
import pytest

from impact.material import Material
from impact.sim.impact_experiment import ImpactSetup, run_impact_experiment
from impact.sim.planned import PlannedMaterial

DICE = Material("dice", 1000.0, 20.0, 0.05, stiffness_ci95=(960.0, 1040.0), damping_ci95=(18.0, 22.0))
N = np.array([0.0, 0.0, -1.0])
SETUP = ImpactSetup(contact=(0.45, 0.0, 0.3), height=0.06, settle=0.1, replan_every=10, f_des=30.0,
                    baseline_speed=0.3, duration=2.0)


@pytest.fixture(scope="module")
def ideal(robot):
    from dataclasses import replace

    return run_impact_experiment(robot, PlannedMaterial(DICE, None), replace(SETUP, noise=False))


def test_analysis_matches_a_fresh_planner_and_the_recorded_arrays(robot, ideal):
    from impact.plan import PlanOptions, Planner

    run, d = ideal.run, ideal.to_dict()
    touch = int(np.flatnonzero(run.z > 0.0)[0])  # first cycle inside the material, from the raw arrays
    v_opt = Planner(robot, PlanOptions(f_des=30.0)).solve(run.q[touch], DICE, N).v_max
    assert d["planner_optimum_at_contact_m_s"] == pytest.approx(v_opt, rel=1e-12)
    assert d["pre_impact_over_optimum"] == pytest.approx(run.zd[touch] / v_opt, rel=1e-12)
    assert 0.5 < d["pre_impact_over_optimum"] <= 1.005  # it approached near, never above, the optimum
    # the self-motion at the touch: |qd - J+ J qd| recomputed from the contact Jacobian
    J = robot.contact_jacobian(run.q[touch], N)
    qd = run.qd[touch]
    assert d["self_motion_at_contact_rad_s"] == pytest.approx(np.linalg.norm(qd - J * (J @ qd) / (J @ J)), rel=1e-9)
    assert "posture_at_contact" not in d and "posture_fallback_fraction" not in d  # planner mode
    # the baseline at the given fixed speed: it hits near, never above, that speed, and later; the time
    # ratio from the phase arrays
    base = ideal.baseline.run
    b_touch = int(np.flatnonzero(base.z > 0.0)[0])
    assert d["baseline"]["speed_m_s"] == 0.3 and 0.9 * 0.3 < base.zd[b_touch] <= 0.3 * 1.005
    t_detect = [float(r.t[np.flatnonzero(r.phase == 1)[0]]) for r in (run, base)]
    assert d["contact_time_ratio"] == pytest.approx(t_detect[0] / t_detect[1], rel=1e-12)
    assert d["contact_time_ratio"] < 1.0  # knowing the material makes it faster
    json.dumps(d)  # plain data


def test_ideal_and_noisy_sensors_of_the_one_sensor_model(robot, ideal):
    from dataclasses import replace

    from impact.sim.sensors import SensorConfig

    # ideal: the force the controller saw at the start of each cycle is the true one then
    assert np.array_equal(ideal.run.f_meas, ideal.run.f_true)
    noisy = run_impact_experiment(robot, PlannedMaterial(DICE, None), replace(SETUP, baseline=False, seed=5)).run
    cfg = SensorConfig()
    assert cfg.force_rate_hz == 500.0  # the force sensor beside the 1 kHz loop: a fresh sample every other cycle
    m = len(noisy.f_meas) // 2 * 2
    fresh, held = noisy.f_meas[0:m:2], noisy.f_meas[1:m:2]
    assert np.array_equal(held, fresh)  # held between samples
    err = fresh - noisy.f_true[0:m:2]
    assert np.std(err) == pytest.approx(cfg.force_noise_n, rel=0.25) and abs(np.mean(err)) < 0.1
    # with encoder, velocity and force noise the contact is still detected within 10 ms of the ideal run
    assert noisy.contact_time == pytest.approx(ideal.run.contact_time, abs=0.01)


def test_material_entry_and_material_are_one_concept():
    from impact.tables.grid import MaterialEntry

    entry = MaterialEntry.of(DICE, source="dice.toml")
    assert entry.material == DICE and entry.label == "dice" and entry.source == "dice.toml"
    stored = json.loads(json.dumps(asdict(entry)))  # as a table's spec stores it (intervals as lists)
    assert isinstance(stored["stiffness_ci95"], list)
    assert MaterialEntry.from_dict(stored) == entry
