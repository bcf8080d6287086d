"""Is a table's robot the robot it is used with? Compared by what the plan reads, not by names.

A table's speeds hold for the robot its grid spec names: its model, tool, payload and limits. Used with
another (``simulate impact --table panda.table --robot fr3``, or ``--payload-mass 1`` against a table built
for none, both ran before this check) they can be too high. The comparison is by the quantities the planner
uses, at three configurations inside the limits: the tool pose, the mass matrix and the gravity torques
(which carry the model file, the tool transform, the payload and the armature), and the limits themselves.
"""
from __future__ import annotations

import numpy as np

from impact.errors import TableError
from impact.robot.limits import JOINT_KEYS, JointLimits
from impact.robot.model import RobotModel
from impact.tables.grid import table_spec
from impact.tables.reader import Table

_RELATIVE = 1e-9  # the same model evaluated twice agrees to round-off


def _probe_configurations(limits: JointLimits) -> list[np.ndarray]:
    """Three configurations inside the limits: the middle of each range and two points towards its ends."""
    lo, hi = np.asarray(limits.q_min, float), np.asarray(limits.q_max, float)
    return [lo + f * (hi - lo) for f in (0.5, 0.3, 0.7)]


def _limit_differences(a: JointLimits, b: JointLimits) -> list[str]:
    out = [k for k in JOINT_KEYS
           if not np.allclose(getattr(a, k), getattr(b, k), rtol=_RELATIVE, atol=0.0)]
    if not np.isclose(a.tau_rate_max, b.tau_rate_max, rtol=_RELATIVE, atol=0.0):
        out.append("tau_rate_max")
    if a.cartesian != b.cartesian:
        out.append("cartesian")
    return out


def robot_differences(built_for: RobotModel, robot: RobotModel) -> list[str]:
    """What differs between the table's robot and ``robot`` (empty: the same robot for the plan)."""
    if built_for.nq != robot.nq:
        return [f"{built_for.nq} joints against {robot.nq}"]
    out: list[str] = []
    limits = _limit_differences(built_for.limits, robot.limits)
    if limits:
        out.append(f"limits ({', '.join(limits)})")
    pose = mass = gravity = 0.0
    for q in _probe_configurations(built_for.limits):
        pose = max(pose, float(np.abs(built_for.forward_kinematics(q).homogeneous
                                      - robot.forward_kinematics(q).homogeneous).max()))
        M_a, M_b = built_for.mass_matrix(q), robot.mass_matrix(q)
        mass = max(mass, float(np.abs(M_a - M_b).max() / max(1.0, np.abs(M_a).max())))
        g_a, g_b = built_for.gravity(q), robot.gravity(q)
        gravity = max(gravity, float(np.abs(g_a - g_b).max() / max(1.0, np.abs(g_a).max())))
    if pose > 1e-9:
        out.append(f"tool pose (up to {pose:.3g} m apart: another tool, tool frame or model)")
    if mass > _RELATIVE or gravity > _RELATIVE:
        out.append(f"dynamics (mass matrix {mass:.2g}, gravity torques {gravity:.2g} relative: another payload, "
                   "armature or model)")
    return out


def check_table_robot(table: Table, robot: RobotModel, where: str) -> None:
    """TableError unless ``robot`` is the robot the table was built for (``where`` names the table)."""
    from impact.tables.evaluate import spec_robot  # the build's own resolution of the spec's [robot]

    spec = table_spec(table)
    if spec is None:
        raise TableError(f"{where} holds no grid spec, so the robot it was built for is unknown; rebuild it with "
                         "`impact tables build`")
    differences = robot_differences(spec_robot(spec), robot)
    if differences:
        built = f"robot {spec.robot!r}, tool {spec.tool_frame}, payload {spec.payload_mass:g} kg, limits {spec.limits}"
        raise TableError(f"{where} was built for another robot ({built}); this one differs in "
                         f"{'; '.join(differences)}: its speeds hold only for its own robot. Give the table's robot "
                         "options (--robot, --urdf, --tool-frame, --f-t-ee, --payload-mass, --limits) or build a "
                         "table for this robot")
