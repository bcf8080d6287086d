"""The options of one identification (``impact identify``'s flags, SI units)."""
from __future__ import annotations

from dataclasses import dataclass, field

from impact.identify.contact import DEFAULT_THRESHOLD
from impact.identify.fit import DEFAULT_REGULARIZATION
from impact.identify.latency import DEFAULT_MAX_LATENCY_S


@dataclass(frozen=True)
class IdentifyOptions:
    threshold: float = DEFAULT_THRESHOLD  # N
    normal: tuple[float, float, float] | None = None  # into the material; None: estimate
    normal_from: str = "force"  # force (mean contact force direction) | motion (principal axis of the motion)
    force_sign: str = "auto"  # auto | on-material (logged force is the robot's on the material) | on-robot
    time: str = "auto"  # auto | header | log
    method: str = "auto"  # auto | pose | joints | torques (impact.identify.kinds.Method)
    regularization: float = DEFAULT_REGULARIZATION
    max_penetration: float | None = None  # m
    joint_map: dict[str, str] = field(default_factory=dict)
    max_bad_fraction: float = 0.1
    min_samples: int = 50
    force_bias: tuple[float, float, float] | None = None  # N, sensor frame
    clock_offset: float | None = None  # s, force stamps minus kinematic stamps; None: from the log times and the data
    max_latency: float = DEFAULT_MAX_LATENCY_S  # s, latency search range +-; 0: no search
    wrench_frame: str = "auto"  # auto | base | tool | a frame name
    pose_frames: str = "auto"  # auto | as-labelled | swapped
    depth_range: tuple[float, float] | None = None  # m, fit only penetrations in this range
    upper_bound: bool = False  # the material is the upper-bounding one, not the least-squares fit

    @property
    def searches_delay(self) -> bool:
        """Nothing given about the force's delay: estimate it from the data (for separate streams)."""
        return self.clock_offset is None and self.time == "auto" and self.max_latency > 0
