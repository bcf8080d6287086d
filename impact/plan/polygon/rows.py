"""The limits of eq. 12 as half-planes over ``x = (zdd, f)`` (the input of both polygon constructions).

With ``N qdd = qdd0`` and ``J qdd - zdd = -Jdot qd``, ``qdd = qdd0 + pinv(J) (zdd - Jdot qd)``
exactly, so every joint acceleration and torque limit is one half-plane in ``(zdd, f)``.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np

from impact.plan.binding import Binding, encode
from impact.plan.polygon.shape import JointRows

_ACC, _TAU = int(Binding.ACCELERATION), int(Binding.TORQUE)


def joint_rows(J: np.ndarray, M: np.ndarray, h: np.ndarray, jdot_qd: float, qdd_max: np.ndarray,
               tau_max: np.ndarray, qdd0: np.ndarray | None = None, f_max: float | None = None,
               zdd_abs_max: float | None = None) -> JointRows:
    """Every limit of eq. 12 written in ``(zdd, f)`` with ``qdd = qdd0 + pinv(J)(zdd - Jdot qd)``.

    Rows, per joint ``j``: acceleration ``+-c_j zdd <= qdd_max_j -+ (qdd0_j - c_j Jdot qd)``;
    torque ``+-(Mc_j zdd + J_j f) <= tau_max_j -+ (h_j + (M qdd0)_j - Mc_j Jdot qd)``; then
    ``f >= 0``, optionally ``f <= f_max`` and ``|zdd - Jdot qd| <= zdd_abs_max`` (Cartesian).
    """
    n = J.size
    c = J / float(J @ J)  # pinv(J) = dqdd / dzdd
    Mc = M @ c
    extra = (f_max is not None) + 2 * (zdd_abs_max is not None)
    if qdd0 is None and jdot_qd == 0.0:  # qdd = 0 and tau = h at zdd = 0, f = 0
        acc_lo = acc_hi = qdd_max
        tau_lo, tau_hi = tau_max - h, tau_max + h
    else:
        acc0 = -c * jdot_qd if qdd0 is None else qdd0 - c * jdot_qd  # qdd at zdd = 0
        tau0 = h + M @ acc0  # torque at zdd = 0, f = 0
        acc_lo, acc_hi = qdd_max - acc0, qdd_max + acc0
        tau_lo, tau_hi = tau_max - tau0, tau_max + tau0
    # the rows after the joints' (f >= 0, then optional f <= f_max and |zdd - Jdot qd| <= zdd_abs_max)
    tail_a, tail_b, tail_g = [0.0], [-1.0], [0.0]  # unilateral contact f >= 0
    if f_max is not None:
        tail_a += [0.0]
        tail_b += [1.0]
        tail_g += [float(f_max)]
    if zdd_abs_max is not None:
        tail_a += [1.0, -1.0]
        tail_b += [0.0, 0.0]
        tail_g += [zdd_abs_max + jdot_qd, zdd_abs_max - jdot_qd]
    # plain floats: on 4 n + 1 rows of two numbers, lists beat a dozen small array operations
    cl, Mcl, Jl = c.tolist(), Mc.tolist(), J.tolist()
    col_zdd = cl + [-x for x in cl] + Mcl + [-x for x in Mcl] + tail_a
    col_f = [0.0] * (2 * n) + Jl + [-x for x in Jl] + tail_b
    gl = acc_lo.tolist() + acc_hi.tolist() + tau_lo.tolist() + tau_hi.tolist() + tail_g
    codes = _row_codes(n, extra)
    G = np.ascontiguousarray(np.array((col_zdd, col_f)).T)
    # A joint that does not move with zdd or f (J_j = 0 and no inertial coupling) gives a row
    # 0 <= g_j: drop it when it holds; keep it (the set is empty) when it does not.
    norms = [abs(a) + abs(b) for a, b in zip(col_zdd, col_f)]
    small = 1e-12 * max(norms)
    if min(norms) > small:
        return JointRows(G, np.array(gl), codes, (list(zip(col_zdd, col_f)), gl, codes.tolist()))
    keep = np.array([nm > small or gi < 0 for nm, gi in zip(norms, gl)])
    g = np.array(gl)
    if keep.all():
        return JointRows(G, g, codes)
    return JointRows(G[keep], g[keep], codes[keep])


@lru_cache(maxsize=16)
def _row_codes(n: int, extra: int) -> np.ndarray:
    """The limit codes of :func:`joint_rows`' rows (read-only, shared)."""
    j = np.arange(n)
    parts: list[np.ndarray] = [_ACC * 1000 + 2 * (j + 1) + 1, _ACC * 1000 + 2 * (j + 1), _TAU * 1000 + 2 * (j + 1) + 1,
                               _TAU * 1000 + 2 * (j + 1), np.array([encode(Binding.CONTACT, -1, -1)])]
    if extra & 1:
        parts.append(np.array([encode(Binding.FORCE, -1, 1)]))
    if extra & 2:
        parts.append(np.array([encode(Binding.CARTESIAN, -1, 1), encode(Binding.CARTESIAN, -1, -1)]))
    codes = np.concatenate(parts).astype(np.int64)
    codes.setflags(write=False)
    return codes


def row_scale(rows: JointRows) -> np.ndarray:
    """Axis scales (m/s^2, N) from the rows alone: the tightest single-row bounds on |zdd| and on f."""
    G, g = rows.G, rows.g
    out = np.ones(2)
    for axis in (0, 1):
        with np.errstate(divide="ignore", invalid="ignore"):
            vals = np.abs(g / G[:, axis])
        vals = vals[np.isfinite(vals) & (vals > 1e-9)]
        if vals.size:
            out[axis] = float(np.min(vals))
    return out
