"""Plant and contact: force law, dynamics, integration, clipping, energy, unilateral contact."""
from __future__ import annotations

import numpy as np
import pytest

from impact.errors import InputError
from impact.robot import READY_POSE
from impact.sim.contact import KelvinVoigtBlock
from impact.sim.controllers import GravityCompensation
from impact.sim.plant import Plant

N_DOWN = np.array([0.0, 0.0, -1.0])


def test_block_force_law_is_unilateral_kelvin_voigt():
    rng = np.random.default_rng(3)
    block = KelvinVoigtBlock(1200.0, 25.0, surface=np.array([0.4, 0.1, 0.2]), normal=np.array([0.0, 0.0, -2.0]))
    assert np.allclose(block.normal, N_DOWN)  # normalised
    for _ in range(500):
        p = block.surface + rng.uniform(-0.05, 0.05, 3)
        v = rng.uniform(-1.0, 1.0, 3)
        c = block.evaluate(p, v)
        z = 0.2 - p[2]  # depth below the surface plane, by hand
        zd = -v[2]
        assert c.z == pytest.approx(z, abs=1e-15) and c.zd == pytest.approx(zd, abs=1e-15)
        expected = max(0.0, 1200.0 * z + 25.0 * zd) if z > 0 else 0.0
        assert c.f == pytest.approx(expected, rel=1e-12, abs=1e-12)
        assert c.f >= 0.0
        assert np.allclose(c.force, [0.0, 0.0, c.f])  # -f n: pushes the tool up


@pytest.mark.parametrize("k, d", [(0.0, 1.0), (-5.0, 1.0), (100.0, -1.0), (np.nan, 1.0)])
def test_block_rejects_bad_materials(k, d):
    with pytest.raises(InputError):
        KelvinVoigtBlock(k, d)


def _plant_in_contact(robot, k=1000.0, d=20.0, depth=0.01, **kw):
    p0 = robot.tool_position(READY_POSE)
    block = KelvinVoigtBlock(k, d, surface=p0 - depth * N_DOWN, normal=N_DOWN)  # tool already 1 cm inside
    return Plant(robot, block, READY_POSE, qd0=0.05 * np.ones(7), **kw), block


def test_step_uses_aba_with_the_contact_force_and_symplectic_euler(robot):
    plant, block = _plant_in_contact(robot)
    q0, qd0 = plant.q, plant.qd
    tau = robot.gravity(q0) + np.array([1.0, -2.0, 0.5, 1.0, 0.2, -0.1, 0.05])
    r = plant.step(tau)
    # Independent contact: tool position and velocity from the RobotModel (FK and J_p qd).
    p = robot.tool_position(q0)
    v = robot.translational_jacobian(q0) @ qd0
    z, zd = block.normal @ (p - block.surface), block.normal @ v
    assert r.contact.z == pytest.approx(z, abs=1e-12)
    assert r.contact.zd == pytest.approx(zd, abs=1e-12)
    assert r.contact.f == pytest.approx(1000.0 * z + 20.0 * zd, rel=1e-10)
    assert r.contact.f > 0
    qdd = robot.forward_dynamics(q0, qd0, tau, -r.contact.f * block.normal)
    assert np.allclose(r.qdd, qdd, atol=1e-10)
    # M qdd + h = tau - J^T f (spec), checked with the mass matrix and bias of the model.
    J = robot.contact_jacobian(q0, block.normal)
    lhs = robot.mass_matrix(q0) @ r.qdd + robot.bias(q0, qd0)
    assert np.allclose(lhs, tau - J * r.contact.f, atol=1e-8)
    # Velocity first, then position with the new velocity.
    assert np.allclose(plant.qd, qd0 + 1e-3 * qdd, atol=1e-12)
    assert np.allclose(plant.q, q0 + 1e-3 * plant.qd, atol=1e-12)
    assert plant.t == pytest.approx(1e-3)
    assert r.t == 0.0


def test_torque_clipping_and_saturation_counter(robot):
    plant, _ = _plant_in_contact(robot)
    tau = robot.gravity(plant.q)
    tau[0], tau[5] = 200.0, -30.0  # beyond 87 and 12 N m
    q0, qd0 = plant.q, plant.qd
    r = plant.step(tau)
    assert r.tau_applied[0] == 87.0 and r.tau_applied[5] == -12.0
    assert np.array_equal(r.saturated, [True, False, False, False, False, True, False])
    assert np.allclose(r.qdd, robot.forward_dynamics(q0, qd0, r.tau_applied, r.contact.force), atol=1e-10)
    plant.step(tau)
    assert plant.saturation_count.tolist() == [2, 0, 0, 0, 0, 2, 0]
    with pytest.raises(InputError):
        plant.step(np.full(7, np.nan))
    with pytest.raises(InputError):
        plant.step(np.zeros(6))


def _bounce(robot, damping: float, substeps: int = 10, v0: float = 0.3):
    """No torque but the plant's own gravity compensation; the tool starts 5 mm above the block at v0."""
    q0 = READY_POSE
    p0 = robot.tool_position(q0)
    block = KelvinVoigtBlock(2000.0, damping, surface=p0 + 0.005 * N_DOWN, normal=N_DOWN)
    qd0 = np.linalg.pinv(robot.translational_jacobian(q0)) @ (v0 * N_DOWN)
    plant = Plant(robot, block, q0, qd0=qd0, substeps=substeps, gravity_compensation=True)
    energies, fs, zs, dissipated = [], [], [], [0.0]
    for _ in range(400):
        c = plant.contact()
        energies.append(plant.kinetic_energy() + block.stored_energy(c.z))
        r = plant.step(np.zeros(7))
        fs.append(r.contact.f)
        zs.append(r.contact.z)
        # Power of the material on the robot minus the rate of stored energy: -zd f - k z zd (inside).
        inside = r.contact.z > 0
        power = -r.contact.zd * r.contact.f - (block.stiffness * r.contact.z * r.contact.zd if inside else 0.0)
        dissipated.append(dissipated[-1] - power * plant.dt)
    c = plant.contact()
    energies.append(plant.kinetic_energy() + block.stored_energy(c.z))
    return np.array(energies), np.array(fs), np.array(zs), np.array(dissipated), plant


def test_energy_never_increases_over_a_damped_bounce(robot):
    E, f, z, dissipated, plant = _bounce(robot, damping=15.0)
    assert z.max() > 0.005 and f.max() > 10.0  # a real bounce
    assert np.all(np.diff(E) <= 1e-5 * E[0])  # never increases (round-off of the integrator allowed)
    lost = E[0] - E[-1]
    assert lost > 0.05 * E[0]  # strictly decreases with damping
    # The energy lost equals the work dissipated in the material, integrated independently.
    assert lost == pytest.approx(dissipated[-1], rel=0.03)


def test_energy_is_conserved_without_damping_and_contact_ends(robot):
    E, f, z, _, plant = _bounce(robot, damping=0.0)
    assert f.max() > 10.0
    assert abs(E[-1] - E[0]) < 1e-3 * E[0]
    assert np.all(np.diff(E) <= 1e-4 * E[0])
    # Unilateral: never a pulling force; once the tool is out, no force, and it flies away.
    assert np.all(f >= 0.0)
    assert np.all(f[z <= 0] == 0.0)
    last_contact = np.flatnonzero(z > 0).max()
    assert last_contact < len(z) - 50
    assert plant.contact().z < 0 and plant.contact().zd < 0  # leaving the material


def test_gravity_compensation_by_the_plant_equals_commanding_gravity(robot):
    """Without substeps, the plant's own g(q) equals a controller that commands g(q) (ZOH)."""
    plant_a, _ = _plant_in_contact(robot, gravity_compensation=True)
    plant_b, _ = _plant_in_contact(robot)
    ctrl = GravityCompensation(robot)
    for _ in range(50):
        ra = plant_a.step(np.full(7, 0.3))
        rb = plant_b.step(ctrl.torque(plant_b.q) + 0.3)
        assert np.allclose(ra.tau_applied, rb.tau_applied, atol=1e-12)
    assert np.allclose(plant_a.q, plant_b.q, atol=1e-12) and np.allclose(plant_a.qd, plant_b.qd, atol=1e-10)


def test_damped_contact_ends_before_the_surface_is_reached(robot):
    """With damping, k z + d zd turns negative before z = 0 on the way out: the force is clipped to zero."""
    _, f, z, _, _ = _bounce(robot, damping=60.0)
    released = (z > 0) & (f == 0.0)
    assert released.any()
