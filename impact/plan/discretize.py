"""Exact zero-order-hold discretisation of the contact dynamics (paper eqs. 4-6 and appendix).

Continuous model (``shared/spec/model.md``): ``s = [z, zd]``,
``sdot = A_c s + B_c u`` with ``A_c = [[0, 1], [-k/m, -d/m]]``, ``B_c = [0, 1]^T``.
Holding ``u`` constant over a sample of length ``dt`` gives ``s_{i+1} = A s_i + B u_i``
exactly, with ``[A B; 0 1] = expm([A_c B_c; 0 0] dt)``.
"""
from __future__ import annotations

from dataclasses import dataclass

import math

import numpy as np


@dataclass(frozen=True)
class DiscreteModel:
    """``s_{i+1} = A s_i + B u_i`` and the discrete acceleration ``zdd_i = C s_i + D u_i``."""

    A: np.ndarray  # (2, 2)
    B: np.ndarray  # (2,)
    C: np.ndarray  # (2,), 1/s^2 and 1/s
    D: float
    dt: float  # s


def expm_small(M: np.ndarray) -> np.ndarray:
    """Matrix exponential of a small matrix: scaling and squaring around a Taylor series.

    The argument is scaled by ``2^-s`` to norm <= 1/4, where 14 Taylor terms (Horner form)
    leave a remainder below 1e-18 relative; ``s`` squarings undo the scaling. (Tests compare it
    with scipy.linalg.expm; scipy's is much slower on a 3 x 3 matrix.)
    """
    norm = float(np.max(np.sum(np.abs(M), axis=1)))
    s = max(0, int(np.ceil(np.log2(norm / 0.25)))) if norm > 0.25 else 0
    A = M / (2.0**s)
    I = np.eye(M.shape[0])
    E = I + A / 14.0
    for j in range(13, 0, -1):
        E = I + (A @ E) / j
    for _ in range(s):
        E = E @ E
    return E


def continuous_matrices(stiffness: float, damping: float, mass: float) -> tuple[np.ndarray, np.ndarray]:
    """``A_c``, ``B_c`` of eq. 4 with the spec's signs (k, d >= 0 push back)."""
    A_c = np.array([[0.0, 1.0], [-stiffness / mass, -damping / mass]])
    B_c = np.array([0.0, 1.0])
    return A_c, B_c


def zoh(stiffness: float, damping: float, mass: float, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """State-transition ``Phi(tau)`` and input map ``Gamma(tau)`` of a hold of length ``tau`` (s).

    Closed form of the damped oscillator (``w2 = k/m``, ``c = d/m``, ``a = -c/2``,
    ``r^2 = c^2/4 - w2``): ``Phi = e^{a t} [C I + S (A_c - a I)]`` with ``C = cosh(r t)``,
    ``S = sinh(r t)/r`` (cos/sin when ``r^2 < 0``, series near 0); ``Gamma_2 = Phi_12`` and
    ``Gamma_1 = (1 - Phi_11)/w2`` because ``Phi' = A_c Phi``. When ``w2 t^2`` is tiny that
    difference cancels, and the augmented matrix exponential is used instead.
    """
    w2, c, t = stiffness / mass, damping / mass, tau
    if w2 * t * t < 1e-4:
        A_c, B_c = continuous_matrices(stiffness, damping, mass)
        aug = np.zeros((3, 3))
        aug[:2, :2] = A_c
        aug[:2, 2] = B_c
        E = expm_small(aug * tau)
        return E[:2, :2].copy(), E[:2, 2].copy()
    a = -0.5 * c
    disc = 0.25 * c * c - w2
    x = disc * t * t
    if abs(x) < 1e-6:
        C = 1.0 + x / 2.0 + x * x / 24.0
        S = t * (1.0 + x / 6.0 + x * x / 120.0)
    elif disc > 0:
        r = math.sqrt(disc)
        C, S = math.cosh(r * t), math.sinh(r * t) / r
    else:
        r = math.sqrt(-disc)
        C, S = math.cos(r * t), math.sin(r * t) / r
    e = math.exp(a * t)
    p11, p12, p21, p22 = e * (C - a * S), e * S, -w2 * e * S, e * (C + a * S)
    Phi = np.array([[p11, p12], [p21, p22]])
    Gamma = np.array([(1.0 - p11) / w2, p12])
    return Phi, Gamma


def discretize(stiffness: float, damping: float, mass: float, dt: float) -> DiscreteModel:
    """Exact ZOH model of eq. 5 and the ``C``, ``D`` of eq. 6 (appendix)."""
    A, B = zoh(stiffness, damping, mass, dt)
    C = np.array([A[1, 0], A[1, 1] - 1.0]) / dt  # appendix: [a21, a22 - 1] / dt
    D = float(B[1] / dt)  # appendix: b2 / dt
    return DiscreteModel(A=A, B=B, C=C, D=D, dt=dt)
