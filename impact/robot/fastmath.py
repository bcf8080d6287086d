"""Small-array kernels of the inverse kinematics: each speed tweak beside its plain numpy version.

The IK loop (:mod:`impact.robot.ik`) works on 3-vectors, 7-vectors and a 6 x 6
matrix, where numpy's per-call checks can cost more than the arithmetic. A tweak
is kept here only while ``bench/ik.py`` shows it saves at least 10 % of the IK
time; ``tests/test_robot_fastmath.py`` checks each against its plain version bit
for bit. Measured (bench/ik.py, numpy 2.4, 2026-12): the cross product of two
3-vectors, about 15 calls per solve, 33 us -> 0.6 us each, about 30 % of the IK
time: kept. The private ``numpy.linalg._umath_linalg`` inverse (4 to 6 %), a
min/max clip (1 to 4 %) and a dot-product norm (2 to 6 %) paid less than 10 %
and were removed: the loop calls ``np.linalg.inv``, ``np.clip`` and
``np.linalg.norm``.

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


def clip_plain(q: Vector, low: Vector, high: Vector) -> Vector:
    return np.clip(q, low, high)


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
FAST = IKKernels(cross=cross_fast)
