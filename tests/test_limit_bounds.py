"""Limits for a named robot are never looser than its own (impact/robot/limit_bounds.py).

Why it matters, measured here with the planner: the Panda planned with the FR3's limits (a lab that reuses an
FR3 configuration: ``--limits fr3`` was accepted) gets a higher v_max than with its own, a speed the Panda's
own limits do not allow. Tighter limits only shrink the LP's feasible set, so they can only lower v_max: checked
at several postures. Then every looser entry is refused by name, on the CLI as one clean line.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from impact.errors import InputError
from impact.material import Material
from impact.plan import Planner
from impact.robot import RobotModel
from impact.robot.limit_bounds import within_robot_limits
from impact.robot.limits import FR3_LIMITS, PANDA_LIMITS, load_limits
from impact.robot.presets import resolve_robot

SUCTION = Material("suction", 4000.0, 30.0, 0.015)
DOWN = np.array([0.0, 0.0, -1.0])
TARGETS = [(0.45, 0.0, 0.3), (0.6, 0.2, 0.2), (0.35, -0.2, 0.5), (0.5, 0.3, 0.4)]


def limits_toml(lim, cartesian: bool = True) -> str:
    rows = [f'name = "{lim.name}_edit"', "joint_names = [" + ", ".join(f'"{n}"' for n in lim.joint_names) + "]"]
    for key in ("q_min", "q_max", "qd_max", "qdd_max", "jerk_max", "tau_max"):
        rows.append(f"{key} = [" + ", ".join(repr(float(x)) for x in getattr(lim, key)) + "]")
    rows.append(f"tau_rate_max = {lim.tau_rate_max!r}")
    if cartesian and lim.cartesian is not None:
        rows.append("[cartesian]")
        rows += [f"{k} = {v!r}" for k, v in vars(lim.cartesian).items()]
    return "\n".join(rows) + "\n"


def v_max_at_targets(robot: RobotModel) -> list[float]:
    planner = Planner(robot)
    out = []
    for target in TARGETS:
        q = robot.inverse_kinematics(np.array(target), DOWN)
        out.append(float(planner.solve(q, SUCTION, DOWN).v_max))
    return out


@pytest.fixture(scope="module")
def panda_own() -> list[float]:
    return v_max_at_targets(RobotModel())


def test_the_fr3_limits_on_the_panda_plan_faster_than_the_panda_allows(panda_own):
    """What the check prevents: the model built around the check (the plain API) with the FR3's limits."""
    looser = replace(FR3_LIMITS, joint_names=PANDA_LIMITS.joint_names)
    with_fr3 = v_max_at_targets(RobotModel(limits=looser))
    assert all(a > b * 1.03 for a, b in zip(with_fr3, panda_own)), (with_fr3, panda_own)  # 0.518 against 0.452


def test_tighter_limits_never_raise_v_max(tmp_path, panda_own):
    tight = replace(PANDA_LIMITS, q_min=PANDA_LIMITS.q_min * 0.97, q_max=PANDA_LIMITS.q_max * 0.97,
                    qd_max=PANDA_LIMITS.qd_max * 0.9, qdd_max=PANDA_LIMITS.qdd_max * 0.8,
                    tau_max=PANDA_LIMITS.tau_max * 0.9)
    tight = replace(tight, q_max=np.where(PANDA_LIMITS.q_max < 0, PANDA_LIMITS.q_max * 1.03, tight.q_max),
                    q_min=np.where(PANDA_LIMITS.q_min > 0, PANDA_LIMITS.q_min * 1.03, tight.q_min))
    path = tmp_path / "tight.toml"
    path.write_text(limits_toml(tight))
    robot = resolve_robot("panda", str(path))  # accepted: inside the Panda's own
    tighter = v_max_at_targets(robot)
    assert all(a <= b + 1e-9 for a, b in zip(tighter, panda_own)) and min(np.subtract(panda_own, tighter)) > 0


@pytest.mark.parametrize("key", ["q_min", "q_max", "qd_max", "qdd_max", "jerk_max", "tau_max"])
def test_each_looser_entry_is_refused_by_name(tmp_path, key):
    for robot, own in (("panda", PANDA_LIMITS), ("fr3", FR3_LIMITS)):
        values = np.array(getattr(own, key), dtype=float)
        values[2] += -0.01 * abs(values[2]) if key == "q_min" else 0.01 * abs(values[2])
        path = tmp_path / f"{robot}_{key}.toml"
        path.write_text(limits_toml(replace(own, **{key: values})))
        with pytest.raises(InputError, match=rf"{key}\[2\] .* \(joint 3\)"):
            resolve_robot(robot, str(path))


def test_the_presets_are_refused_on_each_others_robot(cli):
    for args, words in ((["--robot", "fr3", "--limits", "panda"], "allows more than the FR3"),
                        (["--limits", "fr3"], "allows more than the Panda")):
        r = cli("plan", "--position", "0.45,0,0.3", "--stiffness", "4000", "--damping", "30",
                "--max-penetration", "0.015", *args)
        lines = r.stderr.strip().splitlines()
        assert r.exit_code == 2 and len(lines) == 1 and words in lines[0] and "Traceback" not in r.stderr


def test_a_file_without_cartesian_limits_keeps_the_robots_own(tmp_path):
    path = tmp_path / "no_cartesian.toml"
    path.write_text(limits_toml(PANDA_LIMITS, cartesian=False))
    assert load_limits(path).cartesian is None  # as written
    assert resolve_robot("panda", str(path)).limits.cartesian == PANDA_LIMITS.cartesian  # as used
    faster = replace(PANDA_LIMITS.cartesian, velocity=PANDA_LIMITS.cartesian.velocity * 1.1)
    with pytest.raises(InputError, match="cartesian.velocity"):
        within_robot_limits(replace(PANDA_LIMITS, cartesian=faster), PANDA_LIMITS, "Panda", "test")
