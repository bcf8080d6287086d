"""The tool frame as the robot is set up for it (RobotState F_T_EE) against the one a plan or a procedure uses.

``F_T_EE`` (flange -> end effector, 4 x 4) is Desk's end effector with ``set_EE`` on top. A robot set up for
another tool has another tool on, or its settings are wrong: either way the tool point the model computes is
not where the robot's tool is (in ``robot learn``, the penetration limit would be checked at another point),
and its gravity compensation and Cartesian reflexes are for another tool.
"""
from __future__ import annotations

import numpy as np

from impact.errors import InputError
from impact.robot.model import RobotModel

F_T_EE_TOLERANCE = 1e-6  # per element of the 4 x 4 flange -> tool transform (m, and rotation entries)


def model_f_t_ee(robot: RobotModel) -> np.ndarray:
    """The model's flange -> tool transform (4 x 4): its tool frame relative to the frame it is fixed on."""
    T_tool = robot.model.frames[robot.tool_id].placement
    parent = robot.model.frames[robot.model.frames[robot.tool_id].parentFrame].placement
    return np.asarray((parent.inverse() * T_tool).homogeneous)


def same_tool(a: np.ndarray, b: np.ndarray) -> bool:
    """Two flange -> tool transforms are the same tool: every element within F_T_EE_TOLERANCE, no relative slack."""
    return bool(np.allclose(a, b, rtol=0.0, atol=F_T_EE_TOLERANCE))


def check_configured_tool(configured: np.ndarray, expected: np.ndarray, what: str) -> None:
    """InputError unless the robot's F_T_EE is ``expected`` (``what``: where that comes from, for the message)."""
    if not same_tool(configured, expected):
        raise InputError(
            f"the robot is configured with the end effector F_T_EE translation {np.round(configured[:3, 3], 4).tolist()} "
            f"m (Desk's end effector and set_EE), but {what} {np.round(expected[:3, 3], 4).tolist()} m (or a rotation "
            "differs): set the robot's end effector to the tool that is on it, or give that tool")
