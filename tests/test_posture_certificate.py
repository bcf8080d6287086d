"""The posture certificate of table builds against the planner over the whole tolerance box.

``impact.tables.posture.first_order_box_minimum`` turns 1 + 2n solves (the sample
posture and +-r in each joint) into a value that must hold for every posture in
the box |q - q0|_inf <= r. Independent check: the planner solved at box corners
and at random postures inside the box. The plain first-order value (allowance 1)
is not a bound there, which is why the build counts the drop twice.
"""
from __future__ import annotations

import itertools

import numpy as np
import pytest

from impact.material import Material
from impact.plan import PlanOptions, Planner
from impact.tables.posture import DROP_ALLOWANCE, first_order_box_minimum, perturbed_postures

Q_REF = np.array([0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398])
NORMAL = np.array([0.0, 0.0, -1.0])
RADIUS = 0.02  # rad: the grid spec's default posture_tolerance


@pytest.fixture(scope="module")
def cases(robot):
    """(certified value with each allowance, smallest optimum found in the box) over random postures."""
    planner = Planner(robot, PlanOptions())
    rng = np.random.default_rng(2)
    corners = list(itertools.product((-1.0, 1.0), repeat=7))[::2]  # 64 of the 128 corners
    out = []
    while len(out) < 24:
        q0 = Q_REF + rng.uniform(-0.6, 0.6, 7)
        if np.any(q0 - RADIUS < np.asarray(robot.limits.q_min)) or np.any(q0 + RADIUS > np.asarray(robot.limits.q_max)):
            continue
        material = Material("m", float(rng.choice([500.0, 1000.0, 4000.0])), float(rng.choice([5.0, 20.0, 40.0])),
                            float(rng.choice([0.01, 0.03, 0.06])))

        def v(q: np.ndarray) -> float:
            return float(planner.solve(q, material, NORMAL).v_max)

        f0 = v(q0)
        if f0 <= 0.0:
            continue
        perturbed = [v(q) for q in perturbed_postures(q0, range(7), RADIUS, np.asarray(robot.limits.q_min), np.asarray(robot.limits.q_max))[1:]]
        box = [v(q0 + RADIUS * np.array(c)) for c in corners] + [v(q0 + rng.uniform(-RADIUS, RADIUS, 7)) for _ in range(24)]
        out.append((first_order_box_minimum(f0, perturbed, allowance=1.0), first_order_box_minimum(f0, perturbed), min(box), f0))
    return out


def test_the_certified_value_holds_over_the_whole_box(cases) -> None:
    for plain, certified, smallest, f0 in cases:
        assert certified <= smallest, (certified, smallest, f0)
        assert certified >= f0 - DROP_ALLOWANCE * (f0 - plain) - 1e-12


def test_the_plain_first_order_value_is_not_a_bound(cases) -> None:
    """Why the allowance exists: without it, postures inside the box give less than the certificate."""
    assert any(plain > smallest + 1e-9 for plain, _, smallest, _ in cases)
