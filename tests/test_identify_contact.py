"""Contact detection: bias, segments, onset, normal and sign, against constructed signals."""
from __future__ import annotations

import numpy as np
import pytest

from impact.errors import FitError
from impact.identify import contact as C


def test_bias_from_free_motion_ignores_contacts():
    rng = np.random.default_rng(0)
    n = 3000
    F = np.array([0.5, -0.3, 1.2]) + 0.2 * rng.standard_normal((n, 3))
    F[1000:1500, 2] += np.linspace(0, 40, 500)  # a contact
    F[2000:2300, 2] += 15.0
    b = C.estimate_bias(F, threshold=2.0)
    np.testing.assert_allclose(b.force, [0.5, -0.3, 1.2], atol=0.03)
    np.testing.assert_allclose(b.noise_std, 0.2, rtol=0.15)
    assert b.samples < n - 800


def test_bias_fails_clearly_when_never_free():
    F = np.column_stack([np.zeros(500), np.zeros(500), np.linspace(0, 50, 500)])
    with pytest.raises(FitError, match="free-motion"):
        C.estimate_bias(F, threshold=2.0)


def test_segments_merge_short_dips_and_split_at_gaps():
    mask = np.zeros(100, dtype=bool)
    mask[10:20] = True
    mask[22:30] = True  # a 2-sample dip: same contact
    mask[50:70] = True
    runs = C.segments(mask, breaks=np.array([60]), merge=3)
    assert runs == [(10, 30), (50, 60), (60, 70)]


def test_onset_extension_goes_back_to_the_free_level():
    k, dt, v = 1000.0, 1e-3, 0.05  # slow penetration: f grows k v per second
    t = np.arange(200) * dt
    z = np.clip(v * (t - 0.05), 0, None)
    f = k * z
    first = int(np.flatnonzero(f > 2.0)[0])
    a, b = C.extend_to_level(f, first, 200, level=0.1, lo=0, hi=200)
    assert f[a - 1] <= 0.1 < f[a]
    assert z[first] == pytest.approx(2.0 / k, abs=v * dt)  # what the threshold alone would miss
    assert z[a] < 0.1 / k + v * dt


def test_normal_from_motion_and_force_and_sign():
    rng = np.random.default_rng(1)
    n_true = np.array([0.2, -0.1, -1.0])
    n_true /= np.linalg.norm(n_true)
    depth = 0.02 * np.sin(np.linspace(0, np.pi, 300))
    disp = depth[:, None] * n_true + 1e-5 * rng.standard_normal((300, 3))
    force_on_robot = -(1000 * depth)[:, None] * n_true + 0.1 * rng.standard_normal((300, 3))
    n_motion, share = C.estimate_normal(disp, np.linalg.norm(force_on_robot, axis=1))
    assert n_motion @ n_true > 0.9999 and share > 0.99
    n_force = C.normal_from_force(force_on_robot, disp)
    assert n_force @ n_true > 0.9999
    assert C.detect_sign(force_on_robot @ n_true) == -1
    assert C.detect_sign(-force_on_robot @ n_true) == 1


def test_normal_needs_motion():
    with pytest.raises(FitError, match="--normal"):
        C.estimate_normal(np.zeros((50, 3)), np.ones(50))
