"""Posture certification: a table's value holds for every posture within a recorded tolerance.

A table answers for one posture per configuration point: the IK solution of a
position table, ``q_ref`` with the axis joints set in a joint table. A robot at
the same point in another posture has another effective mass and other limits,
so the build certifies a joint-space tolerance ``r`` (rad, spec key
``configuration.posture_tolerance``) around those postures, and a
posture-checked lookup refuses a measured configuration outside it.

Certification (per solved sample of the refined lattice, before the cell rule
of :mod:`impact.tables.conservative`):

* the *free joints* are the joints the posture may differ in: all joints, in
  both modes. In a joint table the axis joints are perturbed too, so that a
  measured angle of an axis joint may differ from the query's coordinate by the
  tolerance (the check compares it with the interpolated node coordinate, which
  is the coordinate itself), and the fixed joints are checked against ``q_ref``;
* the planner is solved at the sample posture ``q0`` (``f0``) and at
  ``q0 +- r e_j`` for every free joint ``j`` (clipped to the joint limits:
  a posture beyond a limit cannot occur);
* the sample's certified value takes the first-order drop over the box
  ``|q - q0|_inf <= r`` (the sum of each joint's worse one-sided change) twice::

      v_cert = max(0, f0 + 2 sum_j min(0, f(q0 + r e_j) - f0, f(q0 - r e_j) - f0))

  The first-order drop alone is exact only where ``v_max`` is linear in ``q``
  over the box, and it is not a bound: on 40 random Panda postures and
  materials (r = 0.02 rad), the smallest planner optimum found at box corners
  and random interior postures fell below ``f0 + drop`` in 22 cases, by up to
  1.26 times the first-order drop (the cross terms of the joints'
  curvature). The factor ``DROP_ALLOWANCE`` = 2 covers that with room;
  ``tests/test_posture_certificate.py`` checks it against the planner at
  corners and random postures of the box, and that factor 1 fails there.
  A perturbed solve that fails counts as 0 (so ``v_cert = 0``).

The cell rule then takes the minimum of ``v_cert`` over each cell's samples, so
the lookup is below the certified value of every sample of its cell. The
runtime compares the measured angles with the node postures interpolated at the
query (float32 channels ``q_node_<i>``, multilinear like ``v_safe``). The
interpolated posture differs from the true node posture by an interpolation
error ``e`` that the build measures at the solved sub-samples (position
tables; 0 in a joint table, whose node postures are constant) and subtracts:
the recorded tolerance is ``max(0, r - e - ROUNDING_SLACK)``, so that a
measured posture accepted by the check lies within ``r`` of the posture the
build solved. It is stored per node in the float32 channel
``posture_tolerance``, and a lookup uses the smallest over its cell's corners.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

DROP_ALLOWANCE = 2.0  # the first-order drop over the box, counted this many times (see the module text)
ROUNDING_SLACK = 1e-6  # rad: float32 rounding of the stored postures (< 4.8e-7 rad for |q| < 8 rad) and more
CERTIFICATION_RULE = (
    "v_cert(sample) = max(0, f0 + 2 sum_j min(0, f(q0 + r e_j) - f0, f(q0 - r e_j) - f0)) over the free joints j "
    "(perturbations clipped to the joint limits, failed solves count as 0), before the cell rule; recorded "
    "tolerance = max(0, r - e - 1e-6 rad) with e the measured interpolation error of the node postures"
)


def free_joints(mode: str, joint_names: Sequence[str], axis_names: Sequence[str]) -> tuple[int, ...]:
    """Indices (robot order) of the joints a posture may differ in and the lookup checks: all of them.

    (``mode`` and ``axis_names`` are kept for the record: a joint table's axis joints are checked too,
    against their node coordinates, so a query whose coordinates disagree with the measured angles is refused.)
    """
    del mode, axis_names
    return tuple(range(len(joint_names)))


def perturbed_postures(q0: np.ndarray, joints: Sequence[int], radius: float, q_min: np.ndarray,
                       q_max: np.ndarray) -> list[np.ndarray]:
    """``[q0, q0 + r e_j, q0 - r e_j, ...]`` for the free joints, clipped to the joint limits (none when r = 0)."""
    out = [np.array(q0, dtype=float)]
    if radius <= 0.0:
        return out
    for j in joints:
        for sign in (1.0, -1.0):
            q = np.array(q0, dtype=float)
            q[j] = min(max(q[j] + sign * radius, float(q_min[j])), float(q_max[j]))
            out.append(q)
    return out


def first_order_box_minimum(f0: float, perturbed: Sequence[float], allowance: float = DROP_ALLOWANCE) -> float:
    """``max(0, f0 + allowance * sum_j min(0, f_j+ - f0, f_j- - f0))`` from values ordered as
    :func:`perturbed_postures` (``allowance`` 1: the plain first-order minimum)."""
    if len(perturbed) % 2:
        raise ValueError("perturbed values come in +/- pairs")
    drop = 0.0
    for k in range(0, len(perturbed), 2):
        drop += min(0.0, perturbed[k] - f0, perturbed[k + 1] - f0)
    return max(0.0, f0 + allowance * drop)


def interpolation_error(config_q: np.ndarray, solved: np.ndarray, joints: Sequence[int]) -> float:
    """Largest ``|q(point) - multilinear interpolation of its cell's node postures|`` (rad) over solved points.

    ``config_q`` has shape ``refined config shape + (nq,)`` (NaN where unreachable or not solved);
    ``solved`` marks the points computed. Points on the node lattice and points whose cell has an
    unreachable node are skipped (such a cell's lookups are refused anyway).
    """
    shape = config_q.shape[:-1]
    idx = np.argwhere(solved)
    worst = 0.0
    cols = list(joints)
    if not cols:
        return 0.0
    for p in idx:
        odd = p % 2
        if not odd.any():
            continue
        lower = p // 2 * 2
        corners = []
        for b in range(2 ** int(odd.sum())):
            c = lower.copy()
            bit = 0
            for a in range(len(shape)):
                if odd[a]:
                    c[a] += 2 * ((b >> bit) & 1)
                    bit += 1
            corners.append(config_q[tuple(c)][cols])
        corners_arr = np.array(corners)
        value = config_q[tuple(p)][cols]
        if not (np.all(np.isfinite(corners_arr)) and np.all(np.isfinite(value))):
            continue
        worst = max(worst, float(np.max(np.abs(value - corners_arr.mean(axis=0)))))
    return worst


def recorded_tolerance(radius: float, error: float) -> float:
    """The tolerance a runtime may accept (rad): the certified radius less the interpolation error and rounding."""
    return max(0.0, float(radius) - float(error) - ROUNDING_SLACK) if radius > 0 else 0.0
