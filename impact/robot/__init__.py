"""Robot side: the rigid-body model, its hardware limits and inverse kinematics."""
from impact.robot.limits import FR3_LIMITS, PANDA_LIMITS, JointLimits, load_limits, preset_limits
from impact.robot.model import READY_POSE, ContactTerms, Payload, RobotModel

__all__ = [
    "FR3_LIMITS",
    "PANDA_LIMITS",
    "READY_POSE",
    "ContactTerms",
    "JointLimits",
    "Payload",
    "RobotModel",
    "load_limits",
    "preset_limits",
]
