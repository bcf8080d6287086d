"""Small-array kernels of the inverse kinematics: each speed tweak beside its plain numpy version.

The IK loop (:mod:`impact.robot.ik`) works on 3-vectors, 7-vectors and a 6 x 6
matrix, where numpy's per-call checks can cost more than the arithmetic. A tweak
is kept here only while ``bench/ik.py`` shows it saves at least 10 % of the IK
time; ``tests/test_robot_fastmath.py`` checks each against its plain version bit
for bit. Measured (bench/ik.py, numpy 2.4, per position the best of 9 rounds, the
sets interleaved): the cross product of two 3-vectors (about 14 calls per solve,
32 us -> 0.6 us each) saves 41 % of the IK time; the private
``numpy.linalg._umath_linalg`` inverse (13 calls, 7 us -> 3 us) 10-12 %: both
kept. A min/max clip (5-7 %) and a dot-product norm (5-7 %) paid less than 10 %
and were removed: the loop calls ``np.clip`` and ``np.linalg.norm``.

:class:`IKKernels` bundles the operations the loop uses; :data:`PLAIN` is numpy
throughout, :data:`FAST` the kept tweaks (the default of
:func:`impact.robot.ik.solve_ik`).
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

Vector = np.ndarray
Matrix = np.ndarray


def cross_plain(a: Vector, b: Vector) -> Vector:
    return np.cross(a, b)


def cross_fast(a: Vector, b: Vector) -> Vector:
    """``a x b`` of two 3-vectors from Python floats: the products and differences ``np.cross`` forms, in
    the same order (the same bits), without its broadcasting set-up (about 30 us a call here)."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def inv_plain(a: Matrix) -> Matrix:
    return np.linalg.inv(a)


def _private_inverse() -> Callable[[Matrix], Matrix]:
    """The gufunc ``np.linalg.inv`` calls, without its type and shape checks; ``np.linalg.inv`` itself when
    numpy's private module is missing or answers differently on a probe matrix (it may move between releases)."""
    try:
        from numpy.linalg import _umath_linalg  # optional: numpy's private module, which may move or go

        def inverse(a: Matrix) -> Matrix:
            inv: Matrix = _umath_linalg.inv(a, signature="d->d")
            return inv

        probe = np.array([[4.0, 1.0], [1.0, 3.0]])
        if np.array_equal(inverse(probe), np.linalg.inv(probe)):
            return inverse
    except Exception:  # noqa: BLE001 - any failure of the private path means: use the public one
        pass
    return np.linalg.inv


inv_fast = _private_inverse()  # for float64 square matrices (the IK's 6 x 6 J J^T + l^2 I)


def clip_plain(q: Vector, low: Vector, high: Vector) -> Vector:
    clipped: Vector = np.clip(q, low, high)
    return clipped


def norm_plain(v: Vector) -> float:
    return float(np.linalg.norm(v))


@dataclass(frozen=True)
class IKKernels:
    """The operations of one IK iteration (3-vector cross product, 6 x 6 inverse, clip, Euclidean norm)."""

    cross: Callable[[Vector, Vector], Vector] = cross_plain
    inv: Callable[[Matrix], Matrix] = inv_plain
    clip: Callable[[Vector, Vector, Vector], Vector] = clip_plain
    norm: Callable[[Vector], float] = norm_plain


PLAIN = IKKernels()
FAST = IKKernels(cross=cross_fast, inv=inv_fast)
