"""Fit maths: eq. 18 against an independent solver, RLS (eqs. 20-22) against batch at every
step, onset intercepts, standard errors against Monte Carlo, identifiability warnings."""
from __future__ import annotations

import numpy as np
import pytest

from impact.identify import fit as F


def _data(rng, n=400, k=1500.0, d=25.0, noise=0.2, offsets=None):
    t = np.linspace(0, 1, n)
    z = 0.01 * (1 - np.cos(2 * np.pi * 3 * t)) / 2 + 0.002 * rng.random(n)
    zd = np.gradient(z, t) + 0.01 * rng.standard_normal(n)
    f = k * z + d * zd + noise * rng.standard_normal(n)
    return z, zd, f


def test_batch_matches_lstsq_and_regularised_normal_equations():
    rng = np.random.default_rng(0)
    z, zd, f = _data(rng)
    theta = F.batch_fit(z, zd, f, regularization=0.0)
    ref = np.linalg.lstsq(np.stack([z, zd], 1), f, rcond=None)[0]
    np.testing.assert_allclose(theta, ref, rtol=1e-10)
    lam = 0.5
    S = np.stack([z, zd])
    ridge = np.linalg.solve(S @ S.T + lam * np.eye(2), S @ f)  # (S S^T + lam I)^-1 S F^T
    np.testing.assert_allclose(F.batch_fit(z, zd, f, lam), ridge, rtol=1e-12)
    assert abs(F.batch_fit(z, zd, f, lam)[0] - theta[0]) > 1.0  # a visible pull towards zero


@pytest.mark.parametrize("lam", [1e-6, 1e-3])
def test_rls_equals_batch_at_every_step(lam):
    rng = np.random.default_rng(1)
    z, zd, f = _data(rng, n=300)
    one = F.RecursiveLeastSquares(lam)
    steps = np.array([one.update(a, b, c) for a, b, c in zip(z, zd, f)])
    many = F.RecursiveLeastSquares(lam).update_many(z, zd, f, chunk=37)  # chunk boundaries inside the data
    batch = np.array([F.batch_fit(z[: i + 1], zd[: i + 1], f[: i + 1], lam) for i in range(len(z))])
    scale = np.abs(batch).max(axis=0)
    assert np.max(np.abs(steps - batch) / scale) < 1e-9
    assert np.max(np.abs(many - batch) / scale) < 1e-9
    assert one.count == len(z) and one.SS.shape == (2, 2)  # constant memory: two small sums


def test_onset_corrections_recover_segment_offsets():
    rng = np.random.default_rng(2)
    parts, groups, truth_c = [], [], [0.8, -0.3, 1.5]
    for j, c in enumerate(truth_c):
        z, zd, f = _data(rng, n=200, noise=0.01)
        parts.append((z, zd, f + c))
        groups.append(np.full(200, j))
    z, zd, f = (np.concatenate([p[i] for p in parts]) for i in range(3))
    g = np.concatenate(groups)
    theta, c = F.onset_corrections(z, zd, f, g, 3)
    # independent: the full design with one-hot intercepts
    X = np.column_stack([z, zd, *(g == j for j in range(3))]).astype(float)
    ref = np.linalg.lstsq(X, f, rcond=None)[0]
    np.testing.assert_allclose(theta, ref[:2], rtol=1e-9)
    np.testing.assert_allclose(c, ref[2:], atol=1e-9)
    np.testing.assert_allclose(c, truth_c, atol=0.01)


def test_standard_errors_match_monte_carlo_and_intervals_cover():
    rng = np.random.default_rng(3)
    z, zd, _ = _data(rng, n=300)
    g = np.zeros(len(z), dtype=int)
    ks, ds, cover = [], [], 0
    reps = 300
    se = None
    for _ in range(reps):
        f = 1500 * z + 25 * zd + 0.5 * rng.standard_normal(len(z)) + 0.7
        theta, c = F.onset_corrections(z, zd, f, g, 1)
        s = F.fit_statistics(z + c[g] / theta[0], zd, f, theta, g, 1)
        ks.append(theta[0])
        ds.append(theta[1])
        se = (s.stiffness_se, s.damping_se)
        cover += s.stiffness_ci95[0] <= 1500 <= s.stiffness_ci95[1]
    assert se is not None
    assert np.std(ks) == pytest.approx(se[0], rel=0.2)
    assert np.std(ds) == pytest.approx(se[1], rel=0.2)
    assert 0.9 <= cover / reps <= 0.99


def test_no_velocity_excitation_warns_damping_unidentifiable():
    rng = np.random.default_rng(4)
    z = np.linspace(0.0, 0.01, 200)
    zd = np.full(200, 1e-5) + 1e-6 * rng.standard_normal(200)  # quasi-static
    f = 1000 * z + 20 * zd + 0.1 * rng.standard_normal(200)
    theta = F.batch_fit(z, zd, f, 0.0)
    s = F.fit_statistics(z, zd, f, theta, np.zeros(200, dtype=int), 1, onset_estimated=False)
    assert any("damping is poorly identified" in w for w in s.warnings)
    assert s.condition_number > 1.0


def test_poor_model_fit_is_reported():
    rng = np.random.default_rng(5)
    z, zd, _ = _data(rng)
    f = 3e6 * z**2 * np.sign(zd) + 2.0 * rng.standard_normal(len(z))  # not Kelvin-Voigt
    theta = F.batch_fit(z, zd, f, 0.0)
    s = F.fit_statistics(z, zd, f, theta, np.zeros(len(z), dtype=int), 1)
    assert s.r2 < 0.9
    assert any("explains only" in w for w in s.warnings)
