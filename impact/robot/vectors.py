"""Small vector helpers of the robot package (shared by the model and the IK, which the model calls)."""
from __future__ import annotations

import math

import numpy as np

from impact.errors import ModelError


def unit(v: np.ndarray | list[float], what: str = "normal") -> np.ndarray:
    """``v`` scaled to unit length; a ModelError for a zero or non-finite vector."""
    v = np.asarray(v, dtype=float).reshape(3)
    norm = math.sqrt(float(v.dot(v)))  # what np.linalg.norm computes, without its overhead
    if not math.isfinite(norm) or norm < 1e-12:
        raise ModelError(f"the {what} {v.tolist()} has no direction; give a non-zero 3-vector")
    unit_v: np.ndarray = v / norm
    return unit_v
