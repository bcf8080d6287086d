"""The simulated learning procedure: phases, impacts, ground truth, and identifiability of k and d."""
from __future__ import annotations

import numpy as np
import pytest

from impact.errors import InputError
from impact.sim.learning import PAPER_IMPACT_VELOCITIES, ProcedureConfig, reference_profile, simulate_learning
from impact.sim.pairs import FOAM, PAIRS, SUCTION, contact_pair, series
from impact.sim.sensors import SensorConfig


@pytest.fixture(scope="module")
def foam_log(robot):
    return simulate_learning(robot, FOAM, sensors=SensorConfig(force_bias_n=(0.3, -0.2, 0.9), seed=4))


def test_ground_truth_force_is_kelvin_voigt_in_contact_and_zero_outside(foam_log):
    tr = foam_log.trajectory
    k, d = FOAM.stiffness, FOAM.damping
    inside = tr.z > 0
    assert np.allclose(tr.f[inside], np.maximum(0.0, k * tr.z[inside] + d * tr.zd[inside]), rtol=1e-12, atol=1e-12)
    assert np.all(tr.f[~inside] == 0.0) and np.all(tr.f >= 0.0)
    n = np.asarray(foam_log.truth.normal)
    assert np.allclose(tr.force, -tr.f[:, None] * n[None, :])
    # Penetration recomputed from the logged ground-truth positions and the surface.
    assert np.allclose(tr.z, (tr.position - np.asarray(foam_log.truth.surface)) @ n, atol=1e-12)


def test_procedure_has_a_sinusoid_and_five_impacts_at_the_paper_velocities(foam_log):
    tr, truth = foam_log.trajectory, foam_log.truth
    assert set(np.unique(tr.phase)) == {0, 1, 2, 3, 4, 5, 6}
    assert truth.commanded_impact_velocities == PAPER_IMPACT_VELOCITIES
    assert len(truth.pre_impact_velocities) == 5
    assert np.allclose(truth.pre_impact_velocities, PAPER_IMPACT_VELOCITIES, rtol=0.1)
    for phase in range(1, 7):
        sel = tr.phase == phase
        assert tr.f[sel].max() > 10.0  # each phase presses into the material
    # Between impacts the tool leaves the material: contact ends.
    onsets = np.flatnonzero((tr.z[1:] > 0) & (tr.z[:-1] <= 0))
    assert len(onsets) >= 6
    assert truth.saturation_count == (0,) * 7
    assert truth.peak_penetration < FOAM.max_penetration


def test_k_and_d_are_identifiable_from_the_measured_streams(robot, foam_log):
    """Least squares on what a reader sees (noisy angles, velocities, biased force) gives back k and d."""
    j, w, truth = foam_log.joints, foam_log.wrench, foam_log.truth
    n = np.asarray(truth.normal)
    bias = np.asarray(truth.sensors.force_bias_n)
    # The wrench stream (500 Hz) shares every second joint sample time (no clock offset here).
    idx = np.searchsorted(j.log_time_ns, w.log_time_ns)
    assert np.array_equal(j.log_time_ns[idx], w.log_time_ns)
    q, qd = j.position[idx], j.velocity[idx]
    p = np.array([robot.tool_position(qi) for qi in q])
    zd = np.array([n @ robot.translational_jacobian(qi) @ qdi for qi, qdi in zip(q, qd)])
    f = -(w.force - bias) @ n
    contact = f > 2.0
    onset = p[np.argmax(contact)]  # surface from the first contact sample: z relative to it
    z = (p - onset) @ n
    S = np.stack([z[contact], zd[contact]], axis=1)
    (k, d), *_ = np.linalg.lstsq(S, f[contact], rcond=None)
    assert k == pytest.approx(FOAM.stiffness, rel=0.05)
    assert d == pytest.approx(FOAM.damping, rel=0.2)


def test_duration_and_repetitions(robot):
    cfg = ProcedureConfig(duration_s=1.5)
    s, sd, phase = reference_profile(cfg, 0.02)
    assert len(s) == 1500
    long = reference_profile(ProcedureConfig(repetitions=2), 0.02)[0]
    one = reference_profile(ProcedureConfig(), 0.02)[0]
    settle = int(round(ProcedureConfig().settle_s / 1e-3))
    assert len(long) - settle == 2 * (len(one) - settle)
    # The reference rate is the derivative of the reference (finite differences).
    assert np.allclose(np.gradient(s, 1e-3)[5:-5], sd[5:-5], atol=0.05)
    log = simulate_learning(robot, SUCTION, ProcedureConfig(duration_s=1.2))
    assert len(log.trajectory) == 1200 and log.truth.duration_s == pytest.approx(1.2)
    assert log.trajectory.f.max() > 5.0  # the sinusoid has begun


def test_pairs_and_bad_procedures():
    soft = PAIRS["soft-soft"]
    assert soft.stiffness == pytest.approx(series(1000.0, 4000.0)) == pytest.approx(800.0)
    assert soft.damping == pytest.approx(12.0)
    assert contact_pair("custom", 1500.0, 5.0).stiffness == 1500.0
    with pytest.raises(InputError):
        contact_pair("custom")
    with pytest.raises(InputError):
        contact_pair("jelly")
    with pytest.raises(InputError):
        contact_pair("foam", stiffness=10.0)
    with pytest.raises(InputError):
        ProcedureConfig(impact_velocities=(1.5,))  # run-up too short
    with pytest.raises(InputError):
        ProcedureConfig(duration_s=-1.0)
