"""Contact-space velocity bounds (paper eqs. 10-11).

``zd_min/max = min/max J qd`` subject to ``N qd = qd0`` and the joint velocity
limits, with ``N = I - pinv(J) J``. Because ``N`` is the orthogonal projector onto
the null space of the 1 x n row ``J``, the equality fixes every component of
``qd`` except the one along ``pinv(J)``: ``qd = qd0 + pinv(J) zd`` (``qd0`` must lie
in that null space). The LP is then one-dimensional and has an exact closed form;
:func:`velocity_bounds_lp` solves the LP as written, to check it.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import linprog

from impact.errors import PlanError


def pinv_row(J: np.ndarray) -> np.ndarray:
    """``pinv(J) = J^T / (J J^T)`` of a 1 x n row (returned flat)."""
    return J / float(J @ J)


def nullspace_projector(J: np.ndarray) -> np.ndarray:
    """``N = I - pinv(J) J`` (eq. 7)."""
    return np.eye(J.size) - np.outer(pinv_row(J), J)


def consistent_reference(J: np.ndarray, ref: np.ndarray | None, what: str) -> np.ndarray:
    """A self-motion reference that ``N x = ref`` can meet: it must lie in the null space of ``J``."""
    if ref is None:
        return np.zeros(J.size)
    ref = np.asarray(ref, dtype=float).reshape(J.size)
    along = float(J @ ref) / float(np.linalg.norm(J))
    if abs(along) > 1e-9 * max(1.0, float(np.linalg.norm(ref))):
        raise PlanError(
            f"{what} has a component {along:.3g} along the contact direction; N {what} = {what} needs it in the null "
            "space of J (project it with N first)"
        )
    return ref


def interval_bounds(J: np.ndarray, qd_max: np.ndarray, qd0: np.ndarray | None = None,
                    qd_min: np.ndarray | None = None) -> tuple[float, float, int, int]:
    """Exact ``(zd_min, zd_max)`` of eq. 10 and the joints whose limits set them.

    Each joint gives ``qd_min_j <= qd0_j + pinv(J)_j zd <= qd_max_j``: an interval for ``zd``.
    With ``qd0 = 0`` this is the closed form ``zd_max = min_j qd_max_j |J J^T / J_j|``.
    """
    if qd0 is None and qd_min is None:  # closed form, qd = pinv(J) zd (plain floats: n is 7)
        JJ = float(J @ J)
        ratio = [qm * JJ / max(abs(jj), 1e-300) for qm, jj in zip(qd_max.tolist(), J.tolist())]
        j = min(range(len(ratio)), key=ratio.__getitem__)  # the first smallest, as np.argmin
        return -ratio[j], ratio[j], j, j
    qd0 = np.zeros(J.size) if qd0 is None else qd0
    qd_min = -qd_max if qd_min is None else qd_min
    c = pinv_row(J)
    active = np.abs(c) > 1e-12 * np.max(np.abs(c))
    lo_j = np.full(J.size, -np.inf)
    hi_j = np.full(J.size, np.inf)
    upper = (qd_max - qd0)[active] / c[active]
    lower = (qd_min - qd0)[active] / c[active]
    pos = c[active] > 0
    hi_j[active] = np.where(pos, upper, lower)
    lo_j[active] = np.where(pos, lower, upper)
    # Joints that do not move with zd must already satisfy their limits through qd0.
    if np.any((qd0[~active] > qd_max[~active]) | (qd0[~active] < qd_min[~active])):
        return np.nan, np.nan, -1, -1
    j_hi, j_lo = int(np.argmin(hi_j)), int(np.argmax(lo_j))
    return float(lo_j[j_lo]), float(hi_j[j_hi]), j_lo, j_hi


def velocity_bounds_closed_form(J: np.ndarray, qd_max: np.ndarray) -> tuple[float, float]:
    """Closed form for ``qd0 = 0`` (``qd = pinv(J) zd``): ``zd_max = min_j qd_max_j (J J^T) / |J_j|``."""
    JJ = float(J @ J)
    nz = np.abs(J) > 0
    zd_max = float(np.min(qd_max[nz] * JJ / np.abs(J[nz])))
    return -zd_max, zd_max


def velocity_bounds_lp(J: np.ndarray, qd_max: np.ndarray, qd0: np.ndarray | None = None) -> tuple[float, float]:
    """Eq. 10 as an LP over ``qd`` (HiGHS): min and max of ``J qd`` s.t. ``N qd = qd0``, ``|qd| <= qd_max``."""
    n = J.size
    qd0 = np.zeros(n) if qd0 is None else qd0
    N = nullspace_projector(J)
    bounds = list(zip(-qd_max, qd_max))
    out = []
    for sign in (1.0, -1.0):
        res = linprog(sign * J, A_eq=N, b_eq=qd0, bounds=bounds, method="highs")
        if res.status != 0:
            raise PlanError(f"velocity-bound LP failed: {res.message}")
        out.append(float(J @ res.x))
    return out[0], out[1]
