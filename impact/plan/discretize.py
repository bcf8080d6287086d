"""Exact zero-order-hold discretisation of the contact dynamics (paper eqs. 4-6 and appendix).

Continuous model (``shared/spec/model.md``): ``s = [z, zd]``,
``sdot = A_c s + B_c u`` with ``A_c = [[0, 1], [-k/m, -d/m]]``, ``B_c = [0, 1]^T``.
Holding ``u`` constant over a sample of length ``dt`` gives ``s_{i+1} = A s_i + B u_i``
exactly, with ``[A B; 0 1] = expm([A_c B_c; 0 0] dt)``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm


@dataclass(frozen=True)
class DiscreteModel:
    """``s_{i+1} = A s_i + B u_i`` and the discrete acceleration ``zdd_i = C s_i + D u_i``."""

    A: np.ndarray  # (2, 2)
    B: np.ndarray  # (2,)
    C: np.ndarray  # (2,), 1/s^2 and 1/s
    D: float
    dt: float  # s


def continuous_matrices(stiffness: float, damping: float, mass: float) -> tuple[np.ndarray, np.ndarray]:
    """``A_c``, ``B_c`` of eq. 4 with the spec's signs (k, d >= 0 push back)."""
    A_c = np.array([[0.0, 1.0], [-stiffness / mass, -damping / mass]])
    B_c = np.array([0.0, 1.0])
    return A_c, B_c


def zoh(stiffness: float, damping: float, mass: float, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """State-transition ``Phi(tau)`` and input map ``Gamma(tau)`` of a hold of length ``tau`` (s)."""
    A_c, B_c = continuous_matrices(stiffness, damping, mass)
    aug = np.zeros((3, 3))
    aug[:2, :2] = A_c
    aug[:2, 2] = B_c
    E = expm(aug * tau)
    return E[:2, :2].copy(), E[:2, 2].copy()


def discretize(stiffness: float, damping: float, mass: float, dt: float) -> DiscreteModel:
    """Exact ZOH model of eq. 5 and the ``C``, ``D`` of eq. 6 (appendix)."""
    A, B = zoh(stiffness, damping, mass, dt)
    C = np.array([A[1, 0], A[1, 1] - 1.0]) / dt  # appendix: [a21, a22 - 1] / dt
    D = float(B[1] / dt)  # appendix: b2 / dt
    return DiscreteModel(A=A, B=B, C=C, D=D, dt=dt)
